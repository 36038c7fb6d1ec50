"""A posture for the freedom a task leaves free, in the task's dynamically consistent null space.

The UK force is the one of least ``Mbar^-1`` norm that satisfies the rows (Gauss's principle):
it does nothing about self-motion, which then drifts on a redundant arm (docs/task_space.md).
``Posture`` adds ``N^T tau_p``, ``tau_p = Mbar (kp (q_rest - q) - kd qdot)``, with
``N^T = I - A^T (A Mbar^-1 A^T)^-1 A Mbar^-1``: ``A Mbar^-1 N^T = 0``, so the rows' accelerations
(eq. 40) are unchanged and only the self-motion is steered to ``q_rest``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cobot_uk import validation as v


@dataclass(frozen=True)
class Posture:
    q_rest: tuple[float, ...]  # [rad]
    kp: float = 25.0  # [1/s^2]
    kd: float = 10.0  # [1/s]

    def __post_init__(self) -> None:
        object.__setattr__(self, "q_rest", tuple(v.vector("posture.q_rest", self.q_rest)))
        v.nonnegative("posture.kp", self.kp)
        v.nonnegative("posture.kd", self.kd)

    def acceleration(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """``kp (q_rest - q) - kd qdot`` [rad/s^2], shape (n,)."""
        return self.kp * (np.asarray(self.q_rest) - q) - self.kd * qdot
