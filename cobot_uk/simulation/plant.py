"""The plant: MuJoCo runs the true mechanics of the arm and its joint modules.

The truth differs from the controller's nominal model by what the scenario sets: payload,
link mass and inertia deviations (in the URDF text), rotor inertia, friction (Stribeck, eqs.
9-10) and an external disturbance. Reflected rotor inertia ``N^2 J`` is MuJoCo's joint armature;
rotor damping ``N^2 B`` its joint damping.

Friction is integrated linearly-implicitly: at speed ``v0`` the torque ``T_f(v0)`` and its slope
``d = max(dT_f/dv, 0)`` are split into an explicit part ``-(T_f(v0) - d v0)`` (applied as a
generalised force) and a damping ``d`` that MuJoCo's ``implicitfast`` integrator treats
implicitly, so the friction applied over the step is ``-T_f(v0) - d (v1 - v0)``. This keeps the
steep Coulomb/Stribeck law stable at the 1 ms step without a tiny time step. The
acceleration-dependent reversal term of eq. 10 uses the previous step's acceleration.
"""

from __future__ import annotations

from collections.abc import Sequence

import numba
import numpy as np

from cobot_uk import validation as v
from cobot_uk._mujoco import mujoco
from cobot_uk.actuators.friction import FrictionModel, evaluate_compiled
from cobot_uk.errors import InvalidParameterError, ModelError
from cobot_uk.robots import urdf as urdf_tools
from cobot_uk.simulation.disturbance import Disturbance


def build_mujoco(
    urdf: str,
    joint_names: Sequence[str],
    armature: np.ndarray,
    damping: np.ndarray,
    timestep: float,
    mesh_dir: str | None = None,
) -> mujoco.MjModel:
    """MuJoCo model of ``urdf``: armature and damping per joint, implicitfast, no contacts.

    Its collision meshes must be STL or OBJ: a COLLADA one is refused, saying how to convert it.
    """
    urdf_tools.check_mujoco_meshes(urdf)
    text = urdf_tools.ensure_mujoco_compiler(urdf)
    try:
        spec = mujoco.MjSpec.from_string(text)
        if mesh_dir is not None:
            spec.meshdir = mesh_dir
        spec.option.timestep = timestep
        spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
        spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
        joints = {j.name: j for j in spec.joints}
        for name, arm, damp in zip(joint_names, armature, damping, strict=True):
            if name not in joints:
                raise ModelError(f"joint {name!r} is not in the MuJoCo model")
            joints[name].armature = float(arm)
            joints[name].damping = [float(damp), 0.0, 0.0]
        return spec.compile()
    except ModelError:
        raise
    except Exception as exc:
        raise ModelError(f"MuJoCo could not build the URDF: {exc}") from exc


def joint_addresses(model: mujoco.MjModel, joint_names: Sequence[str]) -> tuple[np.ndarray, ...]:
    """``(qpos addresses, dof addresses)`` of the named 1-DoF joints."""
    qadr, dadr = [], []
    for name in joint_names:
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if jid < 0:
            raise ModelError(f"joint {name!r} is not in the MuJoCo model")
        if int(model.jnt_type[jid]) not in (
            int(mujoco.mjtJoint.mjJNT_HINGE),
            int(mujoco.mjtJoint.mjJNT_SLIDE),
        ):
            raise ModelError(f"joint {name!r} must be a hinge or slide joint")
        qadr.append(model.jnt_qposadr[jid])
        dadr.append(model.jnt_dofadr[jid])
    if model.nv != len(joint_names):
        raise ModelError(f"MuJoCo model has {model.nv} DoF but {len(joint_names)} joints named")
    return np.array(qadr), np.array(dadr)


def _as_slice(idx: np.ndarray) -> slice | np.ndarray:
    """``idx`` as a slice where it is a contiguous increasing range, else unchanged."""
    if len(idx) and np.array_equal(idx, np.arange(idx[0], idx[0] + len(idx))):
        return slice(int(idx[0]), int(idx[0]) + len(idx))
    return idx


class MujocoPlant:
    """True mechanics of ``n`` joints, stepped once per control period (or several substeps)."""

    def __init__(
        self,
        model: mujoco.MjModel,
        joint_names: Sequence[str],
        friction: FrictionModel,
        disturbance: Disturbance | None = None,
        substeps: int = 1,
    ):
        self.model = model
        self.data = mujoco.MjData(model)
        self.joint_names = tuple(joint_names)
        self.n = len(self.joint_names)
        self.qadr, self.dadr = joint_addresses(model, joint_names)
        # contiguous addresses become slices: cheaper than fancy indexing on the hot path
        self._qidx = _as_slice(self.qadr)
        self._didx = _as_slice(self.dadr)
        if friction.n != self.n:
            raise InvalidParameterError(f"friction model has {friction.n} joints, need {self.n}")
        self.friction = friction
        self.disturbance = disturbance or Disturbance()
        if self.disturbance.random_phase:
            raise InvalidParameterError(
                "disturbance.phase_deg is 'random': the scenario draws it from its seed before "
                "a plant is built; give the plant a number"
            )
        self._dist_amp = self.disturbance.amplitudes(self.n)
        self.substeps = v.positive_int("plant substeps", substeps)
        self.base_damping = model.dof_damping[self.dadr].copy()
        self.qddot = np.zeros(self.n)
        self._f = np.zeros(self.n)
        self._slope = np.zeros(self.n)
        self._v0 = np.zeros(self.n)
        self.friction_torque = np.zeros(self.n)
        self.disturbance_torque = np.zeros(self.n)
        self._q = np.zeros(self.n)
        self._qdot = np.zeros(self.n)

    @property
    def timestep(self) -> float:
        return float(self.model.opt.timestep)

    @property
    def time(self) -> float:
        return float(self.data.time)

    def reset(self, q0: np.ndarray, qdot0: np.ndarray | None = None) -> None:
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[self.qadr] = q0
        self.data.qvel[self.dadr] = 0.0 if qdot0 is None else qdot0
        self.model.dof_damping[self.dadr] = self.base_damping
        mujoco.mj_forward(self.model, self.data)
        self.qddot[:] = 0.0

    @property
    def q(self) -> np.ndarray:
        """Joint positions [rad] (a buffer overwritten by the next read)."""
        self._q[:] = self.data.qpos[self._qidx]
        return self._q

    @property
    def qdot(self) -> np.ndarray:
        """Joint velocities [rad/s] (a buffer overwritten by the next read)."""
        self._qdot[:] = self.data.qvel[self._didx]
        return self._qdot

    def step(self, tau: np.ndarray) -> None:
        """Advance by ``substeps`` MuJoCo steps with joint torque ``tau`` [N m] held."""
        m, d, idx = self.model, self.data, self._didx
        f, slope, v0 = self._f, self._slope, self._v0
        has_disturbance = self.disturbance.kind != "none"
        for _ in range(self.substeps):
            v0[:] = d.qvel[idx]
            self.friction.evaluate(v0, self.qddot, f, slope)
            np.maximum(slope, 0.0, out=slope)
            m.dof_damping[idx] = self.base_damping + slope
            if has_disturbance:
                self.disturbance_torque[:] = self._dist_amp * self.disturbance.scale(d.time)
                d.qfrc_applied[idx] = tau + self.disturbance_torque - (f - slope * v0)
            else:
                d.qfrc_applied[idx] = tau - (f - slope * v0)
            mujoco.mj_step(m, d)
            v1 = d.qvel[idx]
            self.friction_torque[:] = f + slope * (v1 - v0)
            self.qddot[:] = (v1 - v0) / m.opt.timestep

    def compiled_args(self) -> tuple | None:
        """The arguments of :func:`before_step_compiled` after ``tau``, or ``None`` where the
        plant has no compiled form (a friction model without one, or several substeps)."""
        friction = self.friction.compiled()
        if friction is None or self.substeps != 1:
            return None
        kind, params, reversal = friction
        d = self.data
        return (d.qvel, d.qfrc_applied, self.model.dof_damping, self.dadr, self.base_damping,
                kind, params, reversal, self.qddot, self._f, self._slope, self._v0,
                self._dist_amp, self.disturbance_torque)  # fmt: skip

    def after_step_args(self) -> tuple:
        """The arguments of :func:`after_step_compiled`."""
        return (self.data.qvel, self.dadr, self._f, self._slope, self._v0, self.model.opt.timestep,
                self.friction_torque, self.qddot)  # fmt: skip

    def disturbance_profile(self, steps: int) -> tuple[bool, np.ndarray]:
        """``(any disturbance, its time profile at the start of each of ``steps`` steps)``, at
        the times MuJoCo's clock reads (its timestep added once per step from 0)."""
        out = np.zeros(steps)
        if self.disturbance.kind == "none":
            return False, out
        t, h = 0.0, self.model.opt.timestep
        for k in range(steps):
            out[k] = self.disturbance.scale(t)
            t += h
        return True, out

    def inertia(self) -> np.ndarray:
        """True joint-space inertia (with armature) at the present state, (n, n)."""
        full = np.zeros((self.model.nv, self.model.nv))
        mujoco.mj_fullM(self.model, self.data, full)
        return full[np.ix_(self.dadr, self.dadr)]


@numba.njit(cache=True)
def before_step_compiled(
    tau,
    has_disturbance,
    scale,
    qvel,
    qfrc,
    damping,
    dadr,
    base_damping,
    kind,
    params,
    reversal,
    qddot,
    f,
    slope,
    v0,
    dist_amp,
    dist_torque,
):  # pragma: no cover - compiled
    """The part of :meth:`MujocoPlant.step` before ``mj_step`` (one substep), compiled: the
    friction's explicit part and slope at the present speed, into MuJoCo's applied force and
    joint damping."""
    n = tau.shape[0]
    for j in range(n):
        v0[j] = qvel[dadr[j]]
    evaluate_compiled(kind, params, reversal, v0, qddot, f, slope)
    for j in range(n):
        if slope[j] < 0.0:
            slope[j] = 0.0
        damping[dadr[j]] = base_damping[j] + slope[j]
        if has_disturbance:
            dist_torque[j] = dist_amp[j] * scale
            qfrc[dadr[j]] = tau[j] + dist_torque[j] - (f[j] - slope[j] * v0[j])
        else:
            qfrc[dadr[j]] = tau[j] - (f[j] - slope[j] * v0[j])


@numba.njit(cache=True)
def after_step_compiled(
    qvel, dadr, f, slope, v0, timestep, friction_torque, qddot
):  # pragma: no cover - compiled
    """The part of :meth:`MujocoPlant.step` after ``mj_step``: the friction applied over the
    step and the acceleration."""
    for j in range(f.shape[0]):
        v1 = qvel[dadr[j]]
        friction_torque[j] = f[j] + slope[j] * (v1 - v0[j])
        qddot[j] = (v1 - v0[j]) / timestep
