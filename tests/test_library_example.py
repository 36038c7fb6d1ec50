"""examples/library_use.py, the notebook-style example (percent cells), runs from any folder and
shows what it says: a build, a run, and the run's log as a table."""

from __future__ import annotations

import re
import runpy
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "library_use.py"


def test_the_example_is_cells_of_a_notebook():
    text = EXAMPLE.read_text()
    assert text.startswith("# %% [markdown]")
    code = [c for c in re.split(r"^# %%.*$", text, flags=re.M) if c.strip()]
    assert len(code) >= 6 and text.count("# %% [markdown]") >= 3


def test_the_library_example_runs_from_any_folder(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)  # no clone around: the shipped scenario is found by the package
    namespace = runpy.run_path(str(EXAMPLE), run_name="__main__")
    out = capsys.readouterr().out
    result, table, frame = namespace["result"], namespace["table"], namespace["frame"]
    assert result.steps == 1000 and result.completed
    assert re.search(r"^loop: compiled \(", out, re.M)
    assert re.search(r"^rms error \d+\.\d{4} deg, max \d+\.\d{3} deg", out, re.M)
    # the table is the log with its units: one row per step, the same numbers
    assert list(table) == list(result.table())
    assert all(len(col) == result.steps for col in table.values())
    assert (table["q[panda_joint1][rad]"] == result.q[:, 0]).all()
    assert (table["iota[0][-]"] == result.diagnostics["iota"][:, 0]).all()
    if frame is not None:  # pandas installed: the DataFrame is the same table
        assert list(frame.columns) == list(table)
        assert (frame["current[panda_joint1][A]"].to_numpy() == result.current[:, 0]).all()
    rows = re.findall(r"^ +(\d+\.\d{6})(?: +-?\d+\.\d{6}){4}$", out, re.M)
    assert [float(t) for t in rows] == [0.0, 0.2, 0.4, 0.6, 0.8]
    assert list(tmp_path.iterdir()) == []  # it writes nothing where it runs
