"""What a campaign needs before it starts: memory, disk and time, estimated from its plan.

A run's log is sized exactly (:meth:`~cobot_uk.simulation.runner.Simulation.log_bytes`: each
worker holds one at a time); the rest are estimates from measurements on this project's
machine (2 cores, 2026-12-17), with a margin:

- the parent process holds about :data:`PARENT_BYTES_PER_RUN` per run (its plan, the queued
  job, the record read back: 11.5 KB measured on the joint module, 12 KB on the Panda, from
  the peak resident memory of campaigns of 200 and 1600 runs) on top of its own
  :data:`PARENT_BYTES` (its imports), and each worker process :data:`WORKER_BYTES` besides
  the log (its imports and models: a proportional set size of about 100 MB measured on the
  Panda);
- on disk a run takes about :data:`DISK_BYTES_PER_RUN` (``runs.jsonl``, ``runs.csv``,
  ``runs.parquet``: 0.9 KB, 0.3 KB and 0.2 KB measured) plus its gains as JSON, and the tables
  are rewritten through a temporary copy;
- the plan takes :data:`PLAN_SECONDS_PER_RUN` per run (its key, a hash of its plant's
  scenario: 7 ms measured on the Panda), a worker :data:`WORKER_START_SECONDS` to start, a run
  :data:`BUILD_SECONDS` to build and about :func:`step_seconds` per control step (the closed
  loop's cost in the README's ``bench`` table: 12-15 us for the joint module, 19-46 us for the
  arms on the compiled path, 160-250 us on the Python path); the time is good to a factor of
  two or so, and the progress lines give the time left from the runs that finished. The new
runs' time and disk are summed, each at its own controller's cost (a compiled built-in and a
Python-path law of one's own differ tenfold).

:func:`check_plan` refuses a plan that would not fit in memory and says how long a long one
takes, before a single plant is drawn; :func:`check` refuses a campaign whose memory or disk
would not fit (this machine's available memory, not counting the plan it already holds; the
free space where the folder is), naming the numbers and what would fit; the time is said, not
judged.
"""

from __future__ import annotations

import math
import os
import shutil
import sys
from dataclasses import dataclass
from pathlib import Path

from cobot_uk.errors import InvalidParameterError

PARENT_BYTES = 200e6
PARENT_BYTES_PER_RUN = 16e3
WORKER_BYTES = 150e6
DISK_BYTES_PER_RUN = 2e3
BUILD_SECONDS = 0.1
WORKER_START_SECONDS = 5.0  # a worker's imports and kernels (loaded from their cache)
PLAN_SECONDS_PER_RUN = 0.008  # the run's key (a hash of its plant's scenario) and its record


def step_seconds(joints: int, compiled: bool) -> float:
    """A control step's wall time [s], roughly (see the module docstring)."""
    return (10e-6 + 4e-6 * joints) if compiled else (150e-6 + 14e-6 * joints)


@dataclass(frozen=True)
class RunCost:
    """One run of a controller: its control ``steps``, its log's ``log_bytes`` (exact), its
    record's ``disk_bytes`` and its wall time ``seconds`` (estimates)."""

    steps: int
    log_bytes: int
    disk_bytes: int
    seconds: float


@dataclass(frozen=True)
class CampaignSize:
    """A campaign of ``runs`` runs (``new`` of them to run) over ``plants`` plants."""

    plants: int
    controllers: int
    runs: int
    new: int
    workers: int
    memory_bytes: float  # the parent and every worker at once
    disk_bytes: float  # what the new runs add and the tables take
    seconds: float  # the new runs on the workers (the plan included)
    # of memory_bytes, what is held already: the plan, once it is made (MemAvailable without it)
    resident_bytes: float = 0.0

    def describe(self) -> str:
        return (f"about {_bytes(self.memory_bytes)} of memory, {_bytes(self.disk_bytes)} on "
                f"disk and {_duration(self.seconds)} on {self.workers} worker(s)")  # fmt: skip


def parent_bytes(runs: int) -> float:
    """What the parent holds for ``runs`` runs [bytes], its imports included."""
    return PARENT_BYTES + runs * PARENT_BYTES_PER_RUN


def estimate(costs: list[RunCost], plants: int, controllers: int, *, new: int | None = None,
             workers: int = 1, local_workers: bool = True, planned: bool = False,
             new_costs: list[RunCost] | None = None) -> CampaignSize:  # fmt: skip
    """The size of a campaign whose runs cost ``costs`` (one per run), ``new`` of them still to
    run (default: all); ``local_workers`` False for workers on other machines (a Ray cluster's:
    their memory is theirs); ``planned``: its plan is made (held already: :func:`check` does
    not count it against the memory available again); ``new_costs``: the new runs' own costs
    (their time and disk summed, each controller's at its own cost; default: ``new`` runs at
    the runs' mean cost)."""
    runs = len(costs)
    if new_costs is not None:
        new = len(new_costs)
        work = sum(c.seconds for c in new_costs)
        new_disk = sum(c.disk_bytes for c in new_costs)
    else:
        new = runs if new is None else new
        work = new * sum(c.seconds for c in costs) / runs if runs else 0.0
        new_disk = new * sum(c.disk_bytes for c in costs) / runs if runs else 0.0
    largest_log = max((c.log_bytes for c in costs), default=0)
    memory = parent_bytes(runs)
    if local_workers:
        memory += min(workers, new) * (WORKER_BYTES + largest_log)
    disk = new_disk + 2 * runs * DISK_BYTES_PER_RUN  # the tables, and a copy
    seconds = runs * PLAN_SECONDS_PER_RUN
    if new:
        seconds += WORKER_START_SECONDS + work / min(workers, new)
    resident = parent_bytes(runs) if planned else 0.0
    return CampaignSize(plants, controllers, runs, new, workers, memory, disk, seconds, resident)


def available_memory() -> float | None:
    """The memory this machine can give without swapping [bytes]: ``MemAvailable`` where
    ``/proc/meminfo`` tells it, else the physical memory; None where neither is known."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024.0
    except (OSError, ValueError, IndexError):
        pass
    try:
        return float(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (OSError, ValueError, AttributeError):
        return None


def free_disk(folder: Path) -> float | None:
    """The free space [bytes] where ``folder`` is (or would be made); None where unknown."""
    for place in [Path(folder), *Path(folder).parents]:
        if place.exists():
            try:
                return float(shutil.disk_usage(place).free)
            except OSError:
                return None
    return None


def _campaign(plants: int, controllers: int) -> str:
    return (f"campaign.samples = {plants}: {plants} plants x {controllers} controllers = "
            f"{plants * controllers} runs")  # fmt: skip


PLAN_SAID_SECONDS = 10.0  # a plan longer than this is said before it is made


def check_plan(plants: int, controllers: int) -> float:
    """Refuse a campaign whose plan alone would not fit in this machine's memory (before a
    single plant is drawn), naming the numbers and how many plants would fit; a plan that
    takes longer than :data:`PLAN_SAID_SECONDS` to make is said (one line on stderr) before
    it starts. Returns the plan's time [s]."""
    seconds = plants * controllers * PLAN_SECONDS_PER_RUN
    need, have = parent_bytes(plants * controllers), available_memory()
    if have is not None and need > have:
        fit = max(0, int((have - PARENT_BYTES) // (PARENT_BYTES_PER_RUN * controllers)))
        raise InvalidParameterError(
            f"{_campaign(plants, controllers)} need about {_bytes(need)} of memory to plan and "
            f"collect, more than the {_bytes(have)} this machine has available; at most about "
            f"{fit} plants fit"
        )
    if seconds > PLAN_SAID_SECONDS:
        said = (f"planning {_campaign(plants, controllers)} (drawing each plant): about "
                f"{_duration(seconds)} before the first run")  # fmt: skip
        print(said, file=sys.stderr, flush=True)
    return seconds


def check(size: CampaignSize, folder: Path | None) -> None:
    """Refuse ``size`` where its memory or its disk would not fit (see the module docstring),
    naming the numbers; the time is said with them."""
    problems = []
    have = available_memory()
    need = size.memory_bytes - size.resident_bytes  # (what is held already is not available)
    if have is not None and need > have:
        held = f", {_bytes(size.resident_bytes)} of it held already" if size.resident_bytes else ""
        problems.append(f"about {_bytes(size.memory_bytes)} of memory (the plan, and "
                        f"{min(size.workers, size.new)} worker(s) each with a run's log{held}), "
                        f"more than the {_bytes(have)} this machine has available")  # fmt: skip
    free = free_disk(folder) if folder is not None else None
    if free is not None and size.disk_bytes > free:
        problems.append(f"about {_bytes(size.disk_bytes)} on disk, more than the "
                        f"{_bytes(free)} free at {folder}")  # fmt: skip
    if problems:
        raise InvalidParameterError(
            f"{_campaign(size.plants, size.controllers)} need {' and '.join(problems)} (and "
            f"would take {_duration(size.seconds)} on {size.workers} worker(s)); ask for fewer "
            "plants, a shorter campaign.duration_s or fewer workers"
        )


def _bytes(n: float) -> str:
    for unit, scale in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("KB", 1e3)):
        if n >= scale:
            return f"{n / scale:.3g} {unit}"
    return f"{n:.0f} B"


def _duration(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "forever"
    for unit, scale in (("years", 365.25 * 86400), ("days", 86400), ("h", 3600), ("min", 60)):
        if seconds >= 2 * scale:
            return f"~{seconds / scale:.3g} {unit}"
    return f"~{max(seconds, 1.0):.0f} s"
