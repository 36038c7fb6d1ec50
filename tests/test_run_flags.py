"""run_arm.py's interface: one flag name in every command, scenario keys set from the command
line, recorded runs no longer than their file, logs with units, quaternion orders."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from cobot_uk.cli.run_arm import main

ROOT = Path(__file__).resolve().parents[1]
JM = ["--robot", "joint_module", "--no-plots", "--no-animation"]


def _run(argv, tmp_path, capsys):
    """(exit status, the error lines, whether anything was written under tmp_path)."""
    before = {p.name for p in tmp_path.iterdir()}
    try:
        code = main(argv)
    except SystemExit as exc:
        code = exc.code
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = [ln for ln in err.splitlines() if ln.startswith("error:")]
    made = {p.name for p in tmp_path.iterdir()} - before
    return code, lines, made


def _metrics(out: Path) -> dict:
    return json.loads((out / "metrics.json").read_text())


def _scenario(out: Path) -> dict:
    return json.loads((out / "scenario.json").read_text())


# ---------------------------------------------------------------- --controller / --controllers
def test_controllers_is_another_spelling_of_controller(tmp_path, capsys):
    out = tmp_path / "out"
    argv = [*JM, "--controllers", "pid,ctc", "--duration", "0.05", "--out", str(out)]
    assert main(argv) == 0
    assert list(_metrics(out)["controllers"]) == ["pid", "ctc"]
    capsys.readouterr()


def test_controller_and_controllers_together_are_refused(tmp_path, capsys):
    argv = [*JM, "--controller", "pid", "--controllers", "ctc", "--out", str(tmp_path / "o")]
    code, lines, made = _run(argv, tmp_path, capsys)
    assert code == 2 and not made and len(lines) == 1
    assert "--controller and --controllers are one flag" in lines[0]


def test_an_empty_controllers_list_names_the_flag_given(tmp_path, capsys):
    code, lines, _ = _run([*JM, "--controllers", ",", "--out", str(tmp_path / "o")], tmp_path,
                          capsys)  # fmt: skip
    assert code == 2 and "--controllers needs at least one controller name" in lines[0]


def test_the_help_documents_controller_only(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    out = capsys.readouterr().out
    assert "--controller " in out and "--controllers" not in out
