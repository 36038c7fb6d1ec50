"""The gain rule: the same search, with the same budget, for every controller.

For each controller: evaluate the library default, then a seeded Latin-hypercube sample in
the log-scaled space of :mod:`cobot_uk.tuning.space` (a third of the budget), then
Nelder-Mead from the best point found with the rest of the budget. Every evaluation is one
closed-loop run of the tuning scenario through the same actuator and limits, scored by
:class:`cobot_uk.tuning.objective.Objective`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize
from scipy.stats import qmc

from cobot_uk.errors import InvalidParameterError
from cobot_uk.scenario import Scenario, build_simulation
from cobot_uk.tuning.objective import Objective
from cobot_uk.tuning.space import space_for, start_point, to_gains, to_unit


@dataclass(frozen=True)
class SearchResult:
    controller: str
    gains: dict[str, float]
    score: float
    default_score: float
    evaluations: int


DESCRIPTION = (
    "log-scaled ranges per controller (cobot_uk/tuning/space.py); evaluate the library default, "
    "then a seeded Latin-hypercube sample (a third of the budget), then Nelder-Mead from the "
    "best point with the rest of the budget"
)


class _BudgetSpentError(Exception):
    pass


def tune(
    scenario: Scenario | Sequence[Scenario],
    controller: str,
    *,
    budget: int = 60,
    seed: int = 0,
    objective: Objective | None = None,
) -> SearchResult:
    """The gains of ``controller`` by the rule above. ``scenario``: the tuning scenario, or a
    training set of them (sampled plants): a candidate's score is then the mean over the set,
    and ``budget`` counts candidates (each runs once on every scenario of the set)."""
    objective = objective or Objective()
    scenarios = [scenario] if isinstance(scenario, Scenario) else list(scenario)
    if not scenarios:
        raise InvalidParameterError("tune needs at least one scenario")
    scenario = scenarios[0]
    space = space_for(controller)
    cache: dict[tuple, float] = {}
    best = {"score": np.inf, "gains": None}

    def f(unit: np.ndarray) -> float:
        gains = to_gains(controller, np.clip(unit, 0.0, 1.0))
        key = tuple(sorted(gains.items()))
        if key in cache:
            return cache[key]
        if len(cache) >= budget:
            raise _BudgetSpentError
        value = float(np.mean([objective.evaluate(build_simulation(sc, controller, gains))
                               for sc in scenarios]))  # fmt: skip
        cache[key] = value
        if value < best["score"]:
            best["score"], best["gains"] = value, gains
        return value

    # start from the library defaults, not from gains the scenario may already carry
    start = start_point(controller, build_simulation(scenario, controller, gains={}))
    x0 = to_unit(controller, start)
    default_score = f(x0)
    n_random = max(0, budget // 3 - 1)
    try:
        if n_random:
            sample = qmc.LatinHypercube(d=len(space), seed=seed).random(n_random)
            for u in sample:
                f(u)
        x_best = to_unit(controller, best["gains"])
        steps = [np.clip(x_best + 0.1 * e, 0.0, 1.0) for e in np.eye(len(space))]
        simplex = np.vstack([x_best, *steps])
        minimize(
            f,
            x_best,
            method="Nelder-Mead",
            bounds=[(0.0, 1.0)] * len(space),
            options={"initial_simplex": simplex, "maxfev": budget, "xatol": 1e-3, "fatol": 1e-5},
        )
    except _BudgetSpentError:
        pass
    return SearchResult(controller, best["gains"], float(best["score"]), default_score, len(cache))
