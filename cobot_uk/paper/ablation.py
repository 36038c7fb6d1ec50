"""What each UK term buys: the same controller with a term removed, at the same gains.

``uk-p1p2@uk-arc`` is ``uk-p1p2`` run with ``uk-arc``'s gains (its kappa, eta and P: the
terms p1 and p2 are then exactly those of ``uk-arc``), so any difference between the two runs
is p3's and the leakage law's. ``uk-p1@uk-arc`` removes p2 as well. The same is done for the
variant ``uk-arc-bl``. A claim that credits p3 is judged against these runs, never against a
separately tuned ``uk-p1p2``.
"""

from __future__ import annotations

from dataclasses import fields

import numpy as np

from cobot_uk.controllers.udwadia_kalaba import UKGains
from cobot_uk.experiments.campaign import Job
from cobot_uk.scenario import Scenario
from cobot_uk.simulation.result import RunResult

# label -> (controller that runs, controller whose gains it runs with)
ABLATIONS: dict[str, tuple[str, str]] = {
    "uk-p1p2@uk-arc": ("uk-p1p2", "uk-arc"),
    "uk-p1@uk-arc": ("uk-p1", "uk-arc"),
    "uk-p1p2@uk-arc-bl": ("uk-p1p2", "uk-arc-bl"),
    "uk-p1@uk-arc-bl": ("uk-p1", "uk-arc-bl"),
}
UK_KEYS = {f.name for f in fields(UKGains)} | {"kappa"}


def without_p3(controller: str) -> str:
    """The label of ``controller``'s ablation with p3 (and the adaptive law) removed."""
    return f"uk-p1p2@{controller}"


def ablation_gains(scenario: Scenario, source: str) -> dict:
    """``source``'s gains in ``scenario``, restricted to the keys the UK law's terms share."""
    return {k: v for k, v in scenario.controllers.get(source, {}).items() if k in UK_KEYS}


def ablation_jobs(scenario: Scenario, duration_s: float | None = None) -> list[Job]:
    return [
        Job(scenario, runs, ablation_gains(scenario, source), duration_s=duration_s, label=label)
        for label, (runs, source) in ABLATIONS.items()
        if source in scenario.controllers
    ]


def p3_share(result: RunResult, t_from: float = 0.0) -> np.ndarray:
    """``|p3| / |p1 + p2|`` at every step from ``t_from`` [s] (joint-space norms)."""
    p3 = result.diagnostics["p3"]
    rest = result.tau_cmd - p3
    keep = result.time >= t_from
    num = np.linalg.norm(p3[keep], axis=1)
    den = np.maximum(np.linalg.norm(rest[keep], axis=1), 1e-12)
    return num / den
