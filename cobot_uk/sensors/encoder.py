"""What the controllers measure: quantised joint position and an estimated joint velocity.

Each joint module reads its position with a motor-side encoder of ``2^bits`` counts per motor
revolution, i.e. a joint-side quantum of ``2 pi / (2^bits N)``; the joint velocity is the
backward difference of the measured position over the control period, low-pass filtered
(first order, cutoff ``velocity_filter_hz``, discretised exactly). Every controller sees the
same measurements; logs and metrics use the true state.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from cobot_uk import validation as v
from cobot_uk.actuators.params import JointModuleParams


class Encoders:
    """Sensing of ``n`` joints at the control period ``dt``; ``ideal=True`` passes the truth."""

    def __init__(self, modules: Sequence[JointModuleParams], dt: float, *, ideal: bool = False):
        self.n = len(modules)
        self.dt = v.positive("dt", dt)
        self.ideal = bool(ideal)
        counts = np.array([2.0**m.encoder.bits for m in modules])
        ratio = np.array([m.reducer.ratio for m in modules])
        self.quantum = 2.0 * math.pi / (counts * ratio)  # joint-side resolution [rad]
        cutoff = np.array([m.encoder.velocity_filter_hz for m in modules])
        self.alpha = np.exp(-2.0 * math.pi * cutoff * self.dt)
        self.q = np.zeros(self.n)
        self.qdot = np.zeros(self.n)
        self._q_prev = np.zeros(self.n)
        self._diff = np.zeros(self.n)

    def reset(self, q0: np.ndarray, qdot0: np.ndarray) -> None:
        self._quantise(q0, self._q_prev)
        self.qdot[:] = qdot0

    def _quantise(self, q: np.ndarray, out: np.ndarray) -> np.ndarray:
        np.divide(q, self.quantum, out=out)
        np.round(out, out=out)
        out *= self.quantum
        return out

    def measure(self, q: np.ndarray, qdot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(q_measured, qdot_estimated)`` from the true state (buffers reused)."""
        if self.ideal:
            self.q[:] = q
            self.qdot[:] = qdot
            return self.q, self.qdot
        qm = self._quantise(q, self.q)
        np.subtract(qm, self._q_prev, out=self._diff)
        self._diff *= (1.0 - self.alpha) / self.dt
        self.qdot *= self.alpha
        self.qdot += self._diff
        self._q_prev[:] = qm
        return qm, self.qdot
