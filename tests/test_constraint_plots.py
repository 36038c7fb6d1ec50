"""A constraint of one's own is plotted row by row: its tracking.png holds a line per controller
in each row's panel (the rows' error where it gives error coordinates, else its residual
``A qdot - b``), never empty axes; its error.png the error or residual norm."""

import json
from pathlib import Path

import numpy as np
import pytest

from cobot_uk.analysis import plots
from cobot_uk.cli.run_arm import main
from tests.test_extension import hold_posture

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@pytest.fixture
def figures(monkeypatch):
    """Each figure ``plot_all`` saves: file name -> [(ylabel, [(xdata, ydata) of each line])]
    of its visible panels."""
    seen = {}
    save = plots._save

    def spy(fig, path):
        seen[Path(path).name] = [
            (ax.get_ylabel(), [(ln.get_xdata(), ln.get_ydata()) for ln in ax.get_lines()])
            for ax in fig.axes
            if ax.get_visible()
        ]
        return save(fig, path)

    monkeypatch.setattr(plots, "_save", spy)
    return seen


def _run(tmp_path, scenario_text, controllers):
    path = tmp_path / "scenario.toml"
    path.write_text(scenario_text)
    out = tmp_path / "out"
    code = main(["--scenario", str(path), "--controller", controllers, "--duration", "0.05",
                 "--no-animation", "--out", str(out)])  # fmt: skip
    assert code == 0
    return out


def _logged(out, controller):
    """A run's log columns (from its CSV) as arrays."""
    with (out / "logs" / f"{controller}.csv").open() as fh:
        header = fh.readline().strip().split(",")
    data = np.loadtxt(out / "logs" / f"{controller}.csv", delimiter=",", skiprows=1)
    return {name: data[:, i] for i, name in enumerate(header)}


def _column(log, stem):
    """The one column whose name starts with ``stem`` (its unit may follow in the header)."""
    (name,) = [c for c in log if c.startswith(stem)]
    return log[name]


def test_a_one_row_task_space_constraint_plots_its_rows_error(
    tmp_path, figures, monkeypatch, recwarn
):
    monkeypatch.syspath_prepend(str(EXAMPLES))
    text = (EXAMPLES / "height.toml").read_text()
    out = _run(tmp_path, text, "uk-arc,osc")
    # no legend over empty axes (matplotlib's "No artists with labels found")
    assert not [w for w in recwarn if issubclass(w.category, UserWarning)], recwarn.list
    assert (out / "tracking.png").stat().st_size > 0
    (panel,) = figures["tracking.png"]  # one row, one panel
    label, lines = panel
    assert label == "row 0 error [mm]"
    data = [ln for ln in lines if len(ln[0]) > 2]  # the controllers' lines (not the zero line)
    assert len(data) == 2
    for controller, (x, y) in zip(("uk-arc", "osc"), data, strict=True):
        log = _logged(out, controller)
        np.testing.assert_allclose(x, _column(log, "time"), atol=1e-12)
        np.testing.assert_allclose(y, 1e3 * _column(log, "task_error[0]"), rtol=1e-6, atol=1e-9)
        assert np.ptp(y) > 0  # the row moves: a line, not a flat placeholder
    (error_panel,) = figures["error.png"]
    assert error_panel[0] == "position error [mm]" and len(error_panel[1]) == 2


def test_a_multi_row_constraint_plots_each_rows_residual(tmp_path, figures):
    text = (
        '[robot]\nname = "panda"\n[task]\nkind = "custom"\n'
        'constraint = "tests.test_extension:hold_posture"\n'
        "constraint_options = { offset_deg = 2.0 }\n"
        "[plant]\npayload_kg = 0.0\n"
    )
    out = _run(tmp_path, text, "uk-arc,uk-arc-bl")
    panels = figures["tracking.png"]
    assert [label for label, _ in panels] == [f"row {i}: A qdot - b [SI]" for i in range(7)]
    logs = {c: _logged(out, c) for c in ("uk-arc", "uk-arc-bl")}
    for i, (_, lines) in enumerate(panels):
        data = [ln for ln in lines if len(ln[0]) > 2]
        assert len(data) == 2
        for (x, y), log in zip(data, logs.values(), strict=True):
            assert np.all(np.isfinite(y)) and np.abs(y).max() > 0
            np.testing.assert_allclose(x, _column(log, "time"), atol=1e-12)
            np.testing.assert_allclose(y, _column(log, f"residual[{i}]"), rtol=1e-6, atol=1e-12)
    (error_panel,) = figures["error.png"]
    assert error_panel[0] == "||A qdot - b|| [SI]" and len(error_panel[1]) == 2
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["unit"] == {"residual": "SI (A qdot - b)"}


def test_each_row_of_a_constraints_residual_is_logged():
    from cobot_uk.scenario import build_simulation, scenario_from_mapping

    sc = scenario_from_mapping({"robot": {"name": "panda"}, "task": {"amplitude_deg": 5.0}})
    sim = build_simulation(sc, "uk-arc", task=lambda robot: hold_posture(robot, 3.0))
    con = sim.task
    r = sim.run(0.05)
    rho = (con.W @ (r.qdot + con.kappa * (r.q - con.target)).T).T  # A qdot - b, row by row
    assert r.task.residual_rows.shape == (50, 7)
    np.testing.assert_allclose(r.task.residual_rows, rho, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(r.task.residual, np.linalg.norm(rho, axis=1), rtol=1e-9)
    cols = r.task.columns()
    np.testing.assert_array_equal(cols["residual[6]"], r.task.residual_rows[:, 6])
    assert r.task.cut(10).residual_rows.shape == (10, 7)
