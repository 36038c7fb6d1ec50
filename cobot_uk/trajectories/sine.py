"""Sinusoidal joint references about a centre posture."""

from __future__ import annotations

import math

import numpy as np

from cobot_uk import validation as v
from cobot_uk.errors import InvalidParameterError
from cobot_uk.trajectories.base import Trajectory, TrajectoryPoint


class SineTrajectory(Trajectory):
    """``q_d = center + amplitude sin(2 pi t / period + phase)`` per joint."""

    def __init__(self, center, amplitude, period, phase=0.0):
        center = v.vector("center", center)
        n = center.size
        super().__init__(n)
        self.center = center
        self.amplitude = np.broadcast_to(v.vector("amplitude", amplitude), (n,)).copy()
        self.period = np.broadcast_to(v.vector("period", period), (n,)).copy()
        if np.any(self.period <= 0):
            raise InvalidParameterError(f"period must be > 0, got {self.period}")
        self.phase = np.broadcast_to(v.vector("phase", phase), (n,)).copy()
        self.omega = 2.0 * math.pi / self.period
        self._amp_v = self.amplitude * self.omega
        self._amp_a = -self.amplitude * self.omega**2
        self._arg = np.zeros(n)
        self._s = np.zeros(n)

    def _fill(self, t, q, qd, qdd):
        arg, s = self._arg, self._s
        np.multiply(self.omega, t, out=arg)
        arg += self.phase
        np.sin(arg, out=s)
        np.cos(arg, out=qd)
        qd *= self._amp_v
        np.multiply(self._amp_a, s, out=qdd)
        np.multiply(self.amplitude, s, out=q)
        q += self.center

    def sample(self, times: np.ndarray) -> TrajectoryPoint:
        """:meth:`_fill` at every time at once (the same operations, on (len(times), n))."""
        arg = np.multiply(self.omega, np.asarray(times, dtype=float)[:, None])
        arg += self.phase
        s = np.sin(arg)
        qd = np.cos(arg)
        qd *= self._amp_v
        q = np.multiply(self.amplitude, s)
        q += self.center
        return TrajectoryPoint(q, qd, np.multiply(self._amp_a, s))
