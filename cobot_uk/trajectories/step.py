"""Step and constant joint references."""

from __future__ import annotations

import numpy as np

from cobot_uk import validation as v
from cobot_uk.trajectories.base import Trajectory, TrajectoryPoint


class StepTrajectory(Trajectory):
    """``q_d = initial`` before ``t_step`` [s], ``final`` from then on (zero derivatives).

    With ``t_step = 0`` (the default) the reference is ``final`` for every ``t >= 0``, the
    paper's step (``q_d = pi/3`` from ``q(0) = 0``).
    """

    def __init__(self, initial, final, t_step: float = 0.0):
        final = v.vector("final", final)
        super().__init__(final.size)
        self.initial = v.vector("initial", initial, final.size)
        self.final = final
        self.t_step = v.nonnegative("t_step", t_step)

    def sample(self, times: np.ndarray) -> TrajectoryPoint:
        """:meth:`_fill` at every time at once."""
        times = np.asarray(times, dtype=float)
        q = np.where((times >= self.t_step)[:, None], self.final, self.initial)
        zero = np.zeros((len(times), self.n))
        return TrajectoryPoint(q, zero, zero.copy())

    def _fill(self, t, q, qd, qdd):
        q[:] = self.final if t >= self.t_step else self.initial
        qd[:] = 0.0
        qdd[:] = 0.0
