"""Joint trajectory tracking as a servo constraint."""

from __future__ import annotations

import numpy as np

from cobot_uk import validation as v
from cobot_uk.constraints.base import Constraint, ConstraintTerms, TaskTerms
from cobot_uk.dynamics.model import RobotState
from cobot_uk.errors import InvalidParameterError
from cobot_uk.trajectories.base import Trajectory, TrajectoryPoint


class JointTrajectoryConstraint(Constraint):
    """Follow ``q_d(t)``: ``A = I``, ``b = qdot_d - kappa (q - q_d)``, ``c = db/dt``.

    So ``c = qddot_d - kappa (qdot - qdot_d)`` and ``rho = (qdot - qdot_d) + kappa (q - q_d)``;
    on the manifold ``rho = 0`` the error decays as ``exp(-kappa t)``.
    """

    identity_A = True

    def __init__(self, trajectory: Trajectory, kappa: float | np.ndarray):
        self.trajectory = trajectory
        self.n = self.m = trajectory.n
        self.kappa = np.broadcast_to(v.vector("kappa", kappa), (self.n,)).copy()
        if np.any(self.kappa <= 0):
            raise InvalidParameterError(f"kappa must be > 0, got {self.kappa}")
        self._A = np.eye(self.n)
        self._A.setflags(write=False)
        self._b = np.zeros(self.n)
        self._c = np.zeros(self.n)
        self._e = np.zeros(self.n)
        self._v = np.zeros(self.n)
        self.units = ("rad",) * self.n

    def evaluate(self, state: RobotState, t: float) -> ConstraintTerms:
        ref = self.trajectory.evaluate(t)
        b, c = self._b, self._c
        np.subtract(ref.q, state.q, out=b)  # b = qdot_d - kappa (q - q_d)
        b *= self.kappa
        b += ref.qdot
        np.subtract(ref.qdot, state.qdot, out=c)  # c = qddot_d - kappa (qdot - qdot_d)
        c *= self.kappa
        c += ref.qddot
        return ConstraintTerms(self._A, b, c)

    def joint_reference(self, t: float) -> TrajectoryPoint:
        return self.trajectory.evaluate(t)

    def task_terms(self, state: RobotState, t: float) -> TaskTerms:
        """``e = q - q_d``, ``v = edot = qdot - qdot_d``, ``a_ref = qddot_d`` (with ``A = I``)."""
        ref = self.trajectory.evaluate(t)
        np.subtract(state.q, ref.q, out=self._e)
        np.subtract(state.qdot, ref.qdot, out=self._v)
        return TaskTerms(self._A, self._e, self._v, self._v, ref.qddot)
