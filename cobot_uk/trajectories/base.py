"""Joint-space reference trajectories: position, velocity, acceleration at time t."""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import NamedTuple

import numpy as np


class TrajectoryPoint(NamedTuple):
    """Reference at one instant, each of shape (n,): [rad], [rad/s], [rad/s^2]."""

    q: np.ndarray
    qdot: np.ndarray
    qddot: np.ndarray


class Trajectory(ABC):
    """A reference ``q_d(t)`` with two derivatives; ``evaluate`` reuses its output buffers."""

    def __init__(self, n: int):
        self.n = n
        self._q = np.zeros(n)
        self._qd = np.zeros(n)
        self._qdd = np.zeros(n)
        self._t = math.nan

    @abstractmethod
    def _fill(self, t: float, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> None:
        """Write ``q_d(t)`` and its derivatives into the given arrays."""

    def evaluate(self, t: float) -> TrajectoryPoint:
        """The reference at ``t`` [s] (buffers reused; a repeated ``t`` is not recomputed)."""
        if t != self._t:
            self._fill(t, self._q, self._qd, self._qdd)
            self._t = t
        return TrajectoryPoint(self._q, self._qd, self._qdd)

    def sample(self, times: np.ndarray) -> TrajectoryPoint:
        """Fresh arrays of shape (len(times), n) (for plots and metrics, not the hot path)."""
        out = [np.zeros((len(times), self.n)) for _ in range(3)]
        for k, t in enumerate(times):
            self._fill(float(t), out[0][k], out[1][k], out[2][k])
        return TrajectoryPoint(*out)
