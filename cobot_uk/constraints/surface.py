"""The end effector on a surface: one holonomic row ``g(p) = 0`` (a plane or a sphere)."""

from __future__ import annotations

import numpy as np

from cobot_uk import validation as v
from cobot_uk.constraints.base import TaskSpaceConstraint, TaskTerms
from cobot_uk.dynamics.model import RobotState
from cobot_uk.errors import InvalidParameterError


class PlaneConstraint(TaskSpaceConstraint):
    """Keep ``frame``'s origin on the plane ``normal . p = offset`` (``normal`` made unit).

    ``e = g = normal . p - offset`` [m], ``A = normal^T J_p``, ``v = edot = normal . pdot``,
    ``a_ref = -normal . (Jdot qdot)_p``. Another constraint moves the point within the plane.
    """

    def __init__(self, frame: str, normal, offset: float, n: int, kappa=20.0):
        super().__init__(1, n, kappa, ("m",), (str(frame),))
        normal = v.vector("plane normal", normal, 3)
        norm = float(np.linalg.norm(normal))
        if norm < 1e-9:
            raise InvalidParameterError("plane normal must not be zero")
        self.frame = str(frame)
        self.normal = normal / norm
        self.offset = v.real("plane offset", offset) / norm
        self._A = np.zeros((1, n))
        self._e = np.zeros(1)
        self._v = np.zeros(1)
        self._a = np.zeros(1)

    def task_terms(self, state: RobotState, t: float) -> TaskTerms:
        f = state.frame(self.frame)
        nrm = self.normal
        np.matmul(nrm, f.J[:3], out=self._A[0])
        self._e[0] = nrm @ f.p - self.offset
        self._v[0] = self._A[0] @ state.qdot
        self._a[0] = -(nrm @ f.Jdot_qdot[:3])
        return TaskTerms(self._A, self._e, self._v, self._v, self._a)


class SphereConstraint(TaskSpaceConstraint):
    """Keep ``frame``'s origin on the sphere ``||p - centre|| = radius``.

    With ``u = (p - centre) / ||p - centre||``: ``e = ||p - centre|| - radius``,
    ``A = u^T J_p``, ``v = edot = u . pdot`` and ``a_ref = -udot . pdot - u . (Jdot qdot)_p``,
    ``udot = (I - u u^T) pdot / ||p - centre||``.
    """

    def __init__(self, frame: str, centre, radius: float, n: int, kappa=20.0):
        super().__init__(1, n, kappa, ("m",), (str(frame),))
        self.frame = str(frame)
        self.centre = v.vector("sphere centre", centre, 3).copy()
        self.radius = v.positive("sphere radius", radius)
        self._A = np.zeros((1, n))
        self._e = np.zeros(1)
        self._v = np.zeros(1)
        self._a = np.zeros(1)

    def task_terms(self, state: RobotState, t: float) -> TaskTerms:
        f = state.frame(self.frame)
        d = f.p - self.centre
        dist = float(np.linalg.norm(d))
        if dist < 1e-9:
            raise InvalidParameterError("the frame is at the sphere's centre: no normal")
        u = d / dist
        pdot = f.J[:3] @ state.qdot
        np.matmul(u, f.J[:3], out=self._A[0])
        self._e[0] = dist - self.radius
        self._v[0] = u @ pdot
        udot = (pdot - u * (u @ pdot)) / dist
        self._a[0] = -(udot @ pdot) - u @ f.Jdot_qdot[:3]
        return TaskTerms(self._A, self._e, self._v, self._v, self._a)
