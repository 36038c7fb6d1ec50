"""The run log: its error, its shapes with and without a joint reference, its flat columns and
files, and a truncated (diverged) copy."""

import csv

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
    assert rows[0] == list(r.columns())
    assert len(rows) == 5
    assert float(rows[2][rows[0].index("q[b]")]) == pytest.approx(r.q[1, 1])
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
