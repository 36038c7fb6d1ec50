"""Accuracy-against-chattering fronts over each controller's gain space.

For each controller the same multi-objective search (NSGA-II, K. Deb et al., IEEE Trans. Evol.
Comput. 6(2), 2002, as implemented by Optuna), with the same budget of closed-loop runs, over
the same log-scaled space as the single-score rule (:mod:`cobot_uk.tuning.space`), on the same
tuning scenario and duration, through the same actuator and limits. Three objectives, all
minimised: the steady error and the rms error [deg] and the current's total variation [A/s].
The library default is the first point evaluated, as in the single-score search. A run that
diverges is a failed evaluation (it counts against the budget and is never on a front).

The points on the tuning scenario's fronts (steady error against TV, rms error against TV) are
then run on the held-out scenarios, where their own fronts are taken: gains chosen on one
scenario, judged on others.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from cobot_uk.analysis.metrics import tracking_metrics
from cobot_uk.analysis.pareto import non_dominated
from cobot_uk.errors import InvalidParameterError
from cobot_uk.experiments.campaign import Job, JobResult, run_campaign
from cobot_uk.scenario import Scenario, build_simulation
from cobot_uk.tuning.space import space_for, start_point

OBJECTIVES = ("steady_error", "rms_error", "current_tv_A_per_s")
UNITS = ("deg", "deg", "A/s")
DESCRIPTION = (
    "NSGA-II (Optuna) over the log-scaled ranges of cobot_uk/tuning/space.py, the library "
    "default first, the same budget for every controller; objectives steady error, rms error "
    "[deg] and current TV [A/s], all minimised"
)


@dataclass(frozen=True)
class Evaluation:
    """One closed-loop run of one gain set: its objectives (nan where it diverged)."""

    gains: dict[str, float]
    values: tuple[float, float, float]  # steady [deg], rms [deg], TV [A/s]
    completed: bool

    def to_dict(self) -> dict:
        return {"gains": self.gains, "values": list(self.values), "completed": self.completed}

    @classmethod
    def from_dict(cls, d: dict) -> Evaluation:
        values = tuple(math.nan if x is None else float(x) for x in d["values"])  # null: diverged
        return cls(dict(d["gains"]), values, bool(d["completed"]))


@dataclass(frozen=True)
class Front:
    """Every evaluation of one controller on one scenario, and its fronts."""

    controller: str
    scenario: str
    evaluations: tuple[Evaluation, ...]
    meta: dict = field(default_factory=dict)

    def values(self) -> np.ndarray:
        """(k, 3): steady, rms, TV of every evaluation (nan rows for diverged runs)."""
        return np.array([e.values for e in self.evaluations], dtype=float).reshape(-1, 3)

    def front(self, error: str = "steady_error") -> np.ndarray:
        """(k, 2) non-dominated points of ``(error, TV)``, sorted by TV."""
        col = OBJECTIVES.index(error)
        v = self.values()[:, [col, 2]]
        pts = v[non_dominated(v)] if len(v) else v
        return pts[np.argsort(pts[:, 1])] if len(pts) else pts

    def front_gains(self, error: str = "steady_error") -> list[dict[str, float]]:
        col = OBJECTIVES.index(error)
        v = self.values()[:, [col, 2]]
        return [self.evaluations[i].gains for i in non_dominated(v)] if len(v) else []

    def to_dict(self) -> dict:
        return {
            "controller": self.controller,
            "scenario": self.scenario,
            "meta": self.meta,
            "evaluations": [e.to_dict() for e in self.evaluations],
        }

    @classmethod
    def from_dict(cls, d: dict) -> Front:
        evaluations = tuple(Evaluation.from_dict(e) for e in d["evaluations"])
        return cls(d["controller"], d["scenario"], evaluations, dict(d.get("meta", {})))


def evaluation_of(jr: JobResult) -> Evaluation:
    gains = dict(jr.job.gains or {})
    if jr.error or not jr.result.completed:
        return Evaluation(gains, (math.nan, math.nan, math.nan), False)
    m = tracking_metrics(jr.result)
    return Evaluation(gains, (m.steady_error, m.rms_error, m.current_tv_A_per_s), True)


def _optuna():
    try:
        import optuna
    except ImportError as exc:  # pragma: no cover - the dev extra installs it
        raise InvalidParameterError("fronts need Optuna: pip install 'cobot_uk[tuning]'") from exc
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna


def search_fronts(
    scenario: Scenario,
    controllers: Sequence[str],
    *,
    budget: int = 192,
    population: int = 32,
    seed: int = 0,
    duration_s: float = 3.0,
    engine: str = "process",
    workers: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> dict[str, Front]:
    """The same NSGA-II search for every controller; one :class:`Front` each.

    Generations of all controllers are run together (one campaign per generation), so the
    cores stay busy; each controller's search sees only its own results.
    """
    if budget < 1 or population < 2:
        raise InvalidParameterError(
            f"budget must be >= 1 and population >= 2, got {budget} and {population}"
        )
    optuna = _optuna()
    from optuna.distributions import FloatDistribution

    studies, spaces, done = {}, {}, {c: [] for c in controllers}
    for i, c in enumerate(controllers):
        space = space_for(c)
        spaces[c] = {p.name: FloatDistribution(p.low, p.high, log=True) for p in space}
        sampler = optuna.samplers.NSGAIISampler(population_size=population, seed=seed + i)
        study = optuna.create_study(directions=["minimize"] * 3, sampler=sampler)
        default = start_point(c, build_simulation(scenario, c, gains={}))
        study.enqueue_trial({p.name: min(max(default[p.name], p.low), p.high) for p in space})
        studies[c] = study
    total = budget * len(controllers)
    while any(len(done[c]) < budget for c in controllers):
        asked, jobs = [], []
        for c in controllers:
            for _ in range(min(population, budget - len(done[c]))):
                trial = studies[c].ask(spaces[c])
                gains = {k: float(f"{v:.4g}") for k, v in trial.params.items()}
                asked.append((c, trial))
                jobs.append(Job(scenario, c, gains, duration_s=duration_s))
        results = run_campaign(jobs, engine=engine, workers=workers)
        for (c, trial), jr in zip(asked, results, strict=True):
            ev = evaluation_of(jr)
            done[c].append(ev)
            if ev.completed:
                studies[c].tell(trial, list(ev.values))
            else:
                studies[c].tell(trial, state=optuna.trial.TrialState.FAIL)
        if progress is not None:
            progress(sum(len(v) for v in done.values()), total)
    meta = {"method": DESCRIPTION, "budget": budget, "population": population, "seed": seed,
            "duration_s": duration_s, "tuned_on": scenario.name}  # fmt: skip
    return {c: Front(c, scenario.name, tuple(done[c]), dict(meta)) for c in controllers}


def evaluate_on(
    fronts: dict[str, Front],
    scenarios: Sequence[Scenario],
    *,
    engine: str = "process",
    workers: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> dict[str, dict[str, Front]]:
    """Run each controller's front points (steady and rms fronts) on held-out scenarios.

    Returns ``scenario name -> controller -> Front`` of those runs (full task duration).
    """
    chosen: dict[str, list[dict[str, float]]] = {}
    for c, f in fronts.items():
        seen, gains = set(), []
        for g in f.front_gains("steady_error") + f.front_gains("rms_error"):
            key = tuple(sorted(g.items()))
            if key not in seen:
                seen.add(key)
                gains.append(g)
        chosen[c] = gains
    jobs = [Job(sc, c, g) for sc in scenarios for c, gs in chosen.items() for g in gs]

    def report(done, total, _jr):
        if progress is not None:
            progress(done, total)

    results = run_campaign(jobs, engine=engine, workers=workers, progress=report)
    out: dict[str, dict[str, list[Evaluation]]] = {
        sc.name: {c: [] for c in chosen} for sc in scenarios
    }
    for jr in results:
        out[jr.job.scenario.name][jr.job.controller].append(evaluation_of(jr))
    meta = {"evaluated": "the tuning scenario's steady and rms front points, held out"}
    return {
        s: {c: Front(c, s, tuple(evs), dict(meta)) for c, evs in per.items()}
        for s, per in out.items()
    }
