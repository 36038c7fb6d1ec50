import numpy as np
import pytest

from cobot_uk.constraints import (
    Constraint,
    ConstraintTerms,
    JointTrajectoryConstraint,
    OrientationConstraint,
    PositionConstraint,
    SphereConstraint,
)
from cobot_uk.dynamics.model import KinematicModel, RobotState
from cobot_uk.errors import InvalidParameterError
from cobot_uk.paths import AxisOscillation, CirclePath
from cobot_uk.trajectories import MinimumJerkTrajectory, SineTrajectory, StepTrajectory
from tests.conftest import three_link_urdf


def _state(q, qd):
    s = RobotState(len(q))
    s.q[:] = q
    s.qdot[:] = qd
    return s


def test_joint_tracking_terms():
    traj = SineTrajectory([0.1, -0.2], [0.5, 0.3], [2.0, 3.0])
    con = JointTrajectoryConstraint(traj, 5.0)
    t = 0.7
    ref = traj.evaluate(t)
    q_d, qd_d, qdd_d = ref.q.copy(), ref.qdot.copy(), ref.qddot.copy()
    q, qd = np.array([0.3, 0.0]), np.array([-0.1, 0.4])
    A, b, c = con.evaluate(_state(q, qd), t)
    np.testing.assert_array_equal(A, np.eye(2))
    np.testing.assert_allclose(b, qd_d - 5.0 * (q - q_d))
    np.testing.assert_allclose(c, qdd_d - 5.0 * (qd - qd_d))
    # rho = 0 exactly on the reference
    assert np.allclose(con.residual(_state(q_d, qd_d), t), 0.0)


H = 1e-6  # central-difference step [s]


def _along(q0, qdot0, qddot0, s):
    """The motion ``q(s) = q0 + qdot0 s + qddot0 s^2 / 2`` and its rate at ``s``."""
    return q0 + qdot0 * s + 0.5 * qddot0 * s * s, qdot0 + qddot0 * s


def _terms(con, update, q, qdot, t):
    """``(A, b, c)`` as fresh arrays (constraints and models reuse their buffers)."""
    return [np.array(x, dtype=float, copy=True) for x in con.evaluate(update(q, qdot, t), t)]


def _rho_rate(con, update, q0, qdot0, qddot0, t):
    """``(d rho / dt by central differences, A qddot - c)`` at ``t`` along the motion, with
    ``rho = A qdot - b``: the two agree for every servo constraint, whatever ``A(q, t)``."""

    def rho(s):
        q, qd = _along(q0, qdot0, qddot0, s)
        A, b, _ = _terms(con, update, q, qd, t + s)
        return A @ qd - b

    A, _, c = _terms(con, update, q0, qdot0, t)
    return (rho(H) - rho(-H)) / (2 * H), A @ qddot0 - c


def _check_rho_rate(con, update, q0, qdot0, qddot0, t):
    rate, expected = _rho_rate(con, update, q0, qdot0, qddot0, t)
    np.testing.assert_allclose(rate, expected, rtol=1e-6, atol=1e-6)


def _joint_update(q, qdot, t):
    return _state(q, qdot)


@pytest.fixture(scope="module")
def three_link():
    """Frames of the inline 3-link arm (tests/conftest.py): A = J depends on q."""
    return KinematicModel(three_link_urdf(), ("j1", "j2", "j3"), frames=["l3"])


def _general_constraints(model):
    """Constraints whose A varies with the posture (m = 3, 3, 1 rows on the 3 joints)."""
    q = np.array([0.3, -0.4, 0.8])
    p0 = model.update(q, np.zeros(3)).frame("l3").p.copy()
    R0 = model.state.frame("l3").R.copy()
    return {
        "circle": PositionConstraint("l3", CirclePath(p0, 0.05, "xz", 2.0, ramp_s=0.0), 3, 6.0),
        "orientation": OrientationConstraint(
            "l3", AxisOscillation(R0, [0.2, 1.0, 0.1], 0.4, 1.5, ramp_s=0.0), 3, 4.0
        ),
        "sphere": SphereConstraint("l3", p0 + np.array([0.1, 0.0, 0.05]), 0.2, 3, 9.0),
    }


def test_rho_changes_as_A_qddot_minus_c_for_joint_tracking(rng):
    """``d/dt (A qdot - b) = A qddot - c`` along any motion (A = I here)."""
    traj = SineTrajectory([0.1, -0.2, 0.3], [0.5, 0.3, 0.8], [2.0, 3.0, 1.5])
    con = JointTrajectoryConstraint(traj, [3.0, 5.0, 7.0])
    for _ in range(5):
        q0, qdot0, qddot0 = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
        _check_rho_rate(con, _joint_update, q0, qdot0, qddot0, rng.uniform(0.0, 3.0))


@pytest.mark.parametrize("name", ["circle", "orientation", "sphere"])
def test_rho_changes_as_A_qddot_minus_c_for_a_posture_dependent_A(three_link, rng, name):
    """The same identity where ``A(q)`` is a Jacobian: there ``c`` is not ``db/dt`` but
    ``db/dt - Adot qdot`` (the old check ``c = db/dt`` holds only for a constant A)."""
    con = _general_constraints(three_link)[name]
    for _ in range(3):
        q0 = np.array([0.3, -0.4, 0.8]) + rng.uniform(-0.3, 0.3, 3)
        qdot0, qddot0, t = rng.normal(size=3), rng.normal(size=3), rng.uniform(0.0, 2.0)
        _check_rho_rate(con, three_link.update, q0, qdot0, qddot0, t)
        # db/dt = c + Adot qdot, Adot from the same differences along the motion
        plus = _terms(con, three_link.update, *_along(q0, qdot0, qddot0, H), t + H)
        minus = _terms(con, three_link.update, *_along(q0, qdot0, qddot0, -H), t - H)
        c = _terms(con, three_link.update, q0, qdot0, t)[2]
        Adot_qdot = (plus[0] - minus[0]) / (2 * H) @ qdot0
        np.testing.assert_allclose((plus[1] - minus[1]) / (2 * H), c + Adot_qdot, atol=1e-5)
        assert np.linalg.norm(Adot_qdot) > 1e-3  # so c = db/dt would be wrong here


class _WrongC(Constraint):
    """``con`` with ``c`` replaced by ``wrong(c, state, t)``: the check must catch it."""

    def __init__(self, con, wrong):
        self.con, self.wrong = con, wrong
        self.m, self.n = con.m, con.n

    def evaluate(self, state, t):
        A, b, c = self.con.evaluate(state, t)
        return ConstraintTerms(A, b, self.wrong(np.array(c, copy=True), state, t))


def test_the_rho_rate_check_fails_for_a_wrong_c(three_link, rng):
    traj = SineTrajectory([0.1, -0.2, 0.3], [0.5, 0.3, 0.8], [2.0, 3.0, 1.5])
    joint = JointTrajectoryConstraint(traj, 5.0)
    q0, qdot0, qddot0 = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
    wrong = {  # c without the kappa term, with its sign flipped, shifted by 1e-3
        "no kappa term": lambda c, s, t: traj.evaluate(t).qddot.copy(),
        "flipped kappa term": lambda c, s, t: 2 * traj.evaluate(t).qddot - c,
        "offset": lambda c, s, t: c + 1e-3,
    }
    for name, f in wrong.items():
        with pytest.raises(AssertionError):
            _check_rho_rate(_WrongC(joint, f), _joint_update, q0, qdot0, qddot0, 0.4)
        rate, expected = _rho_rate(_WrongC(joint, f), _joint_update, q0, qdot0, qddot0, 0.4)
        assert np.abs(rate - expected).max() > 1e-4, name
    # a Jacobian constraint's c taken as db/dt (the identity for A = I only) fails too
    con = _general_constraints(three_link)["circle"]
    q0 = np.array([0.3, -0.4, 0.8])

    def as_db_dt(c, state, t):
        return c + state.frame("l3").Jdot_qdot[:3]  # db/dt = c + Adot qdot

    with pytest.raises(AssertionError):
        _check_rho_rate(_WrongC(con, as_db_dt), three_link.update, q0, qdot0, qddot0, 0.4)


def test_trajectory_derivatives_are_consistent():
    for traj in (
        SineTrajectory([0.2], [0.7], [1.5]),
        MinimumJerkTrajectory([0.0, 1.0], [1.0, -0.5], 2.0, t0=0.5),
    ):
        for t in (0.6, 1.1, 2.0):
            h = 1e-6
            p, m = traj.evaluate(t + h).q.copy(), traj.evaluate(t - h).q.copy()
            v = traj.evaluate(t).qdot.copy()
            np.testing.assert_allclose((p - m) / (2 * h), v, rtol=1e-5, atol=1e-8)
            vp, vm = traj.evaluate(t + h).qdot.copy(), traj.evaluate(t - h).qdot.copy()
            np.testing.assert_allclose(
                (vp - vm) / (2 * h), traj.evaluate(t).qddot, rtol=1e-4, atol=1e-6
            )


def test_minimum_jerk_rests_at_both_ends():
    traj = MinimumJerkTrajectory([0.0], [1.0], 2.0)
    for t, q in ((0.0, 0.0), (2.0, 1.0), (5.0, 1.0)):
        p = traj.evaluate(t)
        assert p.q[0] == pytest.approx(q) and p.qdot[0] == 0.0 and abs(p.qddot[0]) < 1e-12


def test_step_reference():
    traj = StepTrajectory([0.0], [np.pi / 3])
    assert traj.evaluate(0.0).q[0] == pytest.approx(np.pi / 3)


def test_kappa_must_be_positive():
    with pytest.raises(InvalidParameterError, match="kappa must be > 0"):
        JointTrajectoryConstraint(SineTrajectory([0.0], [1.0], [1.0]), 0.0)
