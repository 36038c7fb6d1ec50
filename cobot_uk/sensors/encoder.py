"""What the controllers measure: quantised joint position and an estimated joint velocity.

Each joint module reads its position with a motor-side encoder of ``2^bits`` counts per motor
revolution, i.e. a joint-side quantum of ``2 pi / (2^bits N)``; where the count boundaries lie
relative to the joint's zero is the encoder's ``offset`` (a fraction of one count per joint,
drawn from the scenario's seed). The joint velocity is the backward difference of the measured
position over the control period, low-pass filtered (first order, cutoff
``velocity_filter_hz``, discretised exactly). Every controller sees the same measurements; logs
and metrics use the true state.

Each part can be switched off alone (``quantise=False``: exact positions;
``velocity_filter=False``: the raw difference), or all of it (``ideal=True``: the controllers
see the true state).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numba
import numpy as np

from cobot_uk import validation as v
from cobot_uk.actuators.params import JointModuleParams
from cobot_uk.errors import InvalidParameterError


class Encoders:
    """Sensing of ``n`` joints at the control period ``dt``.

    ``offset``: position of the count grid per joint, in counts, each in ``[0, 1)`` (a number
    or ``n`` numbers; default 0).
    """

    def __init__(
        self,
        modules: Sequence[JointModuleParams],
        dt: float,
        *,
        ideal: bool = False,
        quantise: bool = True,
        velocity_filter: bool = True,
        offset: float | Sequence[float] = 0.0,
    ):
        self.n = len(modules)
        self.dt = v.positive("dt", dt)
        self.ideal = bool(ideal)
        self.quantise = bool(quantise)
        self.velocity_filter = bool(velocity_filter)
        counts = np.array([2.0**m.encoder.bits for m in modules])
        ratio = np.array([m.reducer.ratio for m in modules])
        self.quantum = 2.0 * math.pi / (counts * ratio)  # joint-side resolution [rad]
        frac = np.broadcast_to(v.vector("encoder offset", offset), (self.n,)).copy()
        if np.any((frac < 0.0) | (frac >= 1.0)):
            raise InvalidParameterError(f"encoder offset must be in [0, 1) counts, got {frac}")
        self.offset = frac * self.quantum  # [rad]
        cutoff = np.array([m.encoder.velocity_filter_hz for m in modules])
        self.alpha = np.exp(-2.0 * math.pi * cutoff * self.dt)
        if not self.velocity_filter:
            self.alpha[:] = 0.0
        self.q = np.zeros(self.n)
        self.qdot = np.zeros(self.n)
        self._q_prev = np.zeros(self.n)
        self._diff = np.zeros(self.n)

    @property
    def velocity_resolution(self) -> np.ndarray:
        """Smallest non-zero step of the raw velocity estimate, ``quantum / dt`` [rad/s]."""
        return self.quantum / self.dt

    def reset(self, q0: np.ndarray, qdot0: np.ndarray) -> None:
        self._position(q0, self._q_prev)
        self.qdot[:] = qdot0

    def _position(self, q: np.ndarray, out: np.ndarray) -> np.ndarray:
        """Measured position: ``q`` rounded to the (offset) count grid, or exact."""
        if not self.quantise:
            out[:] = q
            return out
        np.add(q, self.offset, out=out)
        np.divide(out, self.quantum, out=out)
        np.round(out, out=out)
        out *= self.quantum
        out -= self.offset
        return out

    def measure(self, q: np.ndarray, qdot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(q_measured, qdot_estimated)`` from the true state (buffers reused)."""
        if self.ideal:
            self.q[:] = q
            self.qdot[:] = qdot
            return self.q, self.qdot
        qm = self._position(q, self.q)
        np.subtract(qm, self._q_prev, out=self._diff)
        self._diff *= (1.0 - self.alpha) / self.dt
        self.qdot *= self.alpha
        self.qdot += self._diff
        self._q_prev[:] = qm
        return qm, self.qdot

    def compiled_args(self) -> tuple:
        """The arguments of :func:`measure_compiled` after ``q, qdot``: this sensor's settings
        and its own buffers (``self.q``, ``self.qdot`` are what it measured)."""
        return (self.ideal, self.quantise, self.quantum, self.offset, self.alpha, self.dt,
                self._q_prev, self.q, self.qdot)  # fmt: skip


@numba.njit(cache=True)
def measure_compiled(
    q, qdot, ideal, quantise, quantum, offset, alpha, dt, q_prev, q_meas, qdot_est
):  # pragma: no cover - compiled
    """:meth:`Encoders.measure` in compiled code, the same arithmetic in the same order."""
    if ideal:
        q_meas[:] = q
        qdot_est[:] = qdot
        return
    for j in range(q.shape[0]):
        x = q[j]
        if quantise:
            x = np.rint((x + offset[j]) / quantum[j]) * quantum[j] - offset[j]
        diff = (x - q_prev[j]) * ((1.0 - alpha[j]) / dt)
        qdot_est[j] = qdot_est[j] * alpha[j] + diff
        q_meas[j] = x
        q_prev[j] = x
