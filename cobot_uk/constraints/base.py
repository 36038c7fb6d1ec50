"""Servo constraints ``A(q, t) qdot = b(q, t)`` and their derivative ``A qddot = c``.

A constraint is the task the UK controller follows (paper eqs. 18-19). ``rho = A qdot - b``
measures how far the state is from the constraint manifold.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import NamedTuple

import numpy as np

from cobot_uk.dynamics.model import RobotState
from cobot_uk.trajectories.base import TrajectoryPoint


class ConstraintTerms(NamedTuple):
    """``A`` (m, n), ``b`` (m,), ``c`` (m,) at one state and time."""

    A: np.ndarray
    b: np.ndarray
    c: np.ndarray


class Constraint(ABC):
    """``m`` servo constraints on ``n`` joints."""

    m: int
    n: int
    identity_A: bool = False  # True when A is the identity for every state (joint tracking)

    @abstractmethod
    def evaluate(self, state: RobotState, t: float) -> ConstraintTerms:
        """``(A, b, c)`` at the state's ``(q, qdot)`` and time ``t`` [s]."""

    def residual(self, state: RobotState, t: float) -> np.ndarray:
        """``rho = A qdot - b``, shape (m,)."""
        A, b, _ = self.evaluate(state, t)
        return A @ state.qdot - b

    def joint_reference(self, t: float) -> TrajectoryPoint | None:
        """The joint-space reference, for joint-space constraints; ``None`` otherwise."""
        return None
