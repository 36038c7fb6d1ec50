"""scripts/tune_gains.py: what it writes, and what it refuses before any tuning runs.

The tuning runs here are short (``--budget 2`` on a copy of ``paper_step``, a few seconds each);
the checks of the input replace the tuning by a function that fails, so that they show it was
never reached.
"""

from __future__ import annotations

import hashlib
import os
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import pytest

from cobot_uk.cli import tune_gains
from cobot_uk.cli.tune_gains import MARKER, main
from cobot_uk.tuning import SearchResult
from tests.conftest import sigint_default

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "scenarios"
NOTE = "# a hand note below the marker: smc was checked on the bench"


def _copy(src: Path, dst: Path, *, budget: int = 2) -> Path:
    """A copy of a shipped scenario whose gains say they were tuned with ``budget`` (so that a
    ``--budget 2`` run of one controller is the same rule as the others'), with a comment."""
    text = src.read_text()
    assert "\nbudget = 200\n" in text
    text = text.replace("\nbudget = 200\n", f"\nbudget = {budget}\n")
    text = text.replace("[controllers.smc]\n", f"[controllers.smc]\n{NOTE}\n")
    dst.write_text(text)
    return dst


@pytest.fixture
def step(tmp_path) -> Path:
    return _copy(SHIPPED / "paper_step.toml", tmp_path / "step.toml")


@pytest.fixture(autouse=True)
def shipped_kept():
    """The shipped scenarios as they were, checked (and put back) after every test."""
    before = {p: p.read_bytes() for p in SHIPPED.glob("*.toml")}
    yield
    changed = [p for p, data in before.items() if p.read_bytes() != data]
    for p in changed:
        p.write_bytes(before[p])
    assert not changed, f"shipped scenarios changed: {[p.name for p in changed]}"


@pytest.fixture
def no_tuning(monkeypatch):
    """Tuning that fails the test if it is reached."""

    def tune_all(*args, **kwargs):
        raise AssertionError("tuning ran")

    monkeypatch.setattr(tune_gains, "tune_all", tune_all)


def _parsed(path: Path) -> dict:
    return tomllib.loads(path.read_text())


def _digest(folder: Path) -> dict[str, str]:
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def test_a_single_controller_write_changes_only_that_controller(step, tmp_path, capsys):
    other = _copy(SHIPPED / "paper_sine.toml", tmp_path / "sine.toml")
    before = {p: (p.read_text(), _parsed(p)) for p in (step, other)}
    t0 = time.perf_counter()
    code = main(["--tune-on", str(step), "--controller", "pid", "--budget", "2", "--workers", "1",
                 "--write", str(step), str(other)])  # fmt: skip
    elapsed = time.perf_counter() - t0
    assert code == 0, capsys.readouterr().err
    assert elapsed < 60
    for path, (old_text, old) in before.items():
        new_text, new = path.read_text(), _parsed(path)
        assert new["controllers"]["pid"] != old["controllers"]["pid"]  # the default's, budget 2
        for name in set(old["controllers"]) - {"pid"}:
            assert new["controllers"][name] == old["controllers"][name], name
            for table in ("score", "default_score"):
                assert new["tuning"][table][name] == old["tuning"][table][name], (table, name)
        assert set(new["controllers"]) == set(old["controllers"])
        assert {k: v for k, v in new.items() if k not in ("controllers", "tuning")} == {
            k: v for k, v in old.items() if k not in ("controllers", "tuning")
        }
        # byte for byte: only pid's lines (and the command that made them) changed
        new_lines = new_text.splitlines()
        pid_block = old_text.split("[controllers.pid]\n")[1].split("\n\n")[0].splitlines()
        gone = [line for line in old_text.splitlines() if line not in new_lines]
        assert all(
            line in pid_block or line.startswith(("pid = ", "command = ")) for line in gone
        ), gone
        assert NOTE in new_lines and MARKER in new_lines
        assert [ln for ln in old_text.splitlines() if ln.lstrip().startswith("#")] == [
            ln for ln in new_lines if ln.lstrip().startswith("#")
        ]
        tune_gains.load_scenario(path)  # it still loads


@pytest.mark.parametrize(
    "kind",
    ["missing", "directory", "no marker", "not TOML", "not a scenario", "not UTF-8",
     "not writable"],
)  # fmt: skip
def test_one_bad_target_among_several_writes_none_and_runs_no_tuning(
    kind, step, tmp_path, monkeypatch, no_tuning, capsys
):
    a = step
    c = _copy(SHIPPED / "paper_sine.toml", tmp_path / "c.toml")
    b = tmp_path / "b.toml"
    text = a.read_text()
    if kind == "directory":
        b.mkdir()
    elif kind == "no marker":
        b.write_text(text.replace(MARKER, "# gains"))
    elif kind == "not TOML":
        b.write_text(text + "\n[controllers.pid\n")
    elif kind == "not a scenario":
        b.write_text(text.replace("[plant]\n", "[plant]\nno_such_field = 1\n"))
    elif kind == "not UTF-8":
        b.write_bytes(text.encode() + b"# \xff\xfe\n")
    elif kind == "not writable":
        b.write_text(text)
        b.chmod(0o444)
        access = os.access

        def no_write(path, mode, *args, **kwargs):  # root may write anywhere: say it may not
            if Path(path) == b and mode & os.W_OK:
                return False
            return access(path, mode, *args, **kwargs)

        monkeypatch.setattr(tune_gains.os, "access", no_write)
    before = _digest(tmp_path)
    t0 = time.perf_counter()
    code = main(["--tune-on", str(step), "--controller", "pid", "--budget", "2",
                 "--write", str(a), str(b), str(c)])  # fmt: skip
    assert time.perf_counter() - t0 < 10
    out, err = capsys.readouterr()
    assert code == 2
    assert out == ""  # no tuning output
    assert err.count("\n") == 1 and err.startswith("error: ") and str(b) in err, err
    assert _digest(tmp_path) == before  # none written, no temporary file left


def test_shipped_scenarios_are_written_only_with_write_shipped(step, tmp_path, monkeypatch, capsys):
    with monkeypatch.context() as m:
        m.setattr(tune_gains, "tune_all", lambda *a, **k: pytest.fail("tuning ran"))
        code = main(["--tune-on", str(step), "--controller", "pid", "--budget", "2",
                     "--write", str(SHIPPED / "paper_step.toml")])  # fmt: skip
    assert code == 2
    err = capsys.readouterr().err
    assert "--write-shipped" in err and "paper_step.toml" in err
    # the flag lets it through (a stand-in for the shipped folder, so that nothing real changes)
    shipped = tmp_path / "scenarios"
    shipped.mkdir()
    target = _copy(SHIPPED / "paper_step.toml", shipped / "paper_step.toml")
    monkeypatch.setattr(tune_gains, "SHIPPED_DIR", shipped)
    args = ["--tune-on", str(step), "--controller", "pid", "--budget", "2", "--workers", "1",
            "--write", str(target)]  # fmt: skip
    before = target.read_bytes()
    assert main(args) == 2 and target.read_bytes() == before
    assert "--write-shipped" in capsys.readouterr().err
    assert main([*args, "--write-shipped"]) == 0
    assert target.read_bytes() != before


def test_an_installed_copy_never_writes_its_shipped_scenarios(step, tmp_path, monkeypatch, capsys):
    """Run from a wheel (no clone around the package), the shipped scenarios are package data:
    --write-shipped and a --write into them are refused, saying where to write instead."""
    from cobot_uk import data

    shipped = tmp_path / "site" / "cobot_uk" / "data" / "scenarios"
    shipped.mkdir(parents=True)
    target = _copy(SHIPPED / "paper_step.toml", shipped / "paper_step.toml")
    monkeypatch.setattr(tune_gains, "SHIPPED_DIR", shipped)
    monkeypatch.setattr(data, "repository_root", lambda: None)
    monkeypatch.setattr(tune_gains, "tune_all", lambda *a, **k: pytest.fail("tuning ran"))
    args = ["--tune-on", str(step), "--controller", "pid", "--budget", "2"]
    cases = [
        (["--write-shipped"], "--write-shipped"),
        (["--write", str(target)], f"--write {target}"),
        (["--write", str(target), "--write-shipped"], "--write-shipped"),
    ]
    for extra, where in cases:
        assert main([*args, *extra]) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"error: {where}: this cobot_uk is an installed copy"), err
        assert str(shipped) in err and "clone of the repository" in err
    assert (
        target.read_bytes() == _copy(SHIPPED / "paper_step.toml", tmp_path / "x.toml").read_bytes()
    )


@pytest.mark.parametrize(
    ("args", "flag"),
    [(["--budget", "-5"], "--budget"), (["--budget", "0"], "--budget"),
     (["--budget", "many"], "--budget"), (["--workers", "0"], "--workers"),
     (["--seed", "-1"], "--seed"), (["--write"], "--write")],
)  # fmt: skip
def test_bad_numbers_exit_2_naming_the_flag(args, flag, no_tuning, capsys):
    with pytest.raises(SystemExit) as info:
        main(["--controller", "pid", *args])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert f"argument {flag}" in err and "Traceback" not in err


def test_an_unknown_controller_or_tuning_file_exits_2_before_tuning(step, no_tuning, capsys):
    assert main(["--tune-on", str(step), "--controller", "pid,nope", "--write", str(step)]) == 2
    err = capsys.readouterr().err
    assert "--controller" in err and "'nope'" in err and err.count("\n") == 1
    missing = step.parent / "missing.toml"
    assert main(["--tune-on", str(missing), "--controller", "pid"]) == 2
    assert str(missing) in capsys.readouterr().err


def test_gains_of_another_rule_are_not_left_beside_new_ones(tmp_path, no_tuning, capsys):
    target = _copy(SHIPPED / "paper_step.toml", tmp_path / "step.toml", budget=200)
    before = target.read_bytes()
    code = main(["--tune-on", str(target), "--controller", "pid", "--budget", "2",
                 "--write", str(target)])  # fmt: skip
    assert code == 2 and target.read_bytes() == before
    err = capsys.readouterr().err
    assert str(target) in err and "another rule" in err
    assert "smc" in err and "uk-arc" in err  # the controllers it would leave behind


def test_every_tuned_controller_of_a_file_retuned_may_change_the_rule(tmp_path, capsys):
    """A file whose tuned controllers (those with a score) are pid and smc, the others' gains
    given by hand: re-tuning pid and smc by another rule is allowed, the hand gains stay."""
    target = _copy(SHIPPED / "paper_step.toml", tmp_path / "step.toml", budget=200)
    tuned = ("pid", "smc")
    lines = target.read_text().splitlines(keepends=True)
    in_scores = False
    kept = []
    for line in lines:
        if line.startswith("["):
            in_scores = line.startswith(("[tuning.score]", "[tuning.default_score]"))
        if in_scores and " = " in line and not line.startswith(tuned):
            continue
        kept.append(line)
    target.write_text("".join(kept))
    old = _parsed(target)
    assert set(old["tuning"]["score"]) == set(tuned)
    code = main(["--tune-on", str(target), "--controller", "smc,pid", "--budget", "2",
                 "--write", str(target)])  # fmt: skip
    assert code == 0, capsys.readouterr().err
    new = _parsed(target)
    assert new["tuning"]["budget"] == 2 and set(new["tuning"]["score"]) == set(tuned)
    for name in set(old["controllers"]) - set(tuned):
        assert new["controllers"][name] == old["controllers"][name], name
    assert NOTE in target.read_text()  # a comment in a re-tuned table stays too


def test_without_write_nothing_is_written(step, tmp_path, capsys):
    before = _digest(tmp_path)
    code = main(["--tune-on", str(step), "--controller", "pid", "--budget", "2", "--workers", "1"])
    assert code == 0
    assert _digest(tmp_path) == before  # and shipped_kept the shipped ones
    out = capsys.readouterr().out
    assert "nothing written" in out and "[controllers.pid]" in out


def _fake_results(*args, **kwargs) -> list[SearchResult]:
    return [SearchResult("pid", {"kp": 100.0, "ki": 10.0, "kd": 1.0}, 0.5, 0.6, 2)]


def test_all_or_none_when_a_file_cannot_be_replaced(step, tmp_path, monkeypatch, capsys):
    """The second file fails to be moved into place: the first is put back as it was."""
    other = _copy(SHIPPED / "paper_sine.toml", tmp_path / "sine.toml")
    monkeypatch.setattr(tune_gains, "tune_all", _fake_results)
    replace = os.replace

    def failing(src, dst):
        if Path(dst) == other.resolve():
            raise PermissionError(13, "Permission denied")
        return replace(src, dst)

    monkeypatch.setattr(tune_gains.os, "replace", failing)
    before = _digest(tmp_path)
    code = main(
        [
            "--tune-on",
            str(step),
            "--controller",
            "pid",
            "--budget",
            "2",
            "--write",
            str(step),
            str(other),
        ]
    )
    assert code == 2
    err = capsys.readouterr().err
    assert str(other) in err and "no file was changed" in err
    assert _digest(tmp_path) == before


def test_a_file_edited_while_tuning_ran_is_not_overwritten(step, tmp_path, monkeypatch, capsys):
    other = _copy(SHIPPED / "paper_sine.toml", tmp_path / "sine.toml")

    def edits_while_tuning(*args, **kwargs):
        other.write_text(other.read_text() + "# edited by hand meanwhile\n")
        return _fake_results()

    monkeypatch.setattr(tune_gains, "tune_all", edits_while_tuning)
    before = step.read_bytes()
    args = ["--tune-on", str(step), "--controller", "pid", "--budget", "2"]
    assert main([*args, "--write", str(step), str(other)]) == 2
    assert "changed while the tuning ran" in capsys.readouterr().err
    assert step.read_bytes() == before
    assert other.read_text().endswith("# edited by hand meanwhile\n")


def test_gains_that_would_not_load_write_nothing(step, tmp_path, monkeypatch, capsys):
    def bad(*args, **kwargs):
        return [SearchResult("pid", {"kp": -1.0}, 0.5, 0.6, 2)]

    monkeypatch.setattr(tune_gains, "tune_all", bad)
    before = _digest(tmp_path)
    assert (
        main(["--tune-on", str(step), "--controller", "pid", "--budget", "2", "--write", str(step)])
        == 2
    )
    assert "would not load" in capsys.readouterr().err
    assert _digest(tmp_path) == before


WORKER_FAILS = """
from cobot_uk.controllers.pid import PIDController
from cobot_uk.errors import InvalidParameterError


class Fails(PIDController):
    name = "fails"

    def compute(self, state, t, task):
        raise {error}("the law broke at t = 0")
"""


@pytest.mark.parametrize(
    ("error", "status"), [("InvalidParameterError", 1), ("ZeroDivisionError", 1)]
)
def test_a_worker_error_reaches_the_user_as_itself(error, status, step, tmp_path, capsys,
                                                   monkeypatch):  # fmt: skip
    module = f"failing_{error.lower()}"
    (tmp_path / f"{module}.py").write_text(WORKER_FAILS.format(error=error))
    monkeypatch.syspath_prepend(str(tmp_path))  # the spawned workers get the same path
    code = main(["--tune-on", str(step), "--controller", f"{module}:Fails", "--budget", "2",
                 "--workers", "1", "--write", str(step)])  # fmt: skip
    err = capsys.readouterr().err
    assert code == status, err
    assert "the law broke at t = 0" in err and f"{module}:Fails" in err
    assert "Traceback" not in err and "BrokenProcessPool" not in err and err.count("\n") == 1


def test_ctrl_c_exits_130_with_one_line_and_writes_nothing(tmp_path):
    target = _copy(SHIPPED / "paper_step.toml", tmp_path / "step.toml", budget=200)
    before = _digest(tmp_path)
    cmd = [sys.executable, str(ROOT / "scripts" / "tune_gains.py"), "--tune-on", str(target),
           "--budget", "200", "--workers", "2", "--write", str(target)]  # fmt: skip
    proc = subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
        preexec_fn=sigint_default,
    )  # fmt: skip
    time.sleep(3.0)  # the workers are running (or still starting: the same answer)
    os.killpg(proc.pid, signal.SIGINT)  # as a terminal's Ctrl-C: the whole group
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert err.strip() == "interrupted", err
    assert _digest(tmp_path) == before


def test_help_documents_the_exit_statuses(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--help"])
    assert info.value.code == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "exit status: 0 done, 1" in out and "2 bad input" in out and "130 interrupted" in out
    assert "--write-shipped" in out


def test_a_ctrl_c_while_the_files_are_moved_waits_for_all_of_them_then_stops(tmp_path, monkeypatch):
    """--write of several files: a Ctrl-C as the first is moved into place is held until
    every file is moved (none half-written, none left old), then raised (exit 130), not lost."""
    from cobot_uk.cli import tune_gains

    paths = [tmp_path / "a.toml", tmp_path / "b.toml"]
    targets = []
    for p in paths:
        p.write_text("old\n")
        targets.append(tune_gains.Target(p, p, b"old\n", "old\n", None))
    real_replace = os.replace
    calls = []

    def replace(src, dst):
        calls.append(dst)
        if len(calls) == 1:
            signal.raise_signal(signal.SIGINT)  # Ctrl-C as the first file moves
        real_replace(src, dst)

    monkeypatch.setattr(tune_gains.os, "replace", replace)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)  # as in a terminal
    try:
        with pytest.raises(KeyboardInterrupt):
            tune_gains.write_all([(t, "new\n") for t in targets])
    finally:
        signal.signal(signal.SIGINT, previous)
    assert [p.read_text() for p in paths] == ["new\n", "new\n"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.toml", "b.toml"]  # no temp left
