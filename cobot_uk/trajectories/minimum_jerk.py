"""Point-to-point motion with a minimum-jerk (quintic) profile."""

from __future__ import annotations

from cobot_uk import validation as v
from cobot_uk.trajectories.base import Trajectory


class MinimumJerkTrajectory(Trajectory):
    """From ``start`` to ``goal`` in ``duration`` [s] starting at ``t0`` [s], at rest at both ends.

    ``s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5`` with ``tau = (t - t0) / duration``; holds
    ``start`` before ``t0`` and ``goal`` after ``t0 + duration``.
    """

    def __init__(self, start, goal, duration: float, t0: float = 0.0):
        start = v.vector("start", start)
        super().__init__(start.size)
        self.start = start
        self.delta = v.vector("goal", goal, start.size) - start
        self.duration = v.positive("duration", duration)
        self.t0 = v.nonnegative("t0", t0)

    def _fill(self, t, q, qd, qdd):
        T = self.duration
        tau = min(max((t - self.t0) / T, 0.0), 1.0)
        s = tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)
        ds = 30.0 * tau**2 * (1.0 - tau) ** 2 / T
        dds = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / T**2
        q[:] = self.start + self.delta * s
        qd[:] = self.delta * ds
        qdd[:] = self.delta * dds
