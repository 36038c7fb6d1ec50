"""A joint reference given by samples at a fixed period (from inverse kinematics)."""

from __future__ import annotations

import numpy as np

from cobot_uk import validation as v
from cobot_uk.errors import InvalidParameterError
from cobot_uk.trajectories.base import Trajectory


class SampledTrajectory(Trajectory):
    """``q_d``, ``qdot_d``, ``qddot_d`` sampled every ``dt`` from ``t = 0`` (arrays (N, n)),
    interpolated linearly between samples and held after the last one."""

    def __init__(self, dt: float, q: np.ndarray, qdot: np.ndarray, qddot: np.ndarray):
        q, qdot, qddot = (np.array(x, dtype=float) for x in (q, qdot, qddot))
        if q.ndim != 2 or q.shape[0] < 2 or qdot.shape != q.shape or qddot.shape != q.shape:
            raise InvalidParameterError(
                f"samples must be three arrays of the same shape (N >= 2, n), got {q.shape}, "
                f"{qdot.shape}, {qddot.shape}"
            )
        if not (
            np.all(np.isfinite(q)) and np.all(np.isfinite(qdot)) and np.all(np.isfinite(qddot))
        ):
            raise InvalidParameterError("samples must be finite")
        super().__init__(q.shape[1])
        self.dt = v.positive("dt", dt)
        self.samples = (q, qdot, qddot)
        self.duration = (q.shape[0] - 1) * self.dt

    def _fill(self, t, q, qd, qdd):
        x = min(max(t / self.dt, 0.0), self.samples[0].shape[0] - 1.0)
        k = int(x)
        k1 = min(k + 1, self.samples[0].shape[0] - 1)
        w = x - k
        for out, arr in zip((q, qd, qdd), self.samples, strict=True):
            out[:] = (1.0 - w) * arr[k] + w * arr[k1]
