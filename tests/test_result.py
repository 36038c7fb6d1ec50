"""The run log: its error, its shapes with and without a joint reference, its flat columns and
files, and a truncated (diverged) copy."""

import csv
import sys

import numpy as np
import pytest

from cobot_uk.simulation.result import RunResult


def _log(steps=4, has_reference=True):
    r = RunResult.allocate(
        "ctl", "bot", ("a", "b"), 0.01, steps, {"rho": 2, "iota": 3}, has_reference
    )
    for name in ("q", "qdot", "tau_cmd", "tau", "current", "current_ref", "voltage", "friction"):
        getattr(r, name)[:] = np.random.default_rng(len(name)).normal(size=(steps, 2))
    if has_reference:
        r.q_ref[:] = 1.0
        r.qdot_ref[:] = -1.0
    r.diagnostics["rho"][:] = np.arange(steps * 2).reshape(steps, 2)
    r.diagnostics["iota"][:] = 7.0
    return r


def test_allocation_shapes_and_error():
    r = _log()
    assert r.steps == 4 and r.q.shape == (4, 2) and r.q_ref.shape == (4, 2)
    np.testing.assert_allclose(r.time, [0.0, 0.01, 0.02, 0.03])
    assert r.voltage_saturated.dtype == bool and r.diagnostics["iota"].shape == (4, 3)
    np.testing.assert_array_equal(r.error, 1.0 - r.q)
    task_space = RunResult.allocate("c", "r", ("a", "b"), 0.01, 4, {}, has_reference=False)
    assert task_space.q_ref.shape == (0, 2) and task_space.qdot_ref.shape == (0, 2)


def test_columns_name_every_joint_and_component():
    r = _log()
    cols = r.columns()
    assert next(iter(cols)) == "time"
    for key in ("q_ref", "qdot_ref", "q", "qdot", "tau_cmd", "tau", "current", "current_ref",
                "voltage", "friction"):  # fmt: skip
        np.testing.assert_array_equal(cols[f"{key}[a]"], getattr(r, key)[:, 0])
        np.testing.assert_array_equal(cols[f"{key}[b]"], getattr(r, key)[:, 1])
    np.testing.assert_array_equal(cols["rho[1]"], [1, 3, 5, 7])
    assert {"iota[0]", "iota[1]", "iota[2]"} <= set(cols) and "iota[3]" not in cols
    assert len(cols) == 1 + 10 * 2 + 2 + 3
    no_ref = _log(has_reference=False).columns()
    assert "q_ref[a]" not in no_ref and "q[a]" in no_ref


def test_csv_and_npz_files(tmp_path):
    r = _log()
    with r.save_csv(tmp_path / "log.csv").open() as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == list(r.table())
    assert len(rows) == 5
    assert float(rows[2][rows[0].index("q[b][rad]")]) == pytest.approx(r.q[1, 1])
    data = np.load(r.save_npz(tmp_path / "log.npz"))
    np.testing.assert_array_equal(data["tau[a]"], r.tau[:, 0])
    assert bool(data["completed"]) and str(data["message"]) == ""


def test_truncated_keeps_the_first_rows_and_says_why():
    r = _log()
    cut = r.truncated(2, "diverged")
    assert not cut.completed and cut.message == "diverged" and cut.steps == 2
    for key in ("q_ref", "q", "tau", "current", "friction", "voltage_saturated"):
        np.testing.assert_array_equal(getattr(cut, key), getattr(r, key)[:2])
    np.testing.assert_array_equal(cut.diagnostics["rho"], r.diagnostics["rho"][:2])
    assert (cut.controller, cut.robot, cut.joint_names, cut.dt) == ("ctl", "bot", ("a", "b"), 0.01)
    empty_ref = _log(has_reference=False).truncated(2, "x")
    assert empty_ref.q_ref.shape == (0, 2) and empty_ref.q.shape == (2, 2)


def test_the_table_names_each_column_with_its_unit():
    r = _log()
    r.diagnostic_units = {"rho": "rad/s"}  # iota's unit is not given
    table = r.table()
    assert list(table)[:3] == ["time[s]", "q_ref[a][rad]", "q_ref[b][rad]"]
    for key, unit in (("q_ref", "rad"), ("qdot_ref", "rad/s"), ("q", "rad"), ("qdot", "rad/s"),
                      ("tau_cmd", "N m"), ("tau", "N m"), ("current", "A"),
                      ("current_ref", "A"), ("voltage", "V"), ("friction", "N m")):  # fmt: skip
        for j, joint in enumerate("ab"):
            np.testing.assert_array_equal(table[f"{key}[{joint}][{unit}]"], getattr(r, key)[:, j])
    np.testing.assert_array_equal(table["rho[1][rad/s]"], [1, 3, 5, 7])
    assert {"iota[0][-]", "iota[1][-]", "iota[2][-]"} <= set(table)
    # the same columns as columns(), in the same order, each with its unit in brackets
    assert len(table) == len(r.columns())
    for (name, a), (labelled, b) in zip(r.columns().items(), table.items(), strict=True):
        assert labelled.startswith(name) and labelled.endswith("]")
        np.testing.assert_array_equal(a, b)


def test_a_diagnostic_may_give_one_unit_per_component():
    r = _log()
    r.diagnostic_units = {"iota": ("-", "s", "s^2")}
    assert {"iota[0][-]", "iota[1][s]", "iota[2][s^2]"} <= set(r.table())
    assert r.truncated(2, "x").diagnostic_units == r.diagnostic_units


def test_an_end_effector_tasks_columns_carry_their_units():
    from cobot_uk.simulation.result import TaskLog

    r = _log(has_reference=False)
    r.task = TaskLog.allocate(("m", "m", "m", "rad"), 4, has_path=True)
    table = r.table()
    assert {"task_error[0][m]", "task_error[3][rad]", "residual[-]", "ee[x][m]",
            "ee_ref[z][m]"} <= set(table)  # fmt: skip
    assert "task_error[0:m]" in r.columns()  # the npz keys stay as they were
    r.task = TaskLog.allocate(("m", "m", "m"), 4, has_path=True)
    assert "residual[m/s]" in r.table()


def test_parquet_holds_the_same_table(tmp_path):
    pq = pytest.importorskip("pyarrow.parquet")
    r = _log()
    r.diagnostic_units = {"rho": "rad/s"}
    data = pq.read_table(r.save(tmp_path / "log.parquet", "parquet"))
    assert data.column_names == list(r.table())
    for name, values in r.table().items():
        np.testing.assert_array_equal(data.column(name).to_numpy(), values)
    meta = {k.decode(): v.decode() for k, v in data.schema.metadata.items()}
    assert meta["cobot_uk.controller"] == "ctl" and meta["cobot_uk.completed"] == "true"


def test_writing_parquet_without_pyarrow_says_how_to_install_it(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "pyarrow", None)
    with pytest.raises(ImportError, match=r"needs pyarrow.*pip install pyarrow"):
        _log().save_parquet(tmp_path / "log.parquet")
    assert not (tmp_path / "log.parquet").exists()


def test_to_frame_is_the_table_as_a_dataframe():
    pd = pytest.importorskip("pandas")
    r = _log()
    frame = r.to_frame()
    assert isinstance(frame, pd.DataFrame) and list(frame.columns) == list(r.table())
    for name, values in r.table().items():
        np.testing.assert_array_equal(frame[name].to_numpy(), values)


def test_to_frame_without_pandas_says_how_to_install_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "pandas", None)
    with pytest.raises(ImportError, match=r"needs pandas.*pip install pandas.*RunResult\.table"):
        _log().to_frame()


def test_save_refuses_an_unknown_format(tmp_path):
    with pytest.raises(ValueError, match="fmt must be one of csv, parquet"):
        _log().save(tmp_path / "log.xlsx", "xlsx")
