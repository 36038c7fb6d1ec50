"""The controller's nominal model: Pinocchio's M, C qdot + G, plus nominal friction.

:class:`NominalModel` runs the rigid-body algorithms once per control step and hands out a
:class:`RobotState`; controllers and constraints read the state and never recompute it.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin
from scipy.linalg import lapack

from cobot_uk.actuators.friction import FrictionModel
from cobot_uk.errors import InvalidParameterError, ModelError


def build_pinocchio(urdf: str, joint_names: Sequence[str], armature: np.ndarray) -> pin.Model:
    """Pinocchio model of ``urdf`` with the reflected rotor inertia on M's diagonal."""
    try:
        model = pin.buildModelFromXML(urdf)
    except Exception as exc:  # pinocchio raises plain RuntimeError / ValueError
        raise ModelError(f"Pinocchio could not build the URDF: {exc}") from exc
    idx = velocity_indices(model, joint_names)
    if model.nv != len(joint_names):
        raise ModelError(
            f"the URDF has {model.nv} degrees of freedom but {len(joint_names)} joints were named"
        )
    model.armature[idx] = np.asarray(armature, dtype=float)
    return model


def velocity_indices(model: pin.Model, joint_names: Sequence[str]) -> np.ndarray:
    """Index in Pinocchio's velocity vector of each named joint (each must have 1 DoF)."""
    idx = []
    for name in joint_names:
        if not model.existJointName(name):
            raise ModelError(f"joint {name!r} is not in the Pinocchio model")
        jid = model.getJointId(name)
        if model.nvs[jid] != 1 or model.nqs[jid] != 1:
            raise ModelError(f"joint {name!r} must have one degree of freedom")
        idx.append(model.idx_vs[jid])
    return np.array(idx, dtype=int)


class RobotState:
    """Nominal-model terms at one ``(q, qdot)``; arrays are overwritten by the next update.

    Attributes (``n`` joints, in the robot description's joint order):
    ``q`` [rad], ``qdot`` [rad/s], ``M`` nominal inertia with reflected rotor inertia
    [kg m^2] (n, n), ``h`` = ``Cbar qdot + Gbar`` [N m], ``F`` nominal
    friction and rotor damping ``Fbar`` [N m], ``chol`` lower Cholesky factor of ``M``.
    """

    def __init__(self, n: int):
        self.n = n
        self.t = 0.0
        self.q = np.zeros(n)
        self.qdot = np.zeros(n)
        self.M = np.eye(n)
        self.h = np.zeros(n)
        self.F = np.zeros(n)
        self.chol = np.eye(n)

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """``M^-1 rhs`` by the Cholesky factor (rhs of shape (n,) or (n, k))."""
        x, info = lapack.dpotrs(self.chol, rhs, lower=1)
        if info != 0:
            raise ModelError(f"Cholesky solve failed (LAPACK info {info})")
        return x


class NominalModel:
    """What the controller knows of the robot: Mbar, Cbar, Gbar (Pinocchio) and Fbar."""

    def __init__(
        self,
        urdf: str,
        joint_names: Sequence[str],
        armature: np.ndarray,
        damping: np.ndarray,
        friction: FrictionModel,
    ):
        self.joint_names = tuple(joint_names)
        self.n = len(self.joint_names)
        self.pin_model = build_pinocchio(urdf, joint_names, armature)
        self.pin_data = self.pin_model.createData()
        self.idx = velocity_indices(self.pin_model, joint_names)
        self.identity_order = bool(np.array_equal(self.idx, np.arange(self.n)))
        self.damping = np.asarray(damping, dtype=float)
        if friction.n != self.n:
            raise InvalidParameterError(f"friction model has {friction.n} joints, need {self.n}")
        self.friction = friction
        self.state = RobotState(self.n)
        self._q = np.zeros(self.pin_model.nq)
        self._v = np.zeros(self.pin_model.nv)
        self._slope = np.zeros(self.n)
        self._lower = np.tril_indices(self.n, -1)

    def update(self, q: np.ndarray, qdot: np.ndarray, t: float = 0.0) -> RobotState:
        """Evaluate the nominal terms at ``(q, qdot)`` and return the (shared) state."""
        s = self.state
        s.t = t
        s.q[:] = q
        s.qdot[:] = qdot
        if self.identity_order:
            pq, pv = s.q, s.qdot
        else:
            self._q[self.idx] = q
            self._v[self.idx] = qdot
            pq, pv = self._q, self._v
        model, data = self.pin_model, self.pin_data
        M = pin.crba(model, data, pq)
        h = pin.nonLinearEffects(model, data, pq, pv)
        if self.identity_order:
            s.M[:] = M
            s.h[:] = h
        else:
            s.M[:] = M[np.ix_(self.idx, self.idx)]
            s.h[:] = h[self.idx]
        if self.n > 1:
            s.M[self._lower] = s.M.T[self._lower]  # crba fills the upper triangle
        self.friction.evaluate(s.qdot, None, s.F, self._slope)
        s.F += self.damping * s.qdot
        chol, info = lapack.dpotrf(s.M, lower=1, clean=1)
        if info != 0:
            raise ModelError(f"nominal inertia matrix is not positive definite at q={s.q}")
        s.chol[:] = chol
        return s
