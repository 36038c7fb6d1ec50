"""``cobot-uk COMMAND``: one program for every command, the scripts as thin wrappers of it."""

from __future__ import annotations

import ast
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from cobot_uk.cli import commands
from cobot_uk.cli.commands import COMMANDS, main

ROOT = Path(__file__).resolve().parents[1]
CLI = ROOT / "cobot_uk" / "cli"


def _defines_main(path: Path) -> bool:
    tree = ast.parse(path.read_text())
    return any(isinstance(n, ast.FunctionDef) and n.name == "main" for n in tree.body)


def test_every_command_module_is_a_subcommand():
    """A module of cobot_uk/cli with a main() is reachable as ``cobot-uk NAME`` (the registry
    is where a new command, identify say, gets its line)."""
    modules = {p.stem for p in CLI.glob("*.py") if p.stem != "commands" and _defines_main(p)}
    assert modules == {c.module for c in COMMANDS.values()}
    assert {"run", "campaign", "reproduce", "tune", "fronts", "bench"} <= set(COMMANDS)


@pytest.mark.parametrize("name", list(COMMANDS))
def test_each_script_is_a_thin_wrapper_of_its_command(name):
    command = COMMANDS[name]
    script = ROOT / "scripts" / command.script
    code = [ln for ln in script.read_text().splitlines() if ln.strip() and not ln.startswith("#")]
    assert f'launch("{command.module}")' in script.read_text()
    assert len(code) <= 6, code  # the docstring, the import, the launch: no code of its own


def test_help_lists_every_command_and_exits_0(capsys):
    assert main(["--help"], prog="cobot-uk") == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: cobot-uk COMMAND")
    for name, command in COMMANDS.items():
        assert re.search(rf"^  {re.escape(name)} +{re.escape(command.summary)}$", out, re.M)


def test_no_command_is_bad_input_and_shows_the_usage(capsys):
    assert main([], prog="cobot-uk") == 2
    assert "usage: cobot-uk COMMAND" in capsys.readouterr().err


def test_an_unknown_command_is_one_error_naming_it_and_the_commands(capsys):
    assert main(["rnu", "--task", "sine"], prog="cobot-uk") == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and err.startswith("error: unknown command 'rnu'")
    assert all(name in err for name in COMMANDS)


def test_version_says_where_the_package_and_its_data_are(capsys):
    import cobot_uk

    assert main(["--version"]) == 0
    out = capsys.readouterr().out
    assert cobot_uk.__version__ in out and str(Path(cobot_uk.__file__).parent) in out
    assert f"the clone {ROOT}" in out  # this checkout's own models/ and scenarios/


def test_a_subcommand_gets_the_rest_of_the_line_and_returns_its_status(monkeypatch):
    seen = []
    fake = type(sys)("cobot_uk.cli.fake")
    fake.main = lambda argv: seen.append((argv, sys.argv[0])) or 7
    monkeypatch.setitem(sys.modules, "cobot_uk.cli.fake", fake)
    monkeypatch.setitem(COMMANDS, "fake", commands.Command("fake", "a stand-in", "fake.py"))
    program = sys.argv[0]
    assert main(["fake", "--a", "1"], prog="cobot-uk") == 7
    assert seen == [(["--a", "1"], "cobot-uk fake")]  # argparse's usage names the command
    assert sys.argv[0] == program  # and it is put back
    assert main(["help", "fake"], prog="cobot-uk") == 7
    assert seen[-1][0] == ["--help"]


def test_ctrl_c_while_a_command_loads_is_130_without_a_traceback(monkeypatch, capsys):
    def interrupted(name):
        raise KeyboardInterrupt

    monkeypatch.setattr(commands.importlib, "import_module", interrupted)
    assert main(["run"]) == 130
    assert capsys.readouterr().err.strip() == "interrupted"


def test_the_main_job_runs_as_a_subcommand(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["run", "--robot", "joint_module", "--controller", "pid", "--duration", "0.2",
            "--no-plots", "--no-animation", "--out", str(out)]  # fmt: skip
    assert main(args, prog="cobot-uk") == 0
    doc = json.loads((out / "metrics.json").read_text())
    assert list(doc["controllers"]) == ["pid"] and doc["status"] == "complete"


def _python_m(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-m", "cobot_uk", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=120)  # fmt: skip


def test_python_m_cobot_uk_names_itself_in_the_usage(tmp_path):
    proc = _python_m("tune", "--help", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("usage: python -m cobot_uk tune")
    assert "--write-shipped" in proc.stdout
    bad = _python_m("tune", "--budget", "0", cwd=tmp_path)
    assert bad.returncode == 2 and "python -m cobot_uk tune: error: argument --budget" in bad.stderr


@pytest.mark.slow
def test_bench_runs_as_a_subcommand(tmp_path):
    proc = _python_m("bench", "--robot", "joint_module", "--controller", "pid", "--steps", "20",
                     cwd=tmp_path)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert re.search(r"^pid +\d+\.\d+ +\d+\.\d+ +compiled", proc.stdout, re.M), proc.stdout
    assert "naive (eq. 22 as written" in proc.stdout


def test_reproduce_help_names_the_stored_fronts_it_reads(capsys):
    """The default --fronts is the package's stored file (an installed copy's own), not a path
    relative to the folder the command runs in."""
    from cobot_uk import data

    with pytest.raises(SystemExit) as info:
        main(["reproduce", "--help"], prog="cobot-uk")
    assert info.value.code == 0
    out = "".join(capsys.readouterr().out.split())  # argparse wraps the help (at hyphens too)
    assert "".join(f"(default: the stored ones, {data.fronts_file()};".split()) in out
    assert "default:docs/fronts/fronts.json" not in out


@pytest.mark.parametrize("name", list(COMMANDS))
def test_a_commands_help_describes_it_without_a_scripts_name(name, capsys):
    """``cobot-uk campaign --help`` opens with what the command does, not ``campaign.py``:."""
    with pytest.raises(SystemExit) as info:
        main([name, "--help"], prog="cobot-uk")
    assert info.value.code == 0
    out = capsys.readouterr().out
    first = out.split("\n\n")[1]  # the description, after the usage
    assert "``" not in first and ".py" not in first and first[0].isupper(), first


LATE_CTRL_C = """
import atexit, importlib, signal, sys, time

def teardown():  # a Ctrl-C as the interpreter ends (a process pool's teardown)
    signal.raise_signal(signal.SIGINT)
    time.sleep(0.2)

atexit.register(teardown)
module, function = sys.argv[1].split(":")
sys.argv = sys.argv[2:]
getattr(importlib.import_module(module), function)()  # what the installed script calls
"""


def _installed_scripts() -> dict[str, str]:
    import tomllib

    return tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]


@pytest.mark.parametrize(("script", "args"), [("cobot-uk", ["--version"]),
                                              ("cobot-uk-run", ["--robot", "nosuch"])])  # fmt: skip
def test_an_installed_command_ends_as_the_scripts_do_a_late_ctrl_c_is_130(script, args):
    """The installed commands' functions (pyproject's [project.scripts]) end through
    ``leave``: a Ctrl-C once the command has returned exits 130 with one line, never with
    Python's "Exception ignored" traceback and the command's own status."""
    from tests.conftest import sigint_default

    target = _installed_scripts()[script]
    proc = subprocess.run([sys.executable, "-c", LATE_CTRL_C, target, script, *args],
                          capture_output=True, text=True, cwd=ROOT, timeout=120,
                          preexec_fn=sigint_default)  # fmt: skip
    assert proc.returncode == 130, proc.stderr
    assert "Traceback" not in proc.stderr and "Exception ignored" not in proc.stderr
    assert proc.stderr.strip().splitlines()[-1] == (
        "interrupted (after the command had finished: what it wrote is whole)")  # fmt: skip
