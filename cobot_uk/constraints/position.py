"""The end effector's position on a path: ``A = J_p``, ``e = p - p_d`` (world frame)."""

from __future__ import annotations

import numpy as np

from cobot_uk import validation as v
from cobot_uk.constraints.base import TaskSpaceConstraint, TaskTerms
from cobot_uk.dynamics.model import RobotState
from cobot_uk.errors import InvalidParameterError
from cobot_uk.trajectories.base import Trajectory


class PositionConstraint(TaskSpaceConstraint):
    """Follow ``p_d(t)`` with the origin of ``frame``: ``A = S^T J_p``, ``e = S^T (p - p_d)``,
    ``v = edot = S^T (J_p qdot - pdot_d)``, ``a_ref = S^T (pddot_d - (Jdot qdot)_p)``.

    ``axes`` (3, k), orthonormal columns, selects the directions constrained (default all three,
    ``S = I``): a plane's two in-plane axes leave its normal to a surface constraint.
    """

    def __init__(self, frame: str, path: Trajectory, n: int, kappa=20.0, axes=None):
        if path.n != 3:
            raise InvalidParameterError(f"a position path has 3 coordinates, got {path.n}")
        S = np.eye(3) if axes is None else np.array(axes, dtype=float).reshape(3, -1)
        if not np.allclose(S.T @ S, np.eye(S.shape[1]), atol=1e-9):
            raise InvalidParameterError("axes must have orthonormal columns")
        super().__init__(S.shape[1], n, kappa, ("m",) * S.shape[1], (str(frame),))
        self.frame = str(frame)
        self.path = path
        self.S = S
        self._A = np.zeros((self.m, n))
        self._e = np.zeros(self.m)
        self._v = np.zeros(self.m)
        self._a = np.zeros(self.m)

    def task_terms(self, state: RobotState, t: float) -> TaskTerms:
        f = state.frame(self.frame)
        ref = self.path.evaluate(t)
        S = self.S
        np.matmul(S.T, f.J[:3], out=self._A)
        np.matmul(S.T, f.p - ref.q, out=self._e)
        np.matmul(S.T, f.J[:3] @ state.qdot - ref.qdot, out=self._v)
        np.matmul(S.T, ref.qddot - f.Jdot_qdot[:3], out=self._a)
        return TaskTerms(self._A, self._e, self._v, self._v, self._a)

    def reference_position(self, t: float) -> np.ndarray:
        """``p_d(t)`` [m] (a copy), for plots and the viewer."""
        return self.path.evaluate(t).q.copy()


def target_path(p) -> Trajectory:
    """A fixed point as a path (hold a position)."""
    from cobot_uk.trajectories import StepTrajectory

    p = v.vector("target position", p, 3).copy()
    return StepTrajectory(p, p)
