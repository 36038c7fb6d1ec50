"""cobot_uk.interrupts: the worker processes of a campaign or a tune end with their parent,
however and whenever that died."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.conftest import kill_and_wait_for_children, sigint_default

ROOT = Path(__file__).resolve().parents[1]

# The parent starts a worker (submitting a job starts it), prints its pid and dies at once:
# the worker is still starting, before its initializer and any job.
KILLED_BEFORE_ANY_JOB = """
import os
from cobot_uk.interrupts import worker_pool
pool = worker_pool(1)
pool.submit(os.getpid)
print(*[p.pid for p in pool._processes.values()], flush=True)
os._exit(0)
"""


def _gone(pid: int, timeout_s: float) -> bool:
    psutil = pytest.importorskip("psutil")
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        try:
            if psutil.Process(pid).status() == psutil.STATUS_ZOMBIE:
                return True
        except psutil.NoSuchProcess:
            return True
        time.sleep(0.1)
    return False


def test_a_worker_whose_parent_died_before_its_first_job_ends():
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen([sys.executable, "-c", KILLED_BEFORE_ANY_JOB], env=env,
                            stdout=subprocess.PIPE, text=True)  # fmt: skip
    line = proc.stdout.readline()  # (not to its end: the worker holds the pipe too)
    proc.wait(timeout=30)
    pids = [int(p) for p in line.split()]
    assert len(pids) == 1, line
    try:
        assert _gone(pids[0], 15.0), "the orphaned worker is still running 15 s on"
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.kill(pids[0], signal.SIGKILL)
        proc.stdout.close()


@pytest.mark.slow
def test_a_tune_killed_with_sigkill_leaves_no_worker_running(tmp_path):
    psutil = pytest.importorskip("psutil")
    target = tmp_path / "step.toml"
    target.write_text((ROOT / "scenarios" / "paper_step.toml").read_text())
    cmd = [sys.executable, str(ROOT / "scripts" / "tune_gains.py"), "--tune-on", str(target),
           "--budget", "200", "--workers", "2"]  # fmt: skip
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env,
                            start_new_session=True)  # fmt: skip
    try:
        end, workers = time.monotonic() + 30.0, []
        while time.monotonic() < end and len(workers) < 2:  # both workers started
            time.sleep(0.2)
            workers = [c for c in psutil.Process(proc.pid).children() if "python" in c.name()]
        assert len(workers) >= 2
        time.sleep(2.0)  # (working: past their initializer)
        _, alive = kill_and_wait_for_children(proc)
        assert not alive, f"left running 5 s after the tune was killed: {alive}"
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)  # (whatever is left of its group)


# A worker started inside sigint_blocked() meets a Ctrl-C while it starts (its interpreter
# loading, before any initializer): it must not raise KeyboardInterrupt ("Process
# SpawnProcess-1: Traceback ..."), and the parent's own Ctrl-C, held meanwhile, arrives after.
CTRL_C_WHILE_A_WORKER_STARTS = """
import multiprocessing, os, signal, sys, time
from cobot_uk.interrupts import sigint_blocked

if __name__ == "__main__":
    ctx = multiprocessing.get_context("spawn")
    try:
        with sigint_blocked():
            worker = ctx.Process(target=time.sleep, args=(1.0,))  # Ctrl-C lands in it
            worker.start()
            os.kill(os.getpid(), signal.SIGINT)  # held for the parent while it starts workers
        for _ in range(10**6):
            pass
        print("the parent lost its Ctrl-C", flush=True)
    except KeyboardInterrupt:  # on leaving the block
        print("the parent's Ctrl-C arrived", flush=True)
    time.sleep(0.2)
    os.kill(worker.pid, signal.SIGINT)  # Ctrl-C to the worker as it starts
    worker.join()
    print("worker exit", worker.exitcode, flush=True)
"""


def test_a_worker_ignores_ctrl_c_from_its_start_and_the_parent_keeps_its_own():
    """Fuzz class O: SIGINT to the whole group while spawn workers start printed "Process
    SpawnProcess-1: Traceback ..." (a worker started as multiprocessing's resource tracker
    was launched got Ctrl-C unblocked: the tracker's launch unblocks SIGINT, and the worker
    raised KeyboardInterrupt before its initializer made it ignore it)."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}  # the child: SIGINT at its default
    out = subprocess.run([sys.executable, "-c", CTRL_C_WHILE_A_WORKER_STARTS], env=env,
                         capture_output=True, text=True, timeout=120,
                         preexec_fn=sigint_default)  # fmt: skip
    assert "Traceback" not in out.stderr and "KeyboardInterrupt" not in out.stderr, out.stderr
    assert out.stdout.splitlines() == ["the parent's Ctrl-C arrived", "worker exit 0"], out


def test_an_interrupted_campaign_says_interrupted_once(tmp_path, monkeypatch, capsys):
    """Fuzz class O: the campaign's line (what is kept, how to resume) and then the guard's
    "interrupted" were both printed; one line, exit 130."""
    from cobot_uk.campaigns import run as campaign_run
    from cobot_uk.cli.campaign import main

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(campaign_run, "run_robustness", interrupted)
    code = main(["--robot", "joint_module", "--controller", "pid", "--samples", "1",
                 "--duration", "0.2", "--no-plots", "--backend", "serial",
                 "--out", str(tmp_path / "out")])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 130
    assert [line for line in err.splitlines() if "interrupted" in line] == [
        f"interrupted: 0 of 1 runs are kept in {tmp_path / 'out'}/runs.jsonl; run the same "
        "command to resume"
    ], err


# A command's first import of MuJoCo (fuzz class E): it imports glfw, which probes each libglfw
# by running a child Python (`python -c`, glfw/library.py); the child exits 0 once imported.
IMPORTS_MUJOCO = """
import sys
try:
    from cobot_uk._mujoco import mujoco
except KeyboardInterrupt:  # the group's Ctrl-C, held back during the import, arrives after
    print("interrupted", file=sys.stderr)
    sys.exit(130)
sys.exit(0)
"""


def _glfw_probe(group: int) -> bool:
    """Whether glfw's version probe (a child Python) runs in process group ``group``."""
    for pid in filter(str.isdigit, os.listdir("/proc")):
        with contextlib.suppress(OSError):
            if (
                os.getpgid(int(pid)) == group
                and b"glfwGetVersion" in Path(f"/proc/{pid}/cmdline").read_bytes()
            ):
                return True
    return False


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="finds glfw's probe in /proc")
def test_ctrl_c_to_the_group_while_mujoco_is_imported_prints_no_childs_traceback():
    pytest.importorskip("glfw")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    hits = 0
    for delay in (0.02, 0.035, 0.05):  # into the probe's imports (ctypes, struct): a traceback
        proc = subprocess.Popen([sys.executable, "-c", IMPORTS_MUJOCO], env=env, text=True,
                                stderr=subprocess.PIPE, start_new_session=True)  # fmt: skip
        try:
            end = time.monotonic() + 30
            while proc.poll() is None and time.monotonic() < end and not _glfw_probe(proc.pid):
                time.sleep(0.002)
            if proc.poll() is None and _glfw_probe(proc.pid):
                hits += 1
                time.sleep(delay)
                os.killpg(proc.pid, signal.SIGINT)
            err = proc.communicate(timeout=60)[1]
        finally:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGKILL)
        assert "Traceback" not in err and "Fatal Python error" not in err, err
        assert proc.returncode in (0, 130), err
    if not hits:
        pytest.skip("glfw ran no probe (no libglfw found): nothing to interrupt")


def test_a_ctrl_c_while_a_worker_starts_is_raised_once_it_has_started(monkeypatch, request):
    """Fuzz class E: a group Ctrl-C as the first worker appeared left it half started (its
    process running, what it runs not sent: an ``EOFError`` traceback of the worker's own)."""
    import threading

    # Ctrl-C as Python's default, also where the suite runs with SIGINT ignored (a background job)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    request.addfinalizer(lambda: signal.signal(signal.SIGINT, previous))
    from multiprocessing import popen_spawn_posix

    from cobot_uk.interrupts import worker_pool

    other = threading.Thread(target=time.sleep, args=(2.0,), daemon=True)  # (a BLAS thread's)
    other.start()
    launch = popen_spawn_posix.Popen._launch
    steps = []

    def launch_hit_by_ctrl_c(self, process_obj):
        signal.pthread_kill(other.ident, signal.SIGINT)  # it reaches a thread not blocking it
        time.sleep(0.05)  # (the main thread's next bytecode would raise it)
        steps.append("started")
        launch(self, process_obj)
        steps.append("sent")

    monkeypatch.setattr(popen_spawn_posix.Popen, "_launch", launch_hit_by_ctrl_c)
    pool = worker_pool(1)
    try:
        with pytest.raises(KeyboardInterrupt):
            pool.submit(os.getpid)
        assert steps == ["started", "sent"]  # the worker got what it runs, then Ctrl-C came
        assert pool._processes and all(p.is_alive() for p in pool._processes.values())
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
