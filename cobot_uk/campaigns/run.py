"""Run a campaign: every controller on every sampled plant, skipping what already finished.

Each run executes where the engine puts it (local processes by default, or Ray) and sends back
only its metrics (:func:`summarise`); the parent appends them to the store as they arrive, so
a kill loses at most the runs in flight, and a second call with the same campaign resumes.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Collection
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from cobot_uk import validation as v
from cobot_uk.analysis.metrics import tracking_metrics
from cobot_uk.campaigns.sampling import PlantSample, sample_plants
from cobot_uk.campaigns.size import (
    BUILD_SECONDS,
    DISK_BYTES_PER_RUN,
    CampaignSize,
    RunCost,
    check_plan,
    estimate,
    step_seconds,
)
from cobot_uk.campaigns.size import check as check_size
from cobot_uk.campaigns.spec import CampaignSpec
from cobot_uk.campaigns.store import RunStore, code_version, plain, run_key
from cobot_uk.controllers import controller_class
from cobot_uk.controllers.base import check_recordable
from cobot_uk.errors import InvalidParameterError, ScenarioError
from cobot_uk.experiments.campaign import Job, JobResult, run_campaign
from cobot_uk.imports import import_paths_in, is_import_path, sources_digest
from cobot_uk.scenario import Scenario, load_scenario
from cobot_uk.scenario.build import build_simulation, check_payload, resolve_robot
from cobot_uk.scenario.defaults import default_scenario

METRICS = ("rms_error", "max_error", "steady_error", "rms_current_A", "current_tv_A_per_s")


def _clean(x: Any) -> Any:
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def summarise(jr: JobResult) -> dict:
    """What comes back from a run (runs where the run ran): its metrics, not its log."""
    m = tracking_metrics(jr.result)
    out = {k: _clean(float(getattr(m, k))) for k in METRICS}
    for k, value in m.extra.items():
        if isinstance(value, (int, float)):
            out[k] = _clean(float(value))
    summary = {"scenario": jr.job.scenario.name, "controller": jr.job.controller,
               "completed": bool(jr.result.completed) and not jr.raised,
               "steps": int(jr.result.steps), "message": jr.error, "metrics": out}  # fmt: skip
    if jr.raised:  # the run's own code failed (a failed run, listed as a diverged one is)
        summary["raised"] = jr.raised
    return summary


@dataclass(frozen=True)
class PlannedRun:
    key: str
    plant: PlantSample
    controller: str
    gains: dict  # as the scenario gives them (what the run is asked for)
    duration_s: float
    effective_gains: dict = field(default_factory=dict)  # what it runs with, defaults included
    user_code: dict = field(default_factory=dict)  # import path -> hash of its sources
    cost: RunCost | None = None  # its steps, log, record and time (campaigns.size)


def base_scenario(spec: CampaignSpec) -> Scenario:
    if spec.scenario is not None:
        return load_scenario(spec.scenario)
    return default_scenario(spec.robot, spec.task)


def resolved(spec: CampaignSpec, base: Scenario) -> CampaignSpec:
    """``spec`` with the robot and task of its scenario file, where it names one (a flag or
    key that says otherwise is refused), judged on the steady error where its task starts
    away from the reference (an initial offset: the max error is the offset itself, as it is
    the step of a step task) unless it names its ``failure_metric``."""
    if spec.failure_metric is None and np.any(np.asarray(base.task.initial_offset_deg) != 0):
        spec = replace(spec, failure_metric="steady_error")
    if spec.scenario is None:
        return spec
    robot, task = base.robot.name, base.task.kind
    defaults = CampaignSpec()
    for key, theirs in (("robot", robot), ("task", task)):
        ours = getattr(spec, key)
        if ours not in (theirs, getattr(defaults, key)):
            raise ScenarioError(
                f"campaign.{key} = {ours!r} contradicts the scenario file's {theirs!r} "
                f"({spec.scenario}); drop one of them"
            )
    return replace(spec, robot=robot, task=task)


def plan(spec: CampaignSpec) -> tuple[CampaignSpec, list[PlantSample], list[PlannedRun]]:
    """The campaign (robot and task from its scenario file, where it names one), its plants
    and its runs; every name is checked and every plant's payload against the rating. Each
    run's key (:func:`~cobot_uk.campaigns.store.run_key`) covers its plant, its controller's
    effective gains, the duration, the code's version and the sources of the user's modules
    it imports."""
    for c in spec.controllers:
        controller_class(c)
    base = base_scenario(spec)
    spec = resolved(spec, base)
    robot = resolve_robot(base)
    duration = spec.duration_s or base.task.duration_s
    # plant 0 (the same whatever the number of plants) checks what every run needs before the
    # others are drawn: the gains each controller runs with (the same on every plant: the
    # plants differ in the plant's tables, not in [controllers]), the duration, the sizes
    first = sample_plants(spec, base, robot, samples=1)[0]
    check_payload(first.scenario, robot)
    given = {c: dict(base.controllers.get(c, {})) for c in spec.controllers}
    sims = {c: build_simulation(first.scenario, c, given[c]) for c in spec.controllers}
    effective = {c: plain(sims[c].effective_gains()) for c in spec.controllers}
    for c in spec.controllers:  # each record holds them: refused now, not after the runs
        check_recordable(c, effective[c])
    cost = {c: _cost(sims[c], duration, _duration_field(spec, base), effective[c])
            for c in spec.controllers}  # fmt: skip
    check_plan(spec.samples, len(spec.controllers))
    plants = sample_plants(spec, base, robot)
    for p in plants:
        check_payload(p.scenario, robot)
    # the user's modules a run imports: its controller (by import path) and the scenario's
    scenario_code = {path: sources_digest(path) for path in import_paths_in(base.to_dict())}
    code = {c: {**scenario_code, **({c: sources_digest(c)} if is_import_path(c) else {})}
            for c in spec.controllers}  # fmt: skip
    runs = []
    for p in plants:
        # the [controllers] tables stand for the gains of every controller: a run is keyed by
        # its own controller's effective gains instead (another's edit does not redo it)
        sc = {k: x for k, x in p.scenario.to_dict().items() if k != "controllers"}
        for c in spec.controllers:
            key = run_key(sc, c, effective[c], duration, code[c])
            runs.append(PlannedRun(key, p, c, given[c], duration, effective[c], code[c], cost[c]))
    return spec, plants, runs


def _duration_field(spec: CampaignSpec, base: Scenario) -> str:
    """Where a campaign's run duration comes from, as an error names it."""
    if spec.duration_s is not None:
        return "campaign.duration_s"
    return f"{spec.scenario}: task.duration_s" if spec.scenario else f"{base.name}: task.duration_s"


def _cost(sim, duration: float, where: str, gains: dict) -> RunCost:
    """A run of ``sim`` for ``duration`` [s]: a whole number of control periods and a log that
    fits (else an error naming ``where``, before anything is written), and what it costs."""
    steps = v.control_steps(duration, sim.dt, name=where, dt_name="simulation.dt")
    try:
        sim.check_memory(duration)
    except InvalidParameterError as exc:
        raise InvalidParameterError(f"{where} = {duration:g} s: {exc}") from None
    disk = DISK_BYTES_PER_RUN + len(json.dumps(gains, default=str))
    seconds = BUILD_SECONDS + steps * step_seconds(len(sim.joint_names),
                                                   sim.path()[0] == "compiled")  # fmt: skip
    return RunCost(steps, sim.log_bytes(duration), disk, seconds)


def campaign_size(planned: list[PlannedRun], plants: int, folder: Path, *, workers: int,
                  engine: str = "process", address: str | None = None,
                  only: Collection[tuple[int, str]] | None = None) -> CampaignSize:  # fmt: skip
    """The memory, disk and time (:mod:`~cobot_uk.campaigns.size`) of running ``planned``
    into ``folder``: the runs its store does not hold yet (of those asked, ``only``) on
    ``workers`` workers of ``engine`` (a Ray cluster's at ``address`` are not this machine's)."""
    done = RunStore(folder).done() if Path(folder).is_dir() else set()
    new = [p.cost for p in planned if p.cost is not None and p.key not in done
           and (only is None or (p.plant.index, p.controller) in only)]  # fmt: skip
    controllers = len({p.controller for p in planned})
    return estimate([p.cost for p in planned if p.cost is not None], plants, controllers,
                    new_costs=new, workers=1 if engine == "serial" else workers,
                    local_workers=not (engine == "ray" and address), planned=True)  # fmt: skip


@dataclass
class CampaignRun:
    spec: CampaignSpec
    plants: list[PlantSample]
    planned: list[PlannedRun]
    records: list[dict]
    ran_now: int
    wall_s: float
    workers: int
    cut_lines: int = 0  # lines of the store cut short by a kill (ignored; their runs redone)
    repeated_lines: int = 0  # lines of a run the store already held (each run counts once)

    @property
    def complete(self) -> bool:
        done = {r["key"] for r in self.records}
        return all(p.key in done for p in self.planned)


def run_robustness(
    spec: CampaignSpec,
    folder: Path,
    *,
    engine: str = "process",
    workers: int | None = None,
    address: str | None = None,
    progress: Callable[[int, int, dict, float], None] | None = None,
    only: Collection[tuple[int, str]] | None = None,
) -> CampaignRun:
    """Run the campaign's missing runs into ``folder`` (its store); see the module docstring.
    ``only``: the runs to run where they are missing, as ``(plant index, controller)`` (a
    call that asks for less than the folder's campaign holds); the result still holds every
    finished run of the campaign (default: every missing run is run)."""
    from cobot_uk.experiments.campaign import default_workers

    spec, plants, planned = plan(spec)
    workers = workers or default_workers()
    size = campaign_size(planned, len(plants), folder, workers=workers, engine=engine,
                         address=address, only=only)  # fmt: skip
    check_size(size, Path(folder))
    Path(folder).mkdir(parents=True, exist_ok=True)
    store = RunStore(folder)
    store.repair()  # a torn last line (a kill, a full disk) is cut off: whole lines only
    done = store.done()
    asked = (lambda p: True) if only is None else (lambda p: (p.plant.index, p.controller) in only)
    todo = [p for p in planned if p.key not in done and asked(p)]
    jobs = [Job(p.plant.scenario, p.controller, p.gains, p.duration_s, reduce=summarise)
            for p in todo]  # fmt: skip
    t0 = time.perf_counter()
    count = [0]
    # a finished job is matched to its run by (plant scenario name, controller): both unique
    lookup = {(p.plant.scenario.name, p.controller): p for p in todo}

    def finished(n_done: int, total: int, summary: dict) -> None:
        p = lookup[(summary["scenario"], summary["controller"])]
        record = {"key": p.key, "plant": p.plant.index, "plant_seed": p.plant.seed,
                  "controller": p.controller, "gains": p.effective_gains,
                  "duration_s": p.duration_s, "code": code_version()}  # fmt: skip
        if p.user_code:
            record["user_code"] = p.user_code
        record.update({k: summary[k] for k in ("completed", "steps", "message", "metrics")})
        if "raised" in summary:
            record["raised"] = summary["raised"]
        store.append(record)
        count[0] += 1
        if progress is not None:
            progress(n_done, total, record, time.perf_counter() - t0)

    if jobs:
        run_campaign(jobs, engine=engine, workers=workers, progress=finished, address=address)
    records = [r for r in store.records() if r["key"] in {p.key for p in planned}]
    return CampaignRun(spec, plants, planned, records, count[0], time.perf_counter() - t0,
                       workers, store.skipped_lines + store.repaired_lines,
                       store.repeated_lines)  # fmt: skip


class Throughput(NamedTuple):
    """Plant-runs per minute: ``overall`` from the engine's start to the last result (start-up
    included), ``steady`` between each worker's first result and the last one (what a long
    campaign gets once the workers are up)."""

    overall: float
    steady: float


def measure_throughput(spec: CampaignSpec, workers: tuple[int, ...] = (1, 2), plants: int = 4,
                       engine: str = "process") -> dict[int, Throughput]:  # fmt: skip
    """The :class:`Throughput` of this campaign's runs with each number of ``workers``: the
    first ``plants`` plants (every controller) run afresh in a temporary folder."""
    import tempfile
    from dataclasses import replace

    small = replace(spec, samples=plants)
    out = {}
    for w in workers:
        with tempfile.TemporaryDirectory() as tmp:
            times: list[float] = []
            t0 = time.perf_counter()
            record = lambda *a, t=times: t.append(a[-1])  # noqa: E731 - the elapsed time
            run = run_robustness(small, Path(tmp), engine=engine if w > 1 else "serial",
                                 workers=w, progress=record)  # fmt: skip
            overall = run.ran_now / (time.perf_counter() - t0) * 60.0
            first = min(w, len(times)) - 1  # every worker has given one result from here on
            span = times[-1] - times[first] if times else 0.0
            steady = (len(times) - 1 - first) / span * 60.0 if span > 0 else overall
            out[w] = Throughput(overall, steady)
    return out
