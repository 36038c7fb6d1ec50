"""Output folders are safe: never mixed, never half-written, never lost.

(a) reuse: a used --out is refused and left byte for byte; --overwrite replaces it whole;
(b) two runs into one --out: one wins, the other exits 2, the CSVs are the winner's, whole;
    a stale lock (its process gone) is taken over;
(c) Ctrl-C (SIGINT to a real process): exit 130, no traceback, what finished is kept and the
    running controller's partial log matches its metrics;
(d) divergence of a controller of one's own: exit 1, INCOMPLETE, metrics of what ran (no NaN,
    no stand-in zero), the log's last row a real step;
(e) the runner's divergence rules (sustained over-limit torque, tracking-error bound) through
    the library API, and a normal step response not stopped by the defaults.

The process tests run ``scripts/run_arm.py`` with this interpreter (MPLBACKEND=Agg).
"""

from __future__ import annotations

import errno
import json
import math
import os
import queue
import signal
import socket
import subprocess
import sys
import threading
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from cobot_uk.analysis.metrics import tracking_metrics
from cobot_uk.cli.run_arm import main
from cobot_uk.controllers.computed_torque import ComputedTorqueController
from cobot_uk.errors import SimulationDivergedError
from cobot_uk.outputs import INCOMPLETE_FILE as INCOMPLETE
from cobot_uk.outputs import OutputFolder
from cobot_uk.outputs.folder import deferred_interrupt, replaced_atomically
from cobot_uk.scenario import build_simulation, scenario_from_mapping
from cobot_uk.scenario.defaults import default_scenario
from tests.conftest import sigint_default

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "run_arm.py"
QUIET = ["--no-plots", "--no-animation"]
JM = ["--robot", "joint_module", *QUIET]


# ---- helpers --------------------------------------------------------------------------------


def env(*paths: Path) -> dict[str, str]:
    # the Python path of the loop (COBOT_UK_COMPILED=0): a run lasts long enough for a second
    # process to meet it however fast the compiled path gets
    e = dict(os.environ, MPLBACKEND="Agg", PYTHONUNBUFFERED="1", COBOT_UK_COMPILED="0")
    e.pop("COBOT_UK_MESHCAT_URL", None)
    if paths:
        e["PYTHONPATH"] = os.pathsep.join([*map(str, paths), e.get("PYTHONPATH", "")])
    return e


class Run:
    """``scripts/run_arm.py ARGS`` in a process of its own; stderr read line by line by a
    thread (so that one can wait for a line without blocking on the pipe)."""

    def __init__(self, args: list[str], *, extra_path: tuple[Path, ...] = ()):
        self.proc = subprocess.Popen(
            [sys.executable, str(SCRIPT), *args],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
            env=env(*extra_path),
            cwd=ROOT,
            preexec_fn=sigint_default,  # the test's Ctrl-C stops it, whatever the suite's SIGINT
        )
        self.lines: list[str] = []
        self._queue: queue.Queue[str | None] = queue.Queue()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        for line in self.proc.stderr:
            self.lines.append(line)
            self._queue.put(line)
        self._queue.put(None)

    def wait_for(self, text: str, timeout: float = 60.0) -> None:
        """Block until a stderr line contains ``text`` (fail if the process ends first)."""
        if any(text in line for line in self.lines):
            return
        deadline = time.monotonic() + timeout
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                self.kill()
                pytest.fail(f"no line with {text!r} in {timeout} s; stderr:\n{self.stderr}")
            try:
                line = self._queue.get(timeout=left)
            except queue.Empty:
                continue
            if line is None:
                pytest.fail(f"ended before {text!r}; stderr:\n{self.stderr}")
            if text in line:
                return

    def finish(self, timeout: float = 60.0) -> tuple[int, str]:
        try:
            code = self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.kill()
            pytest.fail(f"still running after {timeout} s; stderr:\n{self.stderr}")
        self._reader.join(timeout=10)
        return code, self.stderr

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()

    @property
    def stderr(self) -> str:
        return "".join(self.lines)


@pytest.fixture
def runs():
    """Processes started by a test; any left running are killed at its end."""
    started: list[Run] = []

    def start(args, **kw) -> Run:
        run = Run(args, **kw)
        started.append(run)
        return run

    yield start
    for run in started:
        run.kill()


def no_nan(text: str):
    """JSON text parsed with NaN / Infinity refused."""

    def refuse(name):
        raise AssertionError(f"JSON holds {name}")

    return json.loads(text, parse_constant=refuse)


def metrics(out: Path) -> dict:
    return no_nan((out / "metrics.json").read_text())


def read_log(path: Path) -> tuple[list[str], np.ndarray]:
    """A log's header and rows; every cell a finite number (no corruption, no NaN)."""
    text = path.read_text()
    header = text.splitlines()[0].split(",")
    rows = np.genfromtxt(path, delimiter=",", skip_header=1, ndmin=2)
    if rows.size == 0:
        rows = rows.reshape(0, len(header))
    assert rows.shape[1] == len(header), path
    assert np.isfinite(rows).all(), f"{path}: non-finite cells (a corrupt or mixed log)"
    return header, rows


def snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


def siblings(out: Path) -> list[str]:
    """What OutputFolder leaves beside ``out`` (it must leave nothing): .out.lock, .out.tmp-*,
    .out.old-*."""
    return sorted(p.name for p in out.parent.iterdir() if p.name.startswith(f".{out.name}."))


def error_lines(err: str) -> list[str]:
    return [line for line in err.splitlines() if line.startswith("error:")]


def assert_whole_folder(out: Path, controllers: list[str]) -> dict:
    """``out`` holds exactly ``controllers``' logs, each with as many rows as its steps."""
    doc = metrics(out)
    assert list(doc["controllers"]) == controllers
    assert sorted(p.name for p in (out / "logs").iterdir()) == sorted(
        f"{c}.csv" for c in controllers
    )
    for name, entry in doc["controllers"].items():
        header, rows = read_log(out / "logs" / f"{name}.csv")
        assert header[0] == "time[s]"
        assert len(rows) == entry["steps"]
    no_nan((out / "scenario.json").read_text())
    return doc


# ---- (a) reuse ------------------------------------------------------------------------------


def test_a_second_run_into_a_used_folder_is_refused_and_leaves_it_byte_identical(tmp_path, capsys):
    out = tmp_path / "out"
    assert main([*JM, "--controller", "pid,ctc", "--duration", "0.2", "--out", str(out)]) == 0
    first = snapshot(out)
    capsys.readouterr()
    code = main([*JM, "--controller", "smc", "--duration", "0.3", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2
    (line,) = error_lines(err)
    assert "--out" in line and "not empty" in line and "--overwrite" in line
    assert "Traceback" not in err
    assert snapshot(out) == first  # the first run's files, byte for byte
    assert siblings(out) == []
    assert_whole_folder(out, ["pid", "ctc"])


def test_overwrite_replaces_the_folder_whole(tmp_path, capsys):
    out = tmp_path / "out"
    assert main([*JM, "--controller", "pid,ctc", "--duration", "0.2", "--out", str(out)]) == 0
    (out / "planted.txt").write_text("an extra file\n")
    (out / "logs" / "stale.csv").write_text("time\n0\n")
    (out / "INCOMPLETE").write_text("an old marker\n")
    code = main([*JM, "--controller", "smc", "--duration", "0.3", "--overwrite",
                 "--out", str(out)])  # fmt: skip
    assert code == 0, capsys.readouterr().err
    assert not (out / "planted.txt").exists()
    assert not (out / "INCOMPLETE").exists()
    doc = assert_whole_folder(out, ["smc"])  # logs/ holds smc.csv alone: stale.csv is gone
    assert doc["status"] == "complete" and doc["not_run"] == []
    assert doc["controllers"]["smc"]["steps"] == 300
    assert siblings(out) == []


def test_overwrite_of_an_empty_folder_and_a_fresh_path(tmp_path):
    (tmp_path / "empty").mkdir()
    for out in (tmp_path / "empty", tmp_path / "new" / "deeper"):
        assert main([*JM, "--controller", "pid", "--duration", "0.1", "--out", str(out)]) == 0
        assert_whole_folder(out, ["pid"])
        assert siblings(out) == []


# ---- (b) concurrency and locks --------------------------------------------------------------


def test_two_runs_started_at_once_one_wins_and_its_csvs_are_whole(tmp_path, runs):
    out = tmp_path / "out"
    long = runs([*JM, "--controller", "pid,ctc", "--duration", "15", "--out", str(out)])
    short = runs([*JM, "--controller", "smc,asmc", "--duration", "0.2", "--out", str(out)])
    (code_long, err_long), (code_short, err_short) = long.finish(), short.finish()
    assert sorted([code_long, code_short]) == [0, 2], (err_long, err_short)
    winner, loser_err = (
        (["pid", "ctc"], err_short) if code_long == 0 else (["smc", "asmc"], err_long)
    )
    assert "Traceback" not in err_long + err_short
    (line,) = error_lines(loser_err)
    assert "--out" in line and ("another run" in line or "not empty" in line), line
    doc = assert_whole_folder(out, winner)
    assert doc["status"] == "complete"
    assert not (out / "INCOMPLETE").exists()
    assert siblings(out) == []


def test_a_run_holding_the_lock_refuses_a_second_one(tmp_path, runs):
    out = tmp_path / "out"
    lock = tmp_path / ".out.lock"
    first = runs([*JM, "--controller", "pid,ctc", "--duration", "30", "--out", str(out)])
    first.wait_for("pid: started")  # its folder and lock are made before its first run
    assert lock.read_text().split() == [str(first.proc.pid), socket.gethostname()]
    second = runs([*JM, "--controller", "smc", "--duration", "0.2", "--out", str(out)])
    code, err = second.finish()
    assert first.proc.poll() is None, "the first run ended too soon for this test"
    assert code == 2 and "Traceback" not in err
    (line,) = error_lines(err)
    assert "another run" in line and str(first.proc.pid) in line and str(lock) in line
    assert not out.exists()  # the first is still writing into its temporary folder
    code, err = first.finish()
    assert code == 0, err
    assert_whole_folder(out, ["pid", "ctc"])
    assert siblings(out) == []


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


@pytest.mark.parametrize("content", ["dead", "garbage\n", ""], ids=["dead-pid", "garbage", "empty"])
def test_a_stale_lock_is_taken_over(content, tmp_path, capsys):
    out = tmp_path / "out"
    lock = tmp_path / ".out.lock"
    lock.write_text(f"{_dead_pid()}\n" if content == "dead" else content)
    code = main([*JM, "--controller", "pid", "--duration", "0.1", "--out", str(out)])
    assert code == 0, capsys.readouterr().err
    assert_whole_folder(out, ["pid"])
    assert siblings(out) == []  # the stale lock is gone with ours


def test_a_live_lock_is_respected(tmp_path, capsys):
    out = tmp_path / "out"
    lock = tmp_path / ".out.lock"
    holder = subprocess.Popen(  # another process holds the lock (flock), as a live run does
        [sys.executable, "-c", "import fcntl, os, sys, time\n"
         f"fd = os.open({str(lock)!r}, os.O_CREAT | os.O_RDWR)\n"
         "fcntl.flock(fd, fcntl.LOCK_EX)\nos.write(fd, f'{os.getpid()}\\n'.encode())\n"
         "print('held', flush=True)\ntime.sleep(60)\n"],
        stdout=subprocess.PIPE, text=True)  # fmt: skip
    try:
        assert holder.stdout.readline().strip() == "held"
        code = main([*JM, "--controller", "pid", "--duration", "0.1", "--out", str(out)])
        err = capsys.readouterr().err
        assert code == 2
        (line,) = error_lines(err)
        assert "another run" in line and str(holder.pid) in line and str(lock) in line
        assert lock.read_text() == f"{holder.pid}\n"  # not taken, not removed
        assert not out.exists() and siblings(out) == [".out.lock"]
    finally:
        holder.kill()
        holder.wait()


# ---- (c) Ctrl-C -----------------------------------------------------------------------------


def test_sigint_keeps_the_finished_runs_and_the_running_ones_partial_log(tmp_path, runs):
    out = tmp_path / "out"
    names = ["pid", "ctc", "smc", "asmc"]
    run = runs(["--robot", "panda", *QUIET, "--controller", ",".join(names), "--duration", "10",
                "--out", str(out)])  # fmt: skip
    run.wait_for("pid: done")
    run.wait_for("ctc: started")
    time.sleep(0.2)  # ctc is under way (a 10 s run takes about a second)
    run.proc.send_signal(signal.SIGINT)
    code, err = run.finish()
    assert code == 130, err
    assert "Traceback" not in err
    assert "interrupted" in err and "ctc: done" not in err
    assert out.is_dir() and siblings(out) == []
    incomplete = (out / "INCOMPLETE").read_text()
    assert "ctc" in incomplete and "smc" in incomplete and "asmc" in incomplete
    doc = metrics(out)
    assert doc["status"] == "incomplete"
    assert doc["not_run"] == ["smc", "asmc"]
    assert list(doc["controllers"]) == ["pid", "ctc"]
    pid, ctc = doc["controllers"]["pid"], doc["controllers"]["ctc"]
    assert pid["completed"] is True and pid["steps"] == 10_000
    assert ctc["completed"] is False and 0 < ctc["steps"] < 10_000
    assert "interrupted" in ctc["message"]
    assert math.isfinite(ctc["rms_error"]) and ctc["rms_error"] > 0
    assert sorted(p.name for p in (out / "logs").iterdir()) == ["ctc.csv", "pid.csv"]
    for name in ("pid", "ctc"):
        _, rows = read_log(out / "logs" / f"{name}.csv")
        assert len(rows) == doc["controllers"][name]["steps"]
    assert no_nan((out / "scenario.json").read_text())["robot"]["name"] == "panda"


def test_a_process_the_tests_interrupt_takes_ctrl_c_where_the_suite_ignores_it():
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)  # the suite as a background job
    try:
        proc = subprocess.Popen(
            [sys.executable, "-c", "import signal; print(signal.getsignal(signal.SIGINT) is "
             "signal.default_int_handler)"],
            stdout=subprocess.PIPE, text=True, preexec_fn=sigint_default,
        )  # fmt: skip
    finally:
        signal.signal(signal.SIGINT, previous)
    assert proc.communicate(timeout=60)[0].strip() == "True"


def test_a_process_that_ignores_ctrl_c_still_ignores_it_while_a_file_is_written():
    # a run started by nohup (or as a background job) is meant not to stop on Ctrl-C: holding
    # Ctrl-C back while a file is written must not turn an ignored one into a KeyboardInterrupt
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with deferred_interrupt():
            signal.raise_signal(signal.SIGINT)
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    except KeyboardInterrupt:
        pytest.fail("a Ctrl-C the process ignores was raised as KeyboardInterrupt")
    finally:
        signal.signal(signal.SIGINT, previous)


LATE = """
import atexit, signal, sys, time
from cobot_uk.cli.common import leave

def teardown():  # as a process pool's, as the interpreter ends
    signal.raise_signal(signal.SIGINT)  # Ctrl-C after the command returned
    time.sleep(0.2)

atexit.register(teardown)
print("results written", flush=True)
leave(0)
"""


def test_a_ctrl_c_as_the_interpreter_ends_is_130_with_one_line_not_0_with_a_traceback():
    # reproduce_paper.py's window: main returned 0, its pool's teardown took the Ctrl-C
    proc = subprocess.run([sys.executable, "-c", LATE], capture_output=True, text=True,
                          env=env(ROOT), timeout=60, preexec_fn=sigint_default)  # fmt: skip
    assert proc.stdout == "results written\n"
    assert proc.returncode == 130, proc.stderr
    assert proc.stderr.strip() == (
        "interrupted (after the command had finished: what it wrote is whole)"
    ), proc.stderr


def _in_a_finalizer():
    class Finalized:
        def __del__(self):
            signal.raise_signal(signal.SIGINT)  # Ctrl-C while a finalizer runs
            sum(range(1000))  # its KeyboardInterrupt is raised here, and ignored by Python

    Finalized()


def _in_a_ctypes_callback():
    import ctypes

    def callback():
        signal.raise_signal(signal.SIGINT)  # Ctrl-C in a ctypes callback (numba compiling)
        sum(range(1000))

    ctypes.CFUNCTYPE(None)(callback)()


@pytest.mark.parametrize("cut", ["metrics.json", "pid.csv"])
def test_a_full_disk_leaves_no_cut_metrics_json_or_log(cut, tmp_path, monkeypatch, capsys):
    """The disk fills as the file is written (half of it written): metrics.json and the logs
    are written beside and renamed into place, so none is left 0-byte or cut short; the
    error names the file asked for, not the temporary one."""
    write_text, open_ = Path.write_text, Path.open

    def full(path, written):
        written.write("half a line")  # what the disk took before it filled
        written.flush()
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))

    def text(self, data, *args, **kwargs):
        if cut in self.name:
            with open_(self, "w") as fh:
                full(self, fh)
        return write_text(self, data, *args, **kwargs)

    def opened(self, mode="r", *args, **kwargs):
        fh = open_(self, mode, *args, **kwargs)
        if cut in self.name and "w" in mode:
            with fh:
                full(self, fh)
        return fh

    monkeypatch.setattr(Path, "write_text", text)
    monkeypatch.setattr(Path, "open", opened)
    monkeypatch.setenv("COBOT_UK_COMPILED", "0")
    out = tmp_path / "out"
    assert main([*PLOTTED[:3], "pid", *PLOTTED[4:], "--no-plots", "--no-animation",
                 "--out", str(out)]) == 1  # fmt: skip
    err = capsys.readouterr().err
    (line,) = error_lines(err)
    named = out / ("logs/pid.csv" if cut == "pid.csv" else cut)
    assert line.startswith(f"error: {named}: No space left on device"), line
    assert ".tmp-" not in err and "Traceback" not in err
    assert not [p for p in tmp_path.rglob("*") if cut in p.name]  # neither cut nor temporary
    assert "No space left" in (out / INCOMPLETE).read_text()


@pytest.mark.parametrize("where", [_in_a_finalizer, _in_a_ctypes_callback],
                         ids=["finalizer", "ctypes-callback"])  # fmt: skip
def test_a_ctrl_c_python_would_ignore_still_stops_a_command(where, sigint_raises, capsys):
    from cobot_uk.cli.common import guarded

    @guarded
    def command(argv):
        where()
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline:  # work going on: the Ctrl-C must stop it
            time.sleep(0.01)
        return 0

    start = time.monotonic()
    assert command([]) == 130
    assert time.monotonic() - start < 5.0
    err = capsys.readouterr().err
    assert err.strip() == "interrupted", err  # no "Exception ignored", no traceback


WORKERS = """
import sys
from cobot_uk.cli.common import guarded
from cobot_uk.experiments.campaign import Job, run_campaign
from cobot_uk.scenario.defaults import default_scenario

@guarded
def main(argv):
    sc = default_scenario("joint_module", "sine")
    jobs = [Job(sc, "pid", duration_s=0.05), Job(sc, "ctc", duration_s=60.0)]
    run_campaign(jobs, engine="process", workers=2,
                 progress=lambda d, t, r: print(f"[{d}/{t}]", file=sys.stderr, flush=True))
    return 0

raise SystemExit(main(None))
"""


@pytest.mark.slow
def test_ctrl_c_to_a_process_pool_is_one_line_the_workers_print_nothing(tmp_path):
    # as reproduce_paper.py's jobs: one worker idle, one running; a Ctrl-C that reaches the
    # workers (a terminal's reaches every process of the group) is not theirs to handle
    import psutil

    proc = subprocess.Popen(
        [sys.executable, "-c", WORKERS], stderr=subprocess.PIPE, text=True, cwd=tmp_path,
        env=env(ROOT), start_new_session=True, preexec_fn=sigint_default,
    )  # fmt: skip
    try:
        for line in proc.stderr:
            if line.startswith("[1/2]"):
                break
        workers = psutil.Process(proc.pid).children()
        assert workers
        for worker in workers:
            worker.send_signal(signal.SIGINT)
        time.sleep(2.0)
        assert all(w.is_running() for w in workers)  # none died of it (the pool still whole)
        os.killpg(proc.pid, signal.SIGINT)
        err = proc.communicate(timeout=60)[1]
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, err
    assert err.strip() == "interrupted", err  # no "Process SpawnProcess-1: Traceback ..."


# ---- (d) divergence -------------------------------------------------------------------------

NAN_CONTROLLER = '''
import numpy as np

from cobot_uk.controllers.computed_torque import ComputedTorqueController


class NaNAfter(ComputedTorqueController):
    """Computed torque until t = 0.3 s, then a non-finite command."""

    name = "nan-after"

    def compute(self, state, t, task):
        tau = super().compute(state, t, task)
        return np.full_like(tau, np.nan) if t >= 0.3 else tau
'''


def test_a_diverging_controller_of_ones_own_is_kept_and_reported(tmp_path, runs):
    (tmp_path / "own_controllers.py").write_text(NAN_CONTROLLER)
    own = "own_controllers:NaNAfter"
    out = tmp_path / "out"
    run = runs([*JM, "--controller", f"{own},ctc", "--duration", "0.5", "--out", str(out)],
               extra_path=(tmp_path,))  # fmt: skip
    code, err = run.finish()
    assert code == 1, err
    assert "Traceback" not in err
    (line,) = error_lines(err)
    assert "diverged" in line and own in line
    assert own in (out / "INCOMPLETE").read_text()
    assert "ctc" not in (out / "INCOMPLETE").read_text().replace(own, "")
    doc = metrics(out)  # no NaN anywhere in the JSON
    assert doc["status"] == "incomplete" and doc["not_run"] == []
    bad, good = doc["controllers"][own], doc["controllers"]["ctc"]
    assert bad["completed"] is False and bad["steps"] == 300
    assert "non-finite" in bad["message"] and "torque" in bad["message"]
    assert "rad/s" not in bad["message"]  # not blamed on the speed
    assert isinstance(bad["rms_error"], float) and math.isfinite(bad["rms_error"])
    assert bad["rms_error"] > 0
    assert good["completed"] is True and good["steps"] == 500
    header, rows = read_log(out / "logs" / "own_controllers_NaNAfter.csv")
    assert len(rows) == 300
    last = dict(zip(header, rows[-1], strict=True))
    assert last["time[s]"] == pytest.approx(0.299)
    assert last["q_ref[joint1][rad]"] != 0.0 and last["qdot_ref[joint1][rad/s]"] != 0.0
    assert last["q_ref[joint1][rad]"] == pytest.approx(
        rows[-2][header.index("q_ref[joint1][rad]")], abs=0.01
    )
    _, rows = read_log(out / "logs" / "ctc.csv")
    assert len(rows) == 500
    assert siblings(out) == []


def test_a_run_stopped_at_its_first_step_is_reported_not_a_traceback(tmp_path, capsys):
    out = tmp_path / "out"
    # an initial offset beyond the tracking-error bound is refused before anything is written
    code = main([*JM, "--controller", "pid,ctc", "--initial-offset", "120", "--duration", "0.2",
                 "--out", str(out)])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err and not out.exists()
    assert "task.initial_offset_deg = 120 deg is beyond simulation.max_joint_error_deg" in err
    # a run stopped at its first step all the same (the bound tightened through the API) has
    # an empty log whose metrics are missing numbers, not zeros and not a traceback
    sim = build_simulation(_joint_sine(), "pid")
    sim.max_error = np.deg2rad(1.0)
    result = _stopped(sim).result
    assert result.steps == 0
    m = tracking_metrics(result)
    assert not m.completed and np.isnan(m.rms_error) and np.isnan(m.per_joint_max_error[0])


# ---- (e) the divergence rules ---------------------------------------------------------------


def _joint_sine(**simulation):
    return scenario_from_mapping(
        {
            "robot": {"name": "joint_module"},
            "task": {"kind": "sine", "duration_s": 0.5, "initial_offset_deg": 20.0},
            "simulation": simulation,
        }
    )


def _stopped(sim, duration=0.5) -> SimulationDivergedError:
    with pytest.raises(SimulationDivergedError) as info:
        sim.run(duration)
    result = info.value.result
    assert result is not None and result.completed is False
    assert result.message == str(info.value)
    assert np.isfinite(result.q).all() and np.isfinite(result.tau_cmd).all()
    return info.value


class _WrongWay(ComputedTorqueController):
    """Computed torque with the sign turned: it pushes away from the reference (a runaway)."""

    name = "wrong-way"

    def compute(self, state, t, task):
        tau = super().compute(state, t, task)
        tau *= -1.0
        return tau


def _wrong_way(scenario):
    sim = build_simulation(scenario, "ctc")
    sim.controller = _WrongWay(sim.controller.context)
    return sim


def test_a_sustained_over_limit_torque_stops_the_run_set_on_the_simulation():
    sim = _wrong_way(_joint_sine())
    sim.max_torque_ratio, sim.torque_fault_s = 0.01, 0.05  # ~0.5 N m: always exceeded
    exc = _stopped(sim)
    message = str(exc)
    assert "torque command" in message and "stayed beyond 0.01x its limit" in message
    assert "0.05 s" in message and "joint1" in message
    assert "rad/s" not in message and "max_speed" not in message
    assert exc.result.steps >= 49  # only after torque_fault_s of it, without a break


def test_a_sustained_over_limit_torque_stops_the_run_set_in_the_scenario():
    sim = _wrong_way(_joint_sine(max_torque_ratio=0.01, torque_fault_s=0.1))
    assert sim.max_torque_ratio == 0.01 and sim.torque_fault_s == 0.1
    exc = _stopped(sim)
    assert "stayed beyond 0.01x its limit" in str(exc) and exc.result.steps >= 99
    assert "while the error did not fall" in str(exc)


def test_a_saturated_command_that_is_getting_there_is_not_a_fault():
    # the Panda's step at its tuned gains: the wrist's command stays beyond 10x its limit for
    # 0.6 s and more while the joint moves to the target; with torque_fault_s = 0.2 s the
    # duration alone would call it a fault, the falling error says it is not one
    scenario = default_scenario("panda", "step")
    scenario = replace(scenario, simulation=replace(scenario.simulation, torque_fault_s=0.2))
    sim = build_simulation(scenario, "ctc")
    result = sim.run(2.0)
    beyond = (np.abs(result.tau_cmd) > 10.0 * sim.actuator.torque_limit).any(axis=1)
    streak = longest = 0
    for b in beyond:
        streak = streak + 1 if b else 0
        longest = max(longest, streak)
    assert result.completed and longest > 400  # 0.4 s beyond, twice torque_fault_s


def test_an_over_limit_torque_shorter_than_the_fault_time_is_not_a_fault():
    sim = build_simulation(_joint_sine(max_torque_ratio=0.01, torque_fault_s=1.0), "ctc")
    result = sim.run(0.5)  # beyond 0.01x for the whole 0.5 s: still shorter than 1 s
    assert result.completed and result.steps == 500


def test_the_tracking_error_bound_stops_the_run():
    sim = build_simulation(_joint_sine(max_joint_error_deg=25.0), "pid")  # 20 deg offset
    assert sim.max_error == pytest.approx(np.deg2rad(25.0))
    sim.max_error = np.deg2rad(10.0)
    exc = _stopped(sim)
    assert "tracking error" in str(exc) and "max_error" in str(exc) and "joint1" in str(exc)
    assert "rad/s" not in str(exc)
    sim = build_simulation(_joint_sine(), "pid")
    sim.max_error = np.deg2rad(5.0)
    assert "tracking error" in str(_stopped(sim))


@pytest.mark.parametrize("controller", ["uk-arc", "osc", "pid"])
def test_the_task_error_bound_stops_an_end_effector_run(controller):
    scenario = default_scenario("panda", "circle")
    scenario = replace(
        scenario,
        task=replace(scenario.task, initial_offset_deg=5.0, duration_s=0.2),
        simulation=replace(scenario.simulation, max_task_error_mm=1.0),
    )
    exc = _stopped(build_simulation(scenario, controller), 0.2)
    assert "position error" in str(exc) and "max_task_error 0.001 m" in str(exc)


@pytest.mark.parametrize("controller", ["uk-arc", "ctc", "pid"])
def test_a_normal_step_response_is_not_stopped_by_the_defaults(controller):
    scenario = default_scenario("panda", "step")
    sim = build_simulation(scenario, controller)
    assert (sim.max_torque_ratio, sim.torque_fault_s) == (10.0, 1.0)
    assert sim.max_error == pytest.approx(np.deg2rad(90.0))
    result = sim.run(scenario.task.duration_s)
    assert result.completed and result.steps == round(scenario.task.duration_s / sim.dt)


def test_an_unfinished_overwrite_keeps_the_finished_results_it_was_to_replace(tmp_path):
    from cobot_uk.outputs import INCOMPLETE_FILE

    out = tmp_path / "out"
    out.mkdir()
    (out / "metrics.json").write_text("{}")  # a finished run's results
    folder = OutputFolder(out, overwrite=True)
    with pytest.raises(KeyboardInterrupt), folder as tmp:
        (tmp / "logs").mkdir()
        raise KeyboardInterrupt
    assert (out / "metrics.json").read_text() == "{}" and not (out / INCOMPLETE_FILE).exists()
    assert folder.placed != out and (folder.placed / INCOMPLETE_FILE).exists()
    assert folder.placed.name.startswith("out.incomplete-")
    # a finished one does replace them whole
    with OutputFolder(out, overwrite=True) as tmp:
        (tmp / "new.txt").write_text("x")
    assert sorted(p.name for p in out.iterdir()) == ["new.txt"]


# ---- (f) paths: links, one lock per folder ----------------------------------------------------


def test_a_symlinked_out_keeps_its_link_and_the_results_go_into_its_folder(tmp_path, capsys):
    target = tmp_path / "data" / "run42"
    link = tmp_path / "latest"
    link.symlink_to(target, target_is_directory=True)  # dangling: the folder is made
    assert main([*JM, "--controller", "pid", "--duration", "0.1", "--out", str(link)]) == 0
    assert link.is_symlink() and link.resolve() == target.resolve()
    assert_whole_folder(target, ["pid"])
    # --overwrite through the link replaces the folder it points at, and keeps the link
    code = main([*JM, "--controller", "ctc", "--duration", "0.1", "--out", str(link),
                 "--overwrite"])  # fmt: skip
    assert code == 0, capsys.readouterr().err
    assert link.is_symlink() and link.resolve() == target.resolve()
    assert_whole_folder(target, ["ctc"])
    assert siblings(target) == [] and siblings(link) == []


def test_a_link_and_its_folder_take_one_lock(tmp_path):
    from cobot_uk.errors import ScenarioError
    from cobot_uk.outputs import FolderLock

    folder = tmp_path / "c"
    folder.mkdir()
    (tmp_path / "link").symlink_to(folder)
    for other in (tmp_path / "link", tmp_path / "x" / ".." / "c", Path(os.path.relpath(folder))):
        with FolderLock(folder), pytest.raises(ScenarioError, match="another run"):
            FolderLock(other).__enter__()
    assert not (tmp_path / ".c.lock").exists() and not (tmp_path / ".link.lock").exists()


def test_a_loop_of_links_is_refused_naming_the_flag(tmp_path, capsys):
    (tmp_path / "a").symlink_to(tmp_path / "b")
    (tmp_path / "b").symlink_to(tmp_path / "a")
    assert main([*JM, "--controller", "pid", "--out", str(tmp_path / "a")]) == 2
    (line,) = error_lines(capsys.readouterr().err)
    assert "--out" in line and "loop" in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a", "b"]


# ---- (g) a full disk: what finished is found, no lock is left -------------------------------


def _no_space(*args, **kwargs):
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def test_a_full_disk_as_the_lock_is_written_leaves_no_lock(tmp_path, monkeypatch):
    from cobot_uk.errors import ScenarioError
    from cobot_uk.outputs import FolderLock, OutputFolder

    monkeypatch.setattr(os, "pwrite", _no_space)  # 0 bytes free: the pid cannot be written
    for take in (lambda: FolderLock(tmp_path / "c").__enter__(),
                 lambda: OutputFolder(tmp_path / "out").__enter__()):  # fmt: skip
        with pytest.raises(ScenarioError, match="No space left on device"):
            take()
    assert list(tmp_path.iterdir()) == []  # no .c.lock, no .out.lock, no temporary folder


def test_a_full_disk_while_results_are_written_says_where_they_are_and_leaves_no_lock(
    tmp_path, monkeypatch
):
    from cobot_uk.outputs import INCOMPLETE_FILE, OutputFolder

    out = tmp_path / "out"
    folder = OutputFolder(out)
    write_text = Path.write_text

    def full(self, *args, **kwargs):  # the disk fills as the results are written
        if self.name in ("metrics.json", INCOMPLETE_FILE):
            _no_space()
        return write_text(self, *args, **kwargs)

    with pytest.raises(OSError, match="No space left") as err, folder as tmp:
        (tmp / "logs").mkdir()
        (tmp / "logs" / "pid.csv").write_text("t,q\n0,0\n")  # a finished log
        monkeypatch.setattr(Path, "write_text", full)
        (tmp / "metrics.json").write_text("{}")
    monkeypatch.undo()
    placed = folder.placed
    assert placed.name.startswith("out.incomplete-") and not out.exists()  # marked by its name
    assert (placed / "logs" / "pid.csv").read_text() == "t,q\n0,0\n"
    assert err.value.__notes__ == [f"what finished is in {placed}, marked incomplete"]
    assert sorted(p.name for p in tmp_path.iterdir()) == [placed.name]  # no lock, no temp
    # with room for INCOMPLETE, the results go into place marked by it
    with pytest.raises(OSError), OutputFolder(out) as tmp:
        (tmp / "a.txt").write_text("x")
        _no_space()
    assert (out / "a.txt").exists() and "No space left" in (out / INCOMPLETE_FILE).read_text()


# ---- (h) what a writer killed outright left: cleaned on the next run into the folder ------


def test_temporary_folders_a_killed_writer_left_are_cleaned_by_the_next_run(tmp_path):
    from cobot_uk.outputs import FolderLock, OutputFolder

    dead, here = _dead_pid(), socket.gethostname()
    out = tmp_path / "out"
    out.mkdir()
    left = [tmp_path / f".out.tmp-{dead}-a1b2c3", tmp_path / f".out.old-{dead}-d4e5f6"]
    for p in left:
        p.mkdir()
        (p / "pid.csv").write_text("t\n")
    (out / f".campaign.json.tmp-{dead}-0a0b0c").write_text("{")  # an atomic write cut short
    other = tmp_path / ".out.tmp-424242-ffffff"  # another pid's: not the lock's writer
    other.mkdir()
    (tmp_path / ".out.lock").write_text(f"{dead}\n{here}\n")  # as kill -9 left it
    with OutputFolder(out, overwrite=True) as tmp:
        (tmp / "a.txt").write_text("x")
    assert sorted(p.name for p in tmp_path.iterdir()) == [other.name, "out"]
    assert sorted(p.name for p in out.iterdir()) == ["a.txt"]
    # left alone: a writer on another host sharing the folder, one that still runs (this
    # test's parent, started before its lock), and a lock that names no host
    for owner in (f"{dead}\nother-host\n", f"{os.getppid()}\n{here}\n", f"{dead}\n"):
        pid = owner.split()[0]
        kept = tmp_path / f".out.tmp-{pid}-123456"
        kept.mkdir()
        (tmp_path / ".out.lock").write_text(owner)
        with FolderLock(out) as lock:
            assert lock.cleaned == [] and kept.is_dir()
        kept.rmdir()


# ---- (g) a controller of one's own that fails, an error nobody foresaw ----------------------

FAILING_CONTROLLER = '''
import numpy as np

from cobot_uk.controllers.computed_torque import ComputedTorqueController


class Fails(ComputedTorqueController):
    """Computed torque until t = 0.1 s, then {what}."""

    name = "fails"

    def compute(self, state, t, task):
        tau = super().compute(state, t, task)
        if t >= 0.1:
            {what}
        return tau
'''


@pytest.mark.parametrize(
    ("what", "shown"),
    [
        ("raise ValueError('the law broke')", "its compute raised ValueError: the law broke"),
        ("raise SystemExit(0)", "its compute raised SystemExit: 0"),
        ("np.zeros(10**13)", "its compute raised MemoryError: Unable to allocate"),
        ("return np.zeros(2)", "its compute returned an array of shape (2,); a joint torque "
                               "command is a NumPy array of 1 real number [N m], shape (1,)"),
        ("return list(tau)", "its compute returned a list of 1"),
    ],
    ids=["raises", "SystemExit-0", "huge-allocation", "wrong-length", "a-list"],
)  # fmt: skip
def test_a_failing_controller_of_ones_own_is_a_failed_run_and_what_finished_is_kept(
    what, shown, tmp_path, monkeypatch, capsys
):
    module = f"fails_{abs(hash(what))}"
    (tmp_path / f"{module}.py").write_text(FAILING_CONTROLLER.format(what=what))
    monkeypatch.syspath_prepend(str(tmp_path))
    own, out = f"{module}:Fails", tmp_path / "out"
    code = main([*JM, "--controller", f"pid,{own},ctc", "--duration", "0.2", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 1, err
    assert "Traceback" not in err
    (line,) = error_lines(err)
    assert f"1 run(s) failed: {own}: controller 'fails' on 'joint_module' failed at " in line
    assert "t = 0.1000 s (step 100)" in line and shown in line
    doc = metrics(out)  # the finished runs' metrics and the failed one's, no NaN
    assert doc["status"] == "incomplete" and doc["not_run"] == [] and doc["missing"] == []
    assert list(doc["controllers"]) == ["pid", own, "ctc"]
    bad = doc["controllers"][own]
    assert bad["completed"] is False and bad["steps"] == 100 and shown in bad["message"]
    assert doc["controllers"]["pid"]["completed"] and doc["controllers"]["ctc"]["steps"] == 200
    _, rows = read_log(out / "logs" / f"{module}_Fails.csv")
    assert len(rows) == 100  # its partial log
    assert f"{own} failed: controller 'fails'" in (out / "INCOMPLETE").read_text()
    trace = out / "logs" / f"{module}_Fails.traceback.txt"
    assert trace.exists() == ("raise" in what or "zeros(10" in what)
    if trace.exists():
        assert "Traceback" in trace.read_text() and str(trace) in line
        assert f"{module}.py:" in line  # where it was raised
    assert siblings(out) == []


def test_an_error_nobody_foresaw_is_one_line_and_keeps_what_finished(tmp_path, monkeypatch,
                                                                       capsys):  # fmt: skip
    from cobot_uk.cli import run_arm

    bar = run_arm.ProgressBar

    def progress(name):  # an error of the library itself, in the loop, as ctc starts
        if name == "ctc":
            raise ZeroDivisionError("a bug of the library")
        return bar(name)

    monkeypatch.setattr(run_arm, "ProgressBar", progress)
    out = tmp_path / "out"
    code = main([*JM, "--controller", "pid,ctc,smc", "--duration", "0.1", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 1 and "Traceback" not in err
    (line,) = error_lines(err)
    assert line.startswith("error: ZeroDivisionError: a bug of the library (unexpected: raised "
                           f"at {__file__}:")  # fmt: skip
    assert "please report it" in line
    doc = metrics(out)
    assert list(doc["controllers"]) == ["pid"] and doc["not_run"] == ["ctc", "smc"]
    assert doc["status"] == "incomplete" and doc["controllers"]["pid"]["completed"]
    assert (
        (out / "INCOMPLETE")
        .read_text()
        .endswith("- stopped by ZeroDivisionError: a bug of the library; not run: ctc, smc\n")
    )
    assert siblings(out) == []


# ---- (g) Ctrl-C while the plots and the animation are written -------------------------------

PLOTTED = ["--robot", "joint_module", "--controller", "pid,ctc", "--duration", "0.1"]


def _hidden(out: Path) -> list[str]:
    return sorted(str(p.relative_to(out)) for p in out.rglob(".*"))


@pytest.mark.parametrize(
    ("target", "missing"),
    [
        ("cobot_uk.analysis.plots.plot_error", ["error.png", "current.png", "animation.html"]),
        ("cobot_uk.viewer.RobotScene.animation", ["animation.html"]),
    ],
    ids=["during-the-plots", "during-the-animation"],
)
def test_ctrl_c_while_the_outputs_are_written_is_said_alike_in_metrics_and_incomplete(
    target, missing, tmp_path, monkeypatch, capsys
):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(target, interrupted)
    out = tmp_path / "out"
    assert main([*PLOTTED, "--out", str(out)]) == 130
    err = capsys.readouterr().err
    assert "Traceback" not in err and f"marked {INCOMPLETE}" in err
    doc = metrics(out)
    assert doc["status"] == "incomplete" and doc["missing"] == missing and doc["not_run"] == []
    text = (out / INCOMPLETE).read_text()
    assert "interrupted (Ctrl-C) while the plots and the animation were written" in text
    assert f"not written: {', '.join(missing)}" in text
    written = {"tracking.png", "error.png", "current.png", "animation.html"} - set(missing)
    assert written <= {p.name for p in out.iterdir()}
    assert not set(missing) & {p.name for p in out.iterdir()}
    assert _hidden(out) == [] and siblings(out) == []


def test_ctrl_c_as_the_metrics_are_written_after_the_runs_is_said_alike(tmp_path, monkeypatch,
                                                                        capsys):  # fmt: skip
    from cobot_uk.cli import run_results

    write, calls = run_results.write_results, []

    def interrupted_once(*args, **kwargs):  # Ctrl-C in the middle of metrics.json
        calls.append(1)
        if len(calls) == 1:
            (args[0] / "metrics.json").write_text('{"status": "compl')
            raise KeyboardInterrupt
        return write(*args, **kwargs)

    monkeypatch.setattr(run_results, "write_results", interrupted_once)
    out = tmp_path / "out"
    assert main([*PLOTTED, "--out", str(out)]) == 130
    assert "Traceback" not in capsys.readouterr().err
    doc = metrics(out)  # whole again, and saying what INCOMPLETE says
    files = ["tracking.png", "error.png", "current.png", "animation.html"]
    assert doc["status"] == "incomplete" and doc["missing"] == files
    assert list(doc["controllers"]) == ["pid", "ctc"]
    assert f"not written: {', '.join(files)}" in (out / INCOMPLETE).read_text()


def test_ctrl_c_once_everything_is_written_leaves_the_folder_whole(tmp_path, monkeypatch,
                                                                    capsys):  # fmt: skip
    done = OutputFolder.done

    def late(self):  # Ctrl-C just after the last output, on the way out of the folder
        done(self)
        raise KeyboardInterrupt

    monkeypatch.setattr(OutputFolder, "done", late)
    out = tmp_path / "out"
    assert main([*PLOTTED, "--out", str(out)]) == 130
    err = capsys.readouterr().err
    assert "whole: it had all been written" in err and "Traceback" not in err
    doc = metrics(out)
    assert doc["status"] == "complete" and doc["missing"] == [] and doc["not_run"] == []
    assert not (out / INCOMPLETE).exists() and (out / "animation.html").exists()


def test_ctrl_c_as_the_folder_is_made_leaves_nothing_behind(tmp_path, monkeypatch):
    made = Path.mkdir

    def mkdir(self, *args, **kwargs):  # Ctrl-C just after the temporary folder is made
        made(self, *args, **kwargs)
        if ".tmp-" in self.name:
            raise KeyboardInterrupt

    monkeypatch.setattr(Path, "mkdir", mkdir)
    folder = OutputFolder(tmp_path / "out")
    with pytest.raises(KeyboardInterrupt):
        folder.__enter__()
    assert list(tmp_path.iterdir()) == [] and folder.tmp is None  # no .out.tmp-*, no lock


def test_a_file_written_atomically_is_whole_or_absent(tmp_path):
    path = tmp_path / "plot.png"
    with pytest.raises(KeyboardInterrupt), replaced_atomically(path) as tmp:
        tmp.write_bytes(b"half a fi")
        raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == []
    with replaced_atomically(path) as tmp:
        tmp.write_bytes(b"whole")
    assert path.read_bytes() == b"whole" and list(tmp_path.iterdir()) == [path]


# ---- (h) a first controller stopped at its first step ---------------------------------------

AT_ONCE = '''
import numpy as np

from cobot_uk.controllers.computed_torque import ComputedTorqueController


class AtOnce(ComputedTorqueController):
    """A non-finite command from the first step on."""

    name = "at-once"

    def compute(self, state, t, task):
        return np.full(self.n, np.nan)
'''


def test_a_first_controller_stopped_at_its_first_step_leaves_the_animation_to_the_next(
    tmp_path, monkeypatch, capsys
):
    (tmp_path / "at_once.py").write_text(AT_ONCE)
    monkeypatch.syspath_prepend(str(tmp_path))
    out = tmp_path / "out"
    argv = ["--robot", "joint_module", "--duration", "0.1"]
    assert main([*argv, "--controller", "at_once:AtOnce,ctc", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err and "IndexError" not in err
    assert "animation.html shows ctc (at_once:AtOnce stopped at its first step)" in err
    assert "cobot_uk: joint_module / ctc" in (out / "animation.html").read_text()
    assert {"tracking.png", "error.png", "current.png"} <= {p.name for p in out.iterdir()}
    doc = metrics(out)
    assert doc["controllers"]["at_once:AtOnce"]["steps"] == 0 and doc["missing"] == []
    # alone, it leaves nothing to animate: said in metrics.json and INCOMPLETE alike
    out = tmp_path / "alone"
    assert main([*argv, "--controller", "at_once:AtOnce", "--out", str(out)]) == 1
    assert "Traceback" not in capsys.readouterr().err
    doc = metrics(out)
    assert doc["missing"] == ["animation.html"] and doc["status"] == "incomplete"
    assert not (out / "animation.html").exists() and (out / "tracking.png").exists()
    text = (out / INCOMPLETE).read_text()
    assert "animation.html not written: no run got past its first step" in text


def test_save_animation_refuses_a_run_without_a_step(tmp_path):
    from cobot_uk.errors import InvalidParameterError
    from cobot_uk.scenario.build import resolve_robot
    from cobot_uk.viewer import save_animation

    scenario = _joint_sine()
    sim = build_simulation(scenario, "pid")
    sim.max_error = np.deg2rad(1.0)
    result = _stopped(sim).result
    with pytest.raises(InvalidParameterError, match="'pid' has no step to animate"):
        save_animation(resolve_robot(scenario), result, tmp_path / "a.html")
    assert list(tmp_path.iterdir()) == []


# ---- review fixes of issue 19 ---------------------------------------------------------------


def test_the_plots_written_are_the_ones_plot_files_names(tmp_path, monkeypatch, capsys):
    # one list of the plot files (analysis.PLOT_FILES): a plot added there is written and
    # checked as the others, not reported missing by a list of its own elsewhere
    import cobot_uk.analysis
    from cobot_uk.analysis import plots
    from cobot_uk.cli import run_results

    files = ("power.png",)
    for module in (cobot_uk.analysis, plots, run_results):
        monkeypatch.setattr(module, "PLOT_FILES", files, raising=False)
    monkeypatch.setattr(plots, "plot_all", lambda results, out: (out / "power.png").write_text(""))
    out = tmp_path / "out"
    assert main([*PLOTTED, "--no-animation", "--out", str(out)]) == 0, capsys.readouterr().err
    doc = metrics(out)
    assert doc["status"] == "complete" and doc["missing"] == []
    assert (out / "power.png").exists() and not (out / INCOMPLETE).exists()


def _stopped_in_the_loop(monkeypatch):
    from cobot_uk.cli import run_arm

    bar = run_arm.ProgressBar

    def progress(name):
        if name == "ctc":
            raise ZeroDivisionError("a bug\n  of the library")
        return bar(name)

    monkeypatch.setattr(run_arm, "ProgressBar", progress)


def _stopped_in_the_plots(monkeypatch):
    from cobot_uk.analysis import plots

    def plot_all(*args, **kwargs):
        raise ZeroDivisionError("a bug\n  of the library")

    monkeypatch.setattr(plots, "plot_all", plot_all)


@pytest.mark.parametrize(
    ("where", "said"),
    [
        (_stopped_in_the_loop, "; not run: ctc\n"),
        (_stopped_in_the_plots, " while the plots and the animation were written; not "),
    ],
    ids=["in-the-loop", "in-the-plots"],
)
def test_why_a_run_stopped_is_said_one_way_on_one_line(where, said, tmp_path, monkeypatch,
                                                       capsys):  # fmt: skip
    # one text for a run stopped by an exception, wherever it stopped (the loop, the outputs,
    # the folder itself): its message on one line, as INCOMPLETE lists one reason a line
    where(monkeypatch)
    out = tmp_path / "out"
    assert main([*PLOTTED, "--no-animation", "--out", str(out)]) == 1, capsys.readouterr().err
    text = (out / INCOMPLETE).read_text()
    assert "- stopped by ZeroDivisionError: a bug of the library" + said in text, text
    with pytest.raises(ZeroDivisionError), OutputFolder(tmp_path / "o2"):
        raise ZeroDivisionError("a bug\n  of the library")
    assert (
        (tmp_path / "o2" / INCOMPLETE)
        .read_text()
        .endswith("- stopped by ZeroDivisionError: a bug of the library\n")
    )
    with pytest.raises(ZeroDivisionError), OutputFolder(tmp_path / "o3"):
        raise ZeroDivisionError  # no message: no dangling ": "
    assert (tmp_path / "o3" / INCOMPLETE).read_text().endswith("- stopped by ZeroDivisionError\n")


def test_a_full_disk_in_a_run_names_where_the_results_are_not_the_temporary_folder(
    tmp_path, monkeypatch, capsys
):
    from cobot_uk.simulation.result import RunResult

    save = RunResult.save

    def full(self, path, *args, **kwargs):  # the disk fills as ctc's log is written
        if self.controller == "ctc":
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        return save(self, path, *args, **kwargs)

    monkeypatch.setattr(RunResult, "save", full)
    out = tmp_path / "out"
    assert main([*PLOTTED, "--no-animation", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    (line,) = error_lines(err)
    assert line == (
        f"error: {out}/logs/ctc.csv: No space left on device (the run could not write its "
        f"results) (what finished is in {out}, marked incomplete)"
    )
    assert ".tmp-" not in err and "Traceback" not in err
    assert (out / "logs" / "pid.csv").exists() and "No space left" in (out / INCOMPLETE).read_text()
    assert siblings(out) == []


@pytest.mark.parametrize("where", [_in_a_finalizer, _in_a_ctypes_callback],
                         ids=["finalizer", "ctypes-callback"])  # fmt: skip
def test_a_ctrl_c_python_ignored_just_before_a_command_ends_is_not_lost(where, sigint_raises):
    from cobot_uk.cli.common import interrupts_not_lost

    start = time.monotonic()
    with pytest.raises(KeyboardInterrupt), interrupts_not_lost(poll_s=30.0):
        where()  # and the block ends before the watcher looks again
    assert time.monotonic() - start < 5.0


def test_a_ctrl_c_delivered_again_as_a_command_ends_lands_in_it_not_after(sigint_raises,
                                                                         monkeypatch):  # fmt: skip
    import _thread

    from cobot_uk.cli import common

    class SlowThread:  # the watcher passed its check, then the main thread left the block
        def __getattr__(self, name):
            return getattr(_thread, name)

        @staticmethod
        def interrupt_main():
            time.sleep(0.3)
            _thread.interrupt_main()

    monkeypatch.setattr(common, "_thread", SlowThread())
    seen = []
    for step in ("in the block", "after it"):
        try:
            if step == "in the block":
                with common.interrupts_not_lost(poll_s=0.02):
                    _in_a_finalizer()
                    time.sleep(0.1)
            else:
                time.sleep(1.0)  # where a late delivery would land (a traceback, in a command)
        except KeyboardInterrupt:
            seen.append(step)
    assert seen == ["in the block"]


@pytest.mark.parametrize("psutil_installed", [False, True], ids=["no-psutil", "psutil"])
def test_a_reused_pid_is_cleaned_up_after_with_or_without_psutil(psutil_installed, tmp_path,
                                                                  monkeypatch):  # fmt: skip
    from cobot_uk.outputs import FolderLock, folder

    if not psutil_installed:
        monkeypatch.setitem(sys.modules, "psutil", None)  # import psutil fails
    out = tmp_path / "out"
    lock = tmp_path / ".out.lock"
    reused = subprocess.Popen(["sleep", "30"])  # the pid, now another process's
    try:
        left = tmp_path / f".out.tmp-{reused.pid}-a1b2c3"
        left.mkdir()
        lock.write_text(f"{reused.pid}\n{socket.gethostname()}\n")
        written = time.time() - 600.0  # the killed writer's lock, from before that process
        os.utime(lock, (written, written))
        with FolderLock(out) as taken:
            assert taken.cleaned == [left] and not left.exists()
        assert abs(folder._started(reused.pid) - time.time()) < 30.0
        # where its start cannot be known at all (no /proc, no psutil): left alone
        monkeypatch.setattr(folder, "_PROC", tmp_path / "no-proc")
        monkeypatch.setitem(sys.modules, "psutil", None)
        assert folder._started(reused.pid) is None and folder._alive(reused.pid, written)
    finally:
        reused.kill()
        reused.wait()


def test_ctrl_c_while_a_killed_writers_left_overs_are_removed_leaves_them_to_the_next_run(
    tmp_path, monkeypatch
):
    from cobot_uk.outputs import folder as folder_module

    dead, here = _dead_pid(), socket.gethostname()
    out = tmp_path / "out"
    left = tmp_path / f".out.tmp-{dead}-a1b2c3"
    left.mkdir()
    (left / "pid.csv").write_text("t\n")
    lock = tmp_path / ".out.lock"
    lock.write_text(f"{dead}\n{here}\n")  # as kill -9 left it

    def interrupted(*args, **kwargs):  # Ctrl-C in the middle of the rmtree
        raise KeyboardInterrupt

    monkeypatch.setattr(folder_module.shutil, "rmtree", interrupted)
    for take in (lambda: OutputFolder(out).__enter__(),
                 lambda: folder_module.FolderLock(out).__enter__()):  # fmt: skip
        with pytest.raises(KeyboardInterrupt):
            take()
        assert lock.read_text() == f"{dead}\n{here}\n" and left.is_dir()  # as found
    monkeypatch.undo()
    with OutputFolder(out) as tmp:  # the lock is free, and still says whose the left-overs are
        (tmp / "a.txt").write_text("x")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


@pytest.mark.parametrize("left", [("old", "tmp"), ("old",)], ids=["old-and-tmp", "old-only"])
def test_a_writer_killed_between_its_two_renames_leaves_its_results_in_place(left, tmp_path,
                                                                              capsys):  # fmt: skip
    from cobot_uk.errors import ScenarioError
    from cobot_uk.outputs import FolderLock

    dead, here = _dead_pid(), socket.gethostname()
    out = tmp_path / "out"
    old = tmp_path / f".out.old-{dead}-a1b2c3"  # the results the killed run was replacing
    new = tmp_path / f".out.tmp-{dead}-d4e5f6"  # its own, finished (os.replace(tmp, out) next)
    for folder, text in ((old, "old"), (new, "new"))[: len(left)]:
        folder.mkdir()
        (folder / "metrics.json").write_text(text)
    (tmp_path / ".out.lock").write_text(f"{dead}\n{here}\n")
    with FolderLock(out) as lock:
        assert (out / "metrics.json").read_text() == ("new" if "tmp" in left else "old")
        assert lock.restored == (new if "tmp" in left else old)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # the rest cleaned
    with pytest.raises(ScenarioError, match="not empty"):  # results there: not overwritten
        OutputFolder(out).__enter__()
