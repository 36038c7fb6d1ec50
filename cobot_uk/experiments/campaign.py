"""Many closed-loop runs at once: serially, over local processes, or on a Ray cluster.

A :class:`Job` is data (a scenario, a controller, optional gains); :func:`run_campaign` returns
one :class:`JobResult` per job, in the order given, whichever engine ran them.

A job refused as bad input (the package's own errors: an unknown controller, a bad gain) stops
the campaign, whichever engine ran it: the exception reaches the caller with its own type,
message and attributes (not as a ``BrokenProcessPool`` or a ``RayTaskError``), with a note
naming the job (scenario and controller), and the jobs still running or queued are stopped.
A diverged run is not an error: its :class:`JobResult` keeps the partial log and the message.
Nor is a run whose own code failed (a user's controller or constraint that raises anything
but Ctrl-C, a ``SystemExit`` included, while it is built or run): it is a failed run, on every
engine, its :class:`JobResult` holding the steps that finished (none where the exception
carries no log), ``raised`` the exception's type and ``error`` one line naming the
controller, the exception and where it was raised. What is not the run's own doing stops the
campaign instead, so that no run is recorded as failed for it (a resume redoes it): the
system failing (a ``MemoryError``, an ``OSError``: a full disk, too many open files), raised
as itself, and the package's own code failing (a built-in controller's exception), raised as
a :class:`~cobot_uk.errors.PackageBugError` that names it.
"""

from __future__ import annotations

import contextlib
import os
import pickle
import traceback
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cobot_uk.errors import (
    CobotUKError,
    ControllerError,
    InvalidParameterError,
    PackageBugError,
    SimulationDivergedError,
    WorkerError,
    is_users,
    one_line,
    raised_at,
    raised_in_users_code,
)
from cobot_uk.interrupts import worker_pool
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
    # applied to the JobResult where the job ran (a module-level function, so that it
    # pickles): only its value comes back, not the whole log (campaigns of many runs)
    reduce: Callable[[JobResult], Any] | None = None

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
    raised: str = ""  # the exception's type where the run's own code failed (a failed run)


def run_job(job: Job) -> JobResult:
    """Build and run one job; a diverged run, and one whose own code failed (see the module
    docstring), comes back with its partial log and the error."""
    sim = None
    duration = job.duration_s or job.scenario.task.duration_s
    raised = ""
    try:
        sim = build_simulation(job.scenario, job.controller, job.gains)
        result, error = sim.run(duration), ""
    except SimulationDivergedError as exc:
        result, error = exc.result, str(exc)
    except BaseException as exc:
        if not is_run_failure(exc):
            raise
        _check_whose(job, sim, exc)
        result, error, raised = _failed_result(job, sim, exc), failure_message(job, exc), (
            _raised_type(exc))  # fmt: skip
    ref_end = None
    if sim is not None:
        with contextlib.suppress(Exception):  # a user's constraint failing again: no reference
            ref_end = sim.task.joint_reference(duration)
    jr = JobResult(
        job=job,
        result=result,
        gains=sim.effective_gains() if sim is not None else dict(job.gains or {}),
        q0=sim.q0.copy() if sim is not None else np.zeros(0),
        q_final_ref=None if ref_end is None else ref_end.q.copy(),
        error=error,
        raised=raised,
    )
    return jr if job.reduce is None else job.reduce(jr)


def is_run_failure(exc: BaseException) -> bool:
    """Whether ``exc``, raised while a job was built or run, is the run failing (a user's code:
    anything but Ctrl-C and the package's own refusals of bad input; an error that carries the
    run's log, as a controller's failure does) rather than something that stops the campaign."""
    if isinstance(exc, KeyboardInterrupt):
        return False
    return not isinstance(exc, CobotUKError) or getattr(exc, "result", None) is not None


def _check_whose(job: Job, sim, exc: BaseException) -> None:
    """Raise what stops the campaign where ``exc`` (a run failure by :func:`is_run_failure`)
    is not the user's code failing: the system's fault (``MemoryError``, ``OSError``) as
    itself, the package's own code's as a :class:`PackageBugError`."""
    cause = exc.__cause__ if isinstance(exc, ControllerError) else None
    raised = cause if cause is not None else exc
    if isinstance(raised, (MemoryError, OSError)):
        raise raised
    if sim is not None:
        owners = [type(sim.controller), type(sim.task)]
    else:  # failed while built: the controller named by the job, where it is a user's
        owners = [_users_class(job.controller)]
    if isinstance(exc, ControllerError) and is_users(owners[0]):
        users = True  # a user's controller failing in any of its methods (whatever it calls)
    elif isinstance(exc, ControllerError) and (cause is None or isinstance(cause, CobotUKError)):
        users = any(is_users(o) for o in owners)  # a wrong command, or its terms refused
    else:
        users = any(raised_in_users_code(raised, o) for o in owners)
    if not users:
        where = raised_at(raised)
        raise PackageBugError(
            f"controller {job.name!r}: cobot_uk's own code failed ({one_line(raised)}"
            f"{' at ' + where if where else ''}): a bug in the package, not a failed run; please "
            "report it with the command that gave it"
        ) from raised


def _users_class(spec: str) -> type | None:
    if ":" not in spec:  # a registered controller: the package's
        return None
    with contextlib.suppress(Exception):
        from cobot_uk.imports import load_object

        return load_object(spec, "--controller")
    return None


def _raised_type(exc: BaseException) -> str:
    """The type of the user's own exception: the one a :class:`ControllerError` wraps (its
    cause), else ``exc``'s (a wrong command, which wraps none, is the ControllerError)."""
    cause = exc.__cause__ if isinstance(exc, ControllerError) else None
    return type(cause if cause is not None else exc).__name__


def failure_message(job: Job, exc: BaseException) -> str:
    """One line: the controller, the exception and where it was raised."""
    if isinstance(exc, CobotUKError):  # the package's message names the controller and time
        return str(exc)
    where = raised_at(exc)
    where = f" (at {where})" if where else ""
    return f"controller {job.name!r} failed: {one_line(exc)}{where}"


def _failed_result(job: Job, sim, exc: BaseException) -> RunResult:
    """The log a failed run leaves: the exception's own (the steps that finished), else none."""
    carried = getattr(exc, "result", None)
    if isinstance(carried, RunResult):
        carried.completed = False
        return carried
    names = tuple(sim.joint_names) if sim is not None else ()
    dt = float(sim.dt) if sim is not None else 0.0
    empty = RunResult.allocate(job.controller, job.scenario.robot.name, names, dt, 0, {})
    empty.completed = False
    empty.message = failure_message(job, exc)
    return empty


def _run_job_in_worker(job: Job) -> JobResult:
    """:func:`run_job` in a worker process: an exception that would not come back as itself
    (one that does not pickle, or does not unpickle) is sent back as a :class:`WorkerError`
    with its type, message and traceback, so the pool is not broken by it."""
    try:
        return run_job(job)
    except Exception as exc:
        try:
            pickle.loads(pickle.dumps(exc))
        except Exception:
            raise WorkerError(
                f"{type(exc).__module__}.{type(exc).__qualname__}", str(exc), traceback.format_exc()
            ) from None
        raise


def _note_job(exc: BaseException, index: int, job: Job) -> BaseException:
    label = f", label {job.label!r}" if job.label and job.label != job.controller else ""
    exc.add_note(
        f"raised by job {index}: scenario {job.scenario.name!r}, controller {job.controller!r}"
        f"{label}"
    )
    return exc


def default_workers() -> int:
    return max(1, min(len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else 1, 8))


def run_campaign(
    jobs: Sequence[Job],
    *,
    engine: str = "process",
    workers: int | None = None,
    progress: Callable[[int, int, JobResult], None] | None = None,
    address: str | None = None,
) -> list[JobResult]:
    """Run every job; ``progress(done, total, job_result)`` is called as each finishes.
    (A job with ``reduce`` gives its reduced value in place of its :class:`JobResult`.)
    ``address``: an existing Ray cluster's (engine ``ray``; default: ``RAY_ADDRESS`` or a local
    one).

    A job's exception is re-raised here as itself with a note naming the job (see the module
    docstring); the other jobs are stopped first.
    """
    if engine not in ENGINES:
        raise InvalidParameterError(f"engine must be one of {', '.join(ENGINES)}, got {engine!r}")
    workers = workers or default_workers()
    jobs = list(jobs)
    out: list[JobResult | None] = [None] * len(jobs)

    def done(i: int, r: JobResult) -> None:
        out[i] = r
        if progress is not None:
            progress(sum(x is not None for x in out), len(jobs), r)

    if engine == "serial" or (engine == "process" and (workers == 1 or len(jobs) == 1)):
        for i, job in enumerate(jobs):
            try:
                r = run_job(job)
            except Exception as exc:
                _note_job(exc, i, job)
                raise
            done(i, r)
    elif engine == "process":
        _run_processes(jobs, workers, done)
    else:
        _run_ray(jobs, workers, done, address)
    return out  # type: ignore[return-value]


def _run_processes(jobs: list[Job], workers: int, done: Callable[[int, JobResult], None]) -> None:
    pool = worker_pool(min(workers, len(jobs)))
    try:
        futures = {pool.submit(_run_job_in_worker, job): i for i, job in enumerate(jobs)}
        for fut in as_completed(futures):
            i = futures[fut]
            try:
                r = fut.result()
            except BrokenProcessPool:
                raise  # a worker died: which job killed it is not known
            except Exception as exc:
                _note_job(exc, i, jobs[i])
                raise
            done(i, r)
    except BaseException:
        _stop_pool(pool)
        raise
    pool.shutdown()


def _stop_pool(pool: ProcessPoolExecutor) -> None:
    """Cancel the queued jobs and end the running ones now (not after they finish)."""
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for p in processes:
        if p.is_alive():
            p.terminate()
    for p in processes:
        p.join(timeout=5.0)
        if p.is_alive():
            p.kill()
            p.join(timeout=5.0)
    pool.shutdown(wait=True)


def _run_ray(jobs: list[Job], workers: int, done: Callable[[int, JobResult], None],
             address: str | None = None) -> None:  # fmt: skip
    try:
        import ray
    except ImportError as exc:
        raise InvalidParameterError(
            "engine 'ray' needs Ray: pip install 'cobot_uk[distributed]' (or use 'process')"
        ) from exc
    started_here = not ray.is_initialized()
    quiet = {"log_to_driver": False, "logging_level": "WARNING"}  # no INFO line on the terminal
    if started_here and address:  # an existing cluster
        ray.init(address=address, **quiet)
    elif started_here:  # a local cluster unless RAY_ADDRESS points at one
        ray.init(num_cpus=workers, include_dashboard=False, **quiet)
    pending: dict[Any, int] = {}
    try:
        remote = ray.remote(_run_job_in_worker)
        pending = {remote.remote(job): i for i, job in enumerate(jobs)}
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                i = pending.pop(ref)
                try:
                    r = ray.get(ref)
                except ray.exceptions.RayTaskError as exc:
                    cause = getattr(exc, "cause", None)
                    if not isinstance(cause, BaseException) or cause is exc:
                        raise
                    raise _note_job(cause, i, jobs[i]) from exc
                done(i, r)
    except BaseException:
        for ref in pending:
            with contextlib.suppress(Exception):  # already finished, or the cluster is gone
                ray.cancel(ref, force=True)
        raise
    finally:
        if started_here:
            ray.shutdown()
