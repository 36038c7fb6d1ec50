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

ROOT = Path(__file__).resolve().parents[1]

# The parent starts a worker (submitting a job starts it), prints its pid and dies at once:
# the worker is still starting, before its initializer and any job.
KILLED_BEFORE_ANY_JOB = """
import os
from concurrent.futures import ProcessPoolExecutor
import multiprocessing
from cobot_uk.interrupts import sigint_blocked, worker_initializer
pool = ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn"),
                           initializer=worker_initializer)
with sigint_blocked():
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
