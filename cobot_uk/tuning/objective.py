"""The score every controller's gains are judged by (lower is better).

``J = ITAE_n + w_tv * TV``: ``ITAE_n = (2 / T^2) * integral of t |e(t)| dt`` in degrees (a
time-weighted mean absolute error: transients count, lingering errors count more), plus the
total variation of the q-axis current per second [A/s] (chattering) weighted by
``w_tv = 1e-3 deg per A/s``. A run that diverges scores ``1e3`` plus the unrun fraction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cobot_uk.errors import SimulationDivergedError
from cobot_uk.simulation.result import RunResult

DIVERGED = 1e3


@dataclass(frozen=True)
class Objective:
    tv_weight: float = 1e-3  # deg per (A/s)
    duration_s: float = 3.0

    def describe(self) -> str:
        return (
            f"J = (2/T^2) int t |e| dt [deg] + {self.tv_weight:g} * TV(i_q) [A/s], "
            f"T = {self.duration_s:g} s; diverged runs score {DIVERGED:g}"
        )

    def score(self, result: RunResult, duration: float) -> float:
        if not result.completed:
            return DIVERGED + (1.0 - result.steps * result.dt / duration)
        e = np.abs(np.rad2deg(result.error)).mean(axis=1)
        t = result.time
        T = duration
        itae = 2.0 / T**2 * float(np.sum(t * e) * result.dt)
        tv = float(np.abs(np.diff(result.current, axis=0)).sum() / T / result.current.shape[1])
        value = itae + self.tv_weight * tv
        return value if math.isfinite(value) else DIVERGED

    def evaluate(self, sim) -> float:
        try:
            result = sim.run(self.duration_s)
        except SimulationDivergedError as exc:
            result = exc.result
        return self.score(result, self.duration_s)
