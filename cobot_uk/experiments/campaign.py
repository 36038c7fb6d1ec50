"""Many closed-loop runs at once: serially, over local processes, or on a Ray cluster.

A :class:`Job` is data (a scenario, a controller, optional gains); :func:`run_campaign` returns
one :class:`JobResult` per job, in the order given, whichever engine ran them.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cobot_uk.errors import InvalidParameterError, SimulationDivergedError
from cobot_uk.scenario import Scenario, build_simulation
from cobot_uk.simulation.result import RunResult

ENGINES = ("serial", "process", "ray")


@dataclass(frozen=True)
class Job:
    scenario: Scenario
    controller: str
    gains: dict[str, Any] | None = None
    duration_s: float | None = None  # default: the scenario's task duration
    label: str = ""  # how results name the run (default: the controller), e.g. an ablation

    @property
    def name(self) -> str:
        return self.label or self.controller

    @property
    def key(self) -> tuple[str, str]:
        return (self.scenario.name, self.name)


@dataclass
class JobResult:
    job: Job
    result: RunResult
    gains: dict[str, Any]
    q0: np.ndarray
    q_final_ref: np.ndarray
    error: str = ""
    extra: dict[str, Any] = field(default_factory=dict)


def run_job(job: Job) -> JobResult:
    """Build and run one job; a diverged run comes back with its partial log and the error."""
    sim = build_simulation(job.scenario, job.controller, job.gains)
    duration = job.duration_s or job.scenario.task.duration_s
    try:
        result, error = sim.run(duration), ""
    except SimulationDivergedError as exc:
        result, error = exc.result, str(exc)
    ref_end = sim.task.joint_reference(duration)
    return JobResult(
        job=job,
        result=result,
        gains=sim.effective_gains(),
        q0=sim.q0.copy(),
        q_final_ref=None if ref_end is None else ref_end.q.copy(),
        error=error,
    )


def default_workers() -> int:
    return max(1, min(len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else 1, 8))


def run_campaign(
    jobs: Sequence[Job],
    *,
    engine: str = "process",
    workers: int | None = None,
    progress: Callable[[int, int, JobResult], None] | None = None,
) -> list[JobResult]:
    """Run every job; ``progress(done, total, job_result)`` is called as each finishes."""
    if engine not in ENGINES:
        raise InvalidParameterError(f"engine must be one of {', '.join(ENGINES)}, got {engine!r}")
    workers = workers or default_workers()
    jobs = list(jobs)
    out: list[JobResult | None] = [None] * len(jobs)

    def done(i: int, r: JobResult) -> None:
        out[i] = r
        if progress is not None:
            progress(sum(x is not None for x in out), len(jobs), r)

    if engine == "serial" or workers == 1 or len(jobs) == 1:
        for i, job in enumerate(jobs):
            done(i, run_job(job))
    elif engine == "process":
        ctx = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
            futures = {pool.submit(run_job, job): i for i, job in enumerate(jobs)}
            for fut in as_completed(futures):
                done(futures[fut], fut.result())
    else:
        _run_ray(jobs, workers, done)
    return out  # type: ignore[return-value]


def _run_ray(jobs: list[Job], workers: int, done: Callable[[int, JobResult], None]) -> None:
    try:
        import ray
    except ImportError as exc:
        raise InvalidParameterError(
            "engine 'ray' needs Ray: pip install 'cobot_uk[distributed]' (or use 'process')"
        ) from exc
    started_here = not ray.is_initialized()
    if started_here:  # a local cluster unless RAY_ADDRESS points at one
        ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
    try:
        remote = ray.remote(run_job)
        pending = {remote.remote(job): i for i, job in enumerate(jobs)}
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                done(pending.pop(ref), ray.get(ref))
    finally:
        if started_here:
            ray.shutdown()
