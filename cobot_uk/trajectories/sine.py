"""Sinusoidal joint references about a centre posture."""

from __future__ import annotations

import math

import numpy as np

from cobot_uk import validation as v
from cobot_uk.errors import InvalidParameterError
from cobot_uk.trajectories.base import Trajectory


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

    def _fill(self, t, q, qd, qdd):
        arg = self.omega * t + self.phase
        s, c = np.sin(arg), np.cos(arg)
        q[:] = self.center + self.amplitude * s
        qd[:] = self.amplitude * self.omega * c
        qdd[:] = -self.amplitude * self.omega**2 * s
