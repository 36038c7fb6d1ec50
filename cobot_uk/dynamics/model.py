"""The controller's nominal model: Pinocchio's M, C qdot + G, plus nominal friction.

:class:`NominalModel` runs the rigid-body algorithms once per control step and hands out a
:class:`RobotState`; controllers and constraints read the state and never recompute it.
"""

from __future__ import annotations

from collections.abc import Sequence

import numba
import numpy as np
import pinocchio as pin
from scipy.linalg import lapack

from cobot_uk.actuators.friction import FrictionModel, evaluate_compiled
from cobot_uk.errors import InvalidParameterError, ModelError, UnknownNameError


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


LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class FrameState:
    """One frame of the nominal model at one state; arrays are overwritten by the next update.

    ``p`` position of the frame's origin in the world [m] (3,); ``R`` its rotation, frame to
    world (3, 3); ``J`` its Jacobian (6, n), rows ``[linear; angular]`` in the world-aligned frame
    at the origin (Pinocchio's ``LOCAL_WORLD_ALIGNED``), columns in the robot's joint order, so
    that ``J qdot = [pdot; omega]`` with the angular velocity ``omega`` in world axes;
    ``Jdot_qdot`` the acceleration bias ``d/dt(J) qdot`` (6,), so that
    ``[pddot; omegadot] = J qddot + Jdot_qdot``.
    """

    def __init__(self, name: str, n: int):
        self.name = name
        self.p = np.zeros(3)
        self.R = np.eye(3)
        self.J = np.zeros((6, n))
        self.Jdot_qdot = np.zeros(6)


class RobotState:
    """Nominal-model terms at one ``(q, qdot)``: what a controller and a constraint may read.

    Arrays are overwritten by the next update (copy what must outlive the step). ``n`` joints,
    in the robot description's joint order:

    * ``t`` [s]; ``q`` measured joint positions [rad] (n,); ``qdot`` estimated velocities
      [rad/s] (n,);
    * ``M`` nominal joint-space inertia with the reflected rotor inertia [kg m^2] (n, n) and
      ``chol`` its lower Cholesky factor (``solve(rhs)`` is ``M^-1 rhs``);
    * ``h = Cbar qdot + Gbar`` [N m] (n,), split as ``Cqdot`` (Coriolis and centrifugal) and
      ``G`` (gravity, with the nominal payload);
    * ``F`` nominal friction and rotor damping ``Fbar`` [N m] (n,), opposing the motion;
    * ``frames``: the :class:`FrameState` of every frame the model was built with
      (``frame(name)``).
    """

    def __init__(self, n: int, frames: Sequence[str] = ()):
        self.n = n
        self.t = 0.0
        self.q = np.zeros(n)
        self.qdot = np.zeros(n)
        self.M = np.eye(n)
        self.h = np.zeros(n)
        self.G = np.zeros(n)
        self.F = np.zeros(n)
        self.chol = np.eye(n)
        self.frames = {name: FrameState(name, n) for name in frames}

    @property
    def Cqdot(self) -> np.ndarray:
        """``Cbar qdot`` [N m] (n,): ``h - G`` (a new array)."""
        return self.h - self.G

    def frame(self, name: str) -> FrameState:
        """The named frame's state; the model must have been built with it."""
        try:
            return self.frames[name]
        except KeyError:
            raise UnknownNameError(
                "frame on this state (build the NominalModel with frames=[...])",
                name,
                list(self.frames),
            ) from None

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """``M^-1 rhs`` by the Cholesky factor (rhs of shape (n,) or (n, k))."""
        x, info = lapack.dpotrs(self.chol, rhs, lower=1)
        if info != 0:
            raise ModelError(f"Cholesky solve failed (LAPACK info {info})")
        return x


class KinematicModel:
    """The frames of a robot without its dynamics: what the task-space constraints read.

    ``update(q, qdot, t)`` fills a :class:`RobotState`'s ``q``, ``qdot`` and ``frames`` (its
    ``M``, ``h``, ``F`` stay unset): for measuring a task on the true state and for inverse
    kinematics, at a fraction of the nominal model's cost. :class:`NominalModel` adds the
    dynamics.
    """

    def __init__(
        self,
        urdf: str,
        joint_names: Sequence[str],
        frames: Sequence[str] = (),
        armature: np.ndarray | None = None,
    ):
        self.joint_names = tuple(joint_names)
        self.n = len(self.joint_names)
        arm = np.zeros(self.n) if armature is None else armature
        self.pin_model = build_pinocchio(urdf, joint_names, arm)
        self.pin_data = self.pin_model.createData()
        self.idx = velocity_indices(self.pin_model, joint_names)
        self.identity_order = bool(np.array_equal(self.idx, np.arange(self.n)))
        self.frame_ids = resolve_frames(self.pin_model, frames)
        self.state = RobotState(self.n, tuple(self.frame_ids))
        self._q = np.zeros(self.pin_model.nq)
        self._v = np.zeros(self.pin_model.nv)

    def _load(self, q: np.ndarray, qdot: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Copy ``(q, qdot, t)`` into the state; Pinocchio's configuration and velocity."""
        s = self.state
        s.t = t
        s.q[:] = q
        s.qdot[:] = qdot
        if self.identity_order:
            return s.q, s.qdot
        self._q[self.idx] = q
        self._v[self.idx] = qdot
        return self._q, self._v

    def _update_frames(self, pq: np.ndarray, pv: np.ndarray) -> None:
        if self.frame_ids:
            update_frames(self.pin_model, self.pin_data, self.frame_ids, self.state, pq, pv,
                          self.idx, self.identity_order)  # fmt: skip

    def update(self, q: np.ndarray, qdot: np.ndarray, t: float = 0.0) -> RobotState:
        """The frames at ``(q, qdot)``, in the (shared) state."""
        self._update_frames(*self._load(q, qdot, t))
        return self.state

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """The gravity torque at rest at ``q`` [N m] (n,), in the joints' order."""
        pq, _ = self._load(q, np.zeros(self.n), 0.0)
        return pin.computeGeneralizedGravity(self.pin_model, self.pin_data, pq)[self.idx].copy()


class NominalModel(KinematicModel):
    """What the controller knows of the robot: Mbar, Cbar, Gbar (Pinocchio) and Fbar, and the
    frames its task needs."""

    def __init__(
        self,
        urdf: str,
        joint_names: Sequence[str],
        armature: np.ndarray,
        damping: np.ndarray,
        friction: FrictionModel,
        frames: Sequence[str] = (),
    ):
        super().__init__(urdf, joint_names, frames, armature)
        self.damping = np.asarray(damping, dtype=float)
        if friction.n != self.n:
            raise InvalidParameterError(f"friction model has {friction.n} joints, need {self.n}")
        self.friction = friction
        self._slope = np.zeros(self.n)
        self._lower = np.tril_indices(self.n, -1)

    def update(self, q: np.ndarray, qdot: np.ndarray, t: float = 0.0) -> RobotState:
        """Evaluate the nominal terms at ``(q, qdot)`` and return the (shared) state."""
        pq, pv = self._load(q, qdot, t)
        s = self.state
        model, data = self.pin_model, self.pin_data
        M = pin.crba(model, data, pq)
        h = pin.nonLinearEffects(model, data, pq, pv)
        G = pin.computeGeneralizedGravity(model, data, pq)
        if self.identity_order:
            s.M[:] = M
            s.h[:] = h
            s.G[:] = G
        else:
            s.M[:] = M[np.ix_(self.idx, self.idx)]
            s.h[:] = h[self.idx]
            s.G[:] = G[self.idx]
        if self.n > 1:
            s.M[self._lower] = s.M.T[self._lower]  # crba fills the upper triangle
        self.friction.evaluate(s.qdot, None, s.F, self._slope)
        s.F += self.damping * s.qdot
        chol, info = lapack.dpotrf(s.M, lower=1, clean=1)
        if info != 0:
            raise ModelError(f"nominal inertia matrix is not positive definite at q={s.q}")
        s.chol[:] = chol
        self._update_frames(pq, pv)
        return s


def compiled_args(model: NominalModel) -> tuple | None:
    """What the closed loop's fast path needs of ``model``: ``(Pinocchio's M and nle buffers,
    the arguments of :func:`friction_compiled` after ``qdot``)``, or ``None`` where the model
    has no compiled form (frames to compute, a joint order other than Pinocchio's, a friction
    model without a compiled form)."""
    friction = model.friction.compiled()
    if friction is None or not model.identity_order or model.frame_ids:
        return None
    kind, params, _ = friction
    data = model.pin_data
    # data.M and data.nle are views of Pinocchio's own buffers, rewritten by crba / nle
    return data.M, data.nle, (kind, params, model.damping, model._slope, model.state.F)


@numba.njit(cache=True)
def friction_compiled(qdot, kind, params, damping, slope, F):  # pragma: no cover - compiled
    """The nominal friction ``Fbar`` of :meth:`NominalModel.update`, compiled."""
    evaluate_compiled(kind, params, False, qdot, qdot, F, slope)
    for j in range(qdot.shape[0]):
        F[j] += damping[j] * qdot[j]


@numba.njit(cache=True)
def terms_compiled(M_upper, nle, M, h, chol):  # pragma: no cover - compiled
    """``M`` from the upper triangle Pinocchio's crba fills, ``h`` from its nle, and ``M``'s
    lower Cholesky factor; False where ``M`` is not positive definite (as
    :meth:`NominalModel.update` checks)."""
    n = M.shape[0]
    h[:] = nle
    for i in range(n):
        for j in range(i, n):
            M[i, j] = M_upper[i, j]
            M[j, i] = M_upper[i, j]
    for j in range(n):
        d = M[j, j]
        for p in range(j):
            d -= chol[j, p] * chol[j, p]
        if not d > 0.0:
            return False
        chol[j, j] = np.sqrt(d)
        for i in range(j + 1, n):
            x = M[i, j]
            for p in range(j):
                x -= chol[i, p] * chol[j, p]
            chol[i, j] = x / chol[j, j]
            chol[j, i] = 0.0
    return True


def resolve_frames(model: pin.Model, frames: Sequence[str]) -> dict[str, int]:
    """Pinocchio's id of each named frame (links, joints, fixed frames), in order, once each."""
    for name in frames:
        if not isinstance(name, str) or not model.existFrame(name):
            raise UnknownNameError("frame", str(name), [f.name for f in model.frames])
    return {name: model.getFrameId(name) for name in dict.fromkeys(frames)}


def update_frames(model, data, frame_ids, state, pq, pv, idx, identity_order) -> None:
    """Pose, world-aligned Jacobian and ``Jdot qdot`` of every frame in ``frame_ids`` into
    ``state.frames`` (Pinocchio's ``computeJointJacobiansTimeVariation`` then the frames)."""
    pin.computeJointJacobiansTimeVariation(model, data, pq, pv)
    pin.updateFramePlacements(model, data)
    for name, fid in frame_ids.items():
        f = state.frames[name]
        placement = data.oMf[fid]
        f.p[:] = placement.translation
        f.R[:] = placement.rotation
        J = pin.getFrameJacobian(model, data, fid, LWA)
        dJ = pin.getFrameJacobianTimeVariation(model, data, fid, LWA)
        if J.ndim == 1:  # one joint: the (6, 1) matrices come back as vectors
            J, dJ = J[:, None], dJ[:, None]
        np.matmul(dJ, pv, out=f.Jdot_qdot)
        f.J[:] = J if identity_order else J[:, idx]
