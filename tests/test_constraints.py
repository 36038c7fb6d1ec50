import numpy as np
import pytest

from cobot_uk.constraints import JointTrajectoryConstraint
from cobot_uk.dynamics.model import RobotState
from cobot_uk.errors import InvalidParameterError
from cobot_uk.trajectories import MinimumJerkTrajectory, SineTrajectory, StepTrajectory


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


def test_c_is_the_time_derivative_of_b_along_a_motion():
    traj = SineTrajectory([0.0], [1.0], [2.0])
    con = JointTrajectoryConstraint(traj, 3.0)

    def motion(t):  # an arbitrary smooth joint motion
        return np.array([0.4 * np.cos(1.3 * t)]), np.array([-0.52 * np.sin(1.3 * t)])

    t, h = 0.9, 1e-6
    b = lambda tt: con.evaluate(_state(*motion(tt)), tt).b.copy()  # noqa: E731
    dbdt = (b(t + h) - b(t - h)) / (2 * h)
    c = con.evaluate(_state(*motion(t)), t).c
    np.testing.assert_allclose(c, dbdt, rtol=1e-6)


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
