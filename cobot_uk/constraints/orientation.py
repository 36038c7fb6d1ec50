"""The end effector's orientation held or tracked: three rows from the SO(3) log map.

Everything is in world axes, as the world-aligned Jacobian's angular rows are: ``omega = J_w
qdot``. With ``R_e = R R_d^T`` (the rotation from the reference to the actual frame, in world
axes) and ``e = log3(R_e)``, the error's angular velocity is ``omega_e = omega - R_e omega_d``
and ``edot = Jlog3(R_e) R_e^T omega_e`` (Pinocchio's ``Jlog3`` is the right Jacobian's
inverse). The rows are ``A = J_w``, ``v = omega_e``, ``a_ref = d/dt(R_e omega_d) - (Jdot
qdot)_w = omega_e x (R_e omega_d) + R_e omegadot_d - (Jdot qdot)_w``. So ``b = R_e omega_d -
kappa e`` and on ``rho = 0``, ``omega_e = -kappa e`` and ``edot = -kappa e`` exactly (the log's
Jacobian leaves ``e`` itself unchanged). Derivation: docs/task_space.md.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from cobot_uk import validation as v
from cobot_uk.constraints.base import TaskSpaceConstraint, TaskTerms
from cobot_uk.dynamics.model import RobotState
from cobot_uk.paths.orientation import OrientationTarget


class OrientationConstraint(TaskSpaceConstraint):
    """Hold or track ``R_d(t)`` with ``frame``'s orientation (three rows, errors in rad).

    ``kappa`` is one number for the three rows: ``edot = -kappa e`` on the manifold relies on
    the log's Jacobian leaving ``e`` unchanged, which a different rate per axis would break.
    """

    def __init__(self, frame: str, target: OrientationTarget, n: int, kappa: float = 20.0):
        v.positive("orientation kappa (one number for the three rows)", kappa)
        super().__init__(3, n, kappa, ("rad",) * 3, (str(frame),))
        self.frame = str(frame)
        self.target = target
        self._A = np.zeros((3, n))
        self._e = np.zeros(3)
        self._edot = np.zeros(3)
        self._v = np.zeros(3)
        self._a = np.zeros(3)

    def task_terms(self, state: RobotState, t: float) -> TaskTerms:
        f = state.frame(self.frame)
        ref = self.target.evaluate(t)
        Re = f.R @ ref.R.T
        self._A[:] = f.J[3:]
        self._e[:] = pin.log3(Re)
        w_d = Re @ ref.omega  # the reference's angular velocity carried to the actual frame
        np.matmul(self._A, state.qdot, out=self._v)
        self._v -= w_d  # omega_e
        self._edot[:] = pin.Jlog3(Re) @ (Re.T @ self._v)
        _cross(self._v, w_d, self._a)
        self._a += Re @ ref.omegadot
        self._a -= f.Jdot_qdot[3:]
        return TaskTerms(self._A, self._e, self._edot, self._v, self._a)


def _cross(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> np.ndarray:
    """``a x b`` for 3-vectors into ``out`` (numpy's ``cross`` costs tens of microseconds)."""
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]
    return out
