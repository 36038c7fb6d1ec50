"""Task-space constraints on the Panda: each row's terms against finite differences.

For every constraint: ``edot`` is the numerical rate of ``e``, and ``rho = A qdot - b`` changes
as ``A qddot - c`` along any motion (``db/dt = c + Adot qdot``), with the joints in the
robot's order and in a permuted one; the frames' poses, Jacobians and ``Jdot qdot`` are
checked against finite differences and against MuJoCo.
"""

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from cobot_uk.actuators import make_friction
from cobot_uk.constraints import (
    OrientationConstraint,
    PlaneConstraint,
    PositionConstraint,
    Posture,
    SphereConstraint,
    Stack,
)
from cobot_uk.constraints.joint_trajectory import JointTrajectoryConstraint
from cobot_uk.controllers import ControllerContext, make_controller
from cobot_uk.controllers.udwadia_kalaba import literal_constraint_force
from cobot_uk.dynamics import NominalModel
from cobot_uk.errors import InvalidParameterError, UnknownNameError
from cobot_uk.paths import AxisOscillation, CirclePath, FigureEightPath, FixedOrientation, LinePath
from cobot_uk.robots import load_robot
from cobot_uk.simulation.plant import build_mujoco
from cobot_uk.trajectories import SineTrajectory

H = 1e-6


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


def _model(robot, order=None):
    idx = range(robot.n) if order is None else order
    names = tuple(robot.joint_names[i] for i in idx)
    modules = [robot.modules[i] for i in idx]
    fr = make_friction("coulomb_viscous", [m.friction for m in modules])
    arm = np.array([m.reflected_inertia for m in modules])
    damp = np.array([m.reflected_damping for m in modules])
    return NominalModel(robot.urdf, names, arm, damp, fr, frames=[robot.ee_frame])


@pytest.fixture(scope="module")
def model(panda):
    return _model(panda)


def _constraints(robot, model):
    n, f = robot.n, robot.ee_frame
    p0 = model.update(robot.home, np.zeros(n)).frame(f).p.copy()
    R0 = model.state.frame(f).R.copy()
    return {
        "circle": PositionConstraint(f, CirclePath(p0, 0.1, "yz", 3.0, ramp_s=0.0), n, 7.0),
        "eight-xy": PositionConstraint(f, FigureEightPath(p0, 0.1, "xy", 4.0), n, [3, 4, 5]),
        "line-in-plane": PositionConstraint(
            f, LinePath(p0, 0.2, "xz", 2.0), n, 6.0, axes=np.eye(3)[:, [0, 2]]
        ),
        "orientation-held": OrientationConstraint(f, FixedOrientation(R0), n, 5.0),
        "orientation-tracked": OrientationConstraint(
            f, AxisOscillation(R0, [0.3, 1.0, -0.2], 0.6, 2.0, ramp_s=0.0), n, 4.0
        ),
        "plane": PlaneConstraint(f, [0.2, 0.1, 1.0], 0.4, n, 8.0),
        "sphere": SphereConstraint(f, p0 + np.array([0.3, 0.0, 0.1]), 0.25, n, 9.0),
    }


def _terms(model, c, q, qdot, t):
    """(A, e, edot, v, a_ref, b, c) as fresh arrays (the state's buffers are reused)."""
    state = model.update(q, qdot, t)
    tt = c.task_terms(state, t)
    ev = c.evaluate(state, t)
    return [np.array(x, copy=True) for x in (*tt, ev.b, ev.c)]


def _check_along_a_motion(model, c, q, qdot, qddot, t, name):
    A, _, edot, _, _, b, cc = _terms(model, c, q, qdot, t)

    def at(s):
        x = _terms(model, c, q + qdot * s + 0.5 * qddot * s * s, qdot + qddot * s, t + s)
        return x[1], x[0] @ (qdot + qddot * s) - x[5]  # e, rho

    (e_p, rho_p), (e_m, rho_m) = at(H), at(-H)
    np.testing.assert_allclose(edot, (e_p - e_m) / (2 * H), atol=1e-5, err_msg=name)
    np.testing.assert_allclose((rho_p - rho_m) / (2 * H), A @ qddot - cc, atol=2e-5, err_msg=name)
    return A, b


@pytest.mark.parametrize("order", [None, (3, 0, 6, 1, 5, 2, 4)])
def test_rates_and_second_order_terms_match_finite_differences(panda, model, rng, order):
    permuted = _model(panda, order)
    perm = np.arange(panda.n) if order is None else np.array(order)
    for name, c in _constraints(panda, model).items():
        for _ in range(3):
            q = panda.home[perm] + rng.uniform(-0.3, 0.3, panda.n)
            qdot, qddot = rng.normal(size=panda.n), rng.normal(size=panda.n)
            _check_along_a_motion(permuted, c, q, qdot, qddot, rng.uniform(0, 2), name)


def test_permuted_joints_permute_the_columns(panda, model, rng):
    order = np.array([3, 0, 6, 1, 5, 2, 4])
    permuted = _model(panda, order)
    q = panda.home + rng.uniform(-0.3, 0.3, panda.n)
    for c in _constraints(panda, model).values():
        A = _terms(model, c, q, np.zeros(panda.n), 0.5)[0]
        Ap = _terms(permuted, c, q[order], np.zeros(panda.n), 0.5)[0]
        np.testing.assert_allclose(Ap, A[:, order], atol=1e-12)


def test_frame_jacobian_and_bias_against_finite_differences(panda, model, rng):
    f = panda.ee_frame
    for _ in range(3):
        q, qdot = panda.home + rng.uniform(-0.5, 0.5, panda.n), rng.normal(size=panda.n)
        s = model.update(q, qdot).frame(f)
        J, bias, p = s.J.copy(), s.Jdot_qdot.copy(), s.p.copy()

        def pose(x, qdot=qdot):
            fs = model.update(x, qdot).frame(f)
            return fs.p.copy(), fs.R.copy(), fs.J @ qdot

        (pp, Rp, vp), (pm, Rm, vm) = pose(q + H * qdot), pose(q - H * qdot)
        np.testing.assert_allclose(J[:3] @ qdot, (pp - pm) / (2 * H), atol=1e-6)
        omega = pin.log3(Rp @ Rm.T) / (2 * H)  # world-frame angular velocity
        np.testing.assert_allclose(J[3:] @ qdot, omega, atol=1e-6)
        np.testing.assert_allclose(bias, (vp - vm) / (2 * H), atol=1e-5)
        np.testing.assert_allclose(model.update(q, qdot).frame(f).p, p)


def test_frame_pose_equals_mujocos_body_pose(panda, model, rng):
    mj = build_mujoco(panda.urdf, panda.joint_names, panda.reflected_inertia,
                      panda.reflected_damping, 1e-3, mesh_dir=panda.mesh_dirs[0])  # fmt: skip
    data = mujoco.MjData(mj)
    body = mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_BODY, panda.ee_frame)
    for _ in range(4):
        q = panda.home + rng.uniform(-0.5, 0.5, panda.n)
        for j, name in enumerate(panda.joint_names):
            jid = mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_JOINT, name)
            data.qpos[mj.jnt_qposadr[jid]] = q[j]
        mujoco.mj_kinematics(mj, data)
        fs = model.update(q, np.zeros(panda.n)).frame(panda.ee_frame)
        np.testing.assert_allclose(fs.p, data.xpos[body], atol=1e-12)
        np.testing.assert_allclose(fs.R, data.xmat[body].reshape(3, 3), atol=1e-12)


def test_orientation_error_decays_as_minus_kappa_e_on_the_manifold(panda, model, rng):
    """Pick qdot with A qdot = b (rho = 0): edot = -kappa e, also near |e| = pi, where the log
    map is about to wrap, and for a tracked target."""
    f, n = panda.ee_frame, panda.n
    R_home = model.update(panda.home, np.zeros(n)).frame(f).R.copy()
    kappa = 3.0
    for angle in (0.3, 2.0, 0.98 * np.pi):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        target = AxisOscillation(pin.exp3(-angle * axis) @ R_home, [0, 0, 1], 0.4, 2.0, 0.0)
        c = OrientationConstraint(f, target, n, kappa)
        state = model.update(panda.home, np.zeros(n), 0.7)
        A, b, _ = (np.array(x) for x in c.evaluate(state, 0.7))
        qdot = np.linalg.lstsq(A, b, rcond=None)[0]
        _, e, edot, _, _, b2, _ = _terms(model, c, panda.home, qdot, 0.7)
        assert np.linalg.norm(A @ qdot - b2) < 1e-9
        np.testing.assert_allclose(edot, -kappa * e, atol=1e-9)
        _check_along_a_motion(model, c, panda.home, qdot, rng.normal(size=n), 0.7, "near pi")
    assert np.linalg.norm(e) == pytest.approx(0.98 * np.pi, abs=0.3)
    with pytest.raises(InvalidParameterError, match="one number for the three rows"):
        OrientationConstraint(f, FixedOrientation(R_home), n, [1.0, 2.0, 3.0])


def test_a_body_frame_error_with_a_world_jacobian_is_caught(panda, model, rng):
    """The known bug: e = log3(R_d^T R) (body axes) paired with the world-aligned J_w. Its rate
    is not what the rows claim, which the finite-difference check sees."""

    class BodyFrameError(OrientationConstraint):
        def task_terms(self, state, t):
            tt = super().task_terms(state, t)
            f = state.frame(self.frame)
            self._e[:] = pin.log3(self.target.evaluate(t).R.T @ f.R)
            return tt

    R0 = model.update(panda.home, np.zeros(panda.n)).frame(panda.ee_frame).R.copy()
    R_d = pin.exp3(np.array([0.4, -0.3, 0.2])) @ R0
    bad = BodyFrameError(panda.ee_frame, FixedOrientation(R_d), panda.n)
    q, qdot = panda.home + 0.2, rng.normal(size=panda.n)
    with pytest.raises(AssertionError):
        _check_along_a_motion(model, bad, q, qdot, np.zeros(panda.n), 0.0, "body frame")


def test_zero_residual_on_the_reference_and_targets_are_copies(panda, model):
    f, n = panda.ee_frame, panda.n
    state = model.update(panda.home, np.zeros(n))
    R = state.frame(f).R
    held = FixedOrientation(R)  # taken from a state buffer: must be copied
    pos = PositionConstraint(f, LinePath(state.frame(f).p.copy(), 0.1, "xy", 2.0), n)
    stack = Stack(pos, OrientationConstraint(f, held, n))
    A, b, _ = stack.evaluate(state, 0.0)  # at rest on the start of the line, target pose
    np.testing.assert_allclose(stack.task_terms(state, 0.0).e, 0.0, atol=1e-12)
    np.testing.assert_allclose(A @ state.qdot - b, 0.0, atol=1e-12)
    model.update(panda.home + 0.3, np.zeros(n))  # overwrite the state's buffers
    np.testing.assert_allclose(held.evaluate(0.0).R, model.update(panda.home, np.zeros(n))
                               .frame(f).R, atol=1e-15)  # fmt: skip


def test_stacks_concatenate_rows_and_refuse_more_rows_than_joints(panda, model):
    cs = _constraints(panda, model)
    s = Stack(cs["circle"], cs["orientation-held"])
    assert (s.m, s.units) == (6, ("m",) * 3 + ("rad",) * 3)
    assert s.frames == (panda.ee_frame,)
    np.testing.assert_array_equal(s.kappa, [7.0] * 3 + [5.0] * 3)
    state = model.update(panda.home + 0.1, np.ones(panda.n))
    A = s.evaluate(state, 0.3).A
    np.testing.assert_allclose(A[:3], cs["circle"].evaluate(state, 0.3).A)
    with pytest.raises(InvalidParameterError, match="a stack of 8 constraint rows on 7 joints"):
        Stack(cs["circle"], cs["orientation-held"], cs["plane"], cs["sphere"])
    with pytest.raises(InvalidParameterError, match="act on 7 joints, got 3"):
        Stack(cs["circle"], PlaneConstraint("x", [0, 0, 1], 0.0, 3))
    joints = JointTrajectoryConstraint(SineTrajectory(np.zeros(7), 0.1, 2.0), 5.0)
    with pytest.raises(InvalidParameterError, match="holds task-space constraints"):
        Stack(cs["circle"], joints)


def test_unknown_frames_are_named(panda, model):
    with pytest.raises(UnknownNameError, match=r"unknown frame 'flange'; available: .*panda_hand"):
        NominalModel(panda.urdf, panda.joint_names, panda.reflected_inertia,
                     panda.reflected_damping, make_friction("viscous", [m.friction for m in
                     panda.modules]), frames=["flange"])  # fmt: skip
    with pytest.raises(UnknownNameError, match="frame on this state"):
        model.state.frame("panda_link3")


def _ctx(n):
    return ControllerContext(n, 1e-3, np.full(n, 80.0), np.ones(n))


def test_uk_force_satisfies_eq_40_with_a_pose_stack_on_the_panda(panda, model, rng):
    """A Mbar^-1 (p1 - h - Fbar) = c for the 6 end-effector rows; p1 equals eq. 22 written
    literally (matrix square root and pseudo-inverse)."""
    cs = _constraints(panda, model)
    stack = Stack(cs["circle"], cs["orientation-tracked"])
    uk = make_controller("uk-p1", _ctx(panda.n))
    for _ in range(5):
        state = model.update(panda.home + rng.uniform(-0.4, 0.4, 7), rng.normal(size=7), 0.4)
        A, _, c = stack.evaluate(state, 0.4)
        tau = uk.compute(state, 0.4, stack)
        np.testing.assert_allclose(A @ state.solve(tau - state.h - state.F), c, atol=1e-8)
        np.testing.assert_allclose(tau, literal_constraint_force(state, A, c), atol=1e-7)


def test_posture_acts_in_the_null_space_only(panda, model, rng):
    """With a posture, the rows' accelerations are unchanged (eq. 40 still holds) and the
    added torque is not zero: it only moves the self-motion."""
    cs = _constraints(panda, model)
    bare = Stack(cs["circle"], cs["orientation-held"])
    post = Stack(cs["circle"], cs["orientation-held"], posture=Posture(panda.home, 30.0, 8.0))
    uk = make_controller("uk-p1", _ctx(panda.n))
    state = model.update(panda.home + rng.uniform(-0.4, 0.4, 7), rng.normal(size=7), 0.2)
    A, _, c = bare.evaluate(state, 0.2)
    t_bare = uk.compute(state, 0.2, bare).copy()
    t_post = uk.compute(state, 0.2, post).copy()
    extra = t_post - t_bare
    assert np.linalg.norm(extra) > 1.0
    np.testing.assert_allclose(A @ state.solve(extra), 0.0, atol=1e-9)
    np.testing.assert_allclose(A @ state.solve(t_post - state.h - state.F), c, atol=1e-8)


def test_the_documented_example_constraint_works_as_written(panda, model, rng):
    """docs/task_space.md's HeightConstraint: the invariants hold and the UK law follows it."""
    import re
    from pathlib import Path

    from cobot_uk.constraints import TaskSpaceConstraint, TaskTerms
    from cobot_uk.scenario import build_simulation, scenario_from_mapping

    doc = (Path(__file__).resolve().parents[1] / "docs" / "task_space.md").read_text()
    code = re.search(r"```python\n(.*?)```", doc, re.S).group(1)
    ns = {"np": np, "TaskSpaceConstraint": TaskSpaceConstraint, "TaskTerms": TaskTerms}
    exec(code, ns)  # the documented example, run as written
    z0 = model.update(panda.home, np.zeros(7)).frame(panda.ee_frame).p[2]
    c = ns["HeightConstraint"](panda.ee_frame, z0 - 0.05, 7, kappa=10.0)
    q = panda.home + rng.uniform(-0.2, 0.2, 7)
    _check_along_a_motion(model, c, q, rng.normal(size=7), rng.normal(size=7), 0.3, "height")
    sc = scenario_from_mapping({"robot": {"name": "panda"}, "task": {"amplitude_deg": 0.0}})
    r = build_simulation(sc, "uk-arc", task=Stack(c, posture=Posture(panda.home))).run(1.5)
    assert abs(r.task.error[0, 0]) > 0.04 and np.abs(r.task.error[-500:, 0]).max() < 0.005
