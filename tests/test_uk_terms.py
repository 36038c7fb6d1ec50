"""Each term of the UK control law against a hand computation: p1, p2, p3 (both branches of
gamma, eq. 32), the bounding function Pitilde, iota0, P, and the leakage law eq. 36 integrated
by hand over several steps."""

import math

import numpy as np
import pytest

from cobot_uk.constraints import JointTrajectoryConstraint
from cobot_uk.controllers import ControllerContext, make_controller
from cobot_uk.errors import SingularityWarning
from cobot_uk.trajectories import SineTrajectory
from tests.conftest import FixedConstraint

NAMES = ("j1", "j2", "j3")
KAPPA = np.array([6.0, 4.0, 9.0])
IOTA0 = [0.3, 0.2, 0.1]  # distinct, so no component can stand in for another


@pytest.fixture(scope="module")
def task():
    traj = SineTrajectory(np.zeros(3), [0.5, 0.4, 0.3], [2.0, 2.5, 3.0])
    return JointTrajectoryConstraint(traj, KAPPA)


def _ctx(dt=1e-3):
    return ControllerContext(3, dt, np.full(3, 50.0), np.ones(3))


def _uk(name, dt=1e-3, **gains):
    return make_controller(name, _ctx(dt), gains)


def _state(arm, rng, speed=1.0):
    return arm.update(rng.uniform(-1.5, 1.5, 3), speed * rng.uniform(-1.5, 1.5, 3))


def _hand(state, task, t):
    """(rho, c) of the joint-tracking constraint, from the reference by hand."""
    ref = task.trajectory.evaluate(t)
    rho = (state.qdot - ref.qdot) + KAPPA * (state.q - ref.q)
    c = ref.qddot - KAPPA * (state.qdot - ref.qdot)
    return rho, c


def _pitilde(state, order=2):
    s = np.linalg.norm(state.qdot)
    return np.array([s**k for k in range(order + 1)])


def test_p1_is_the_nominal_force_for_c(arm, task, rng):
    """uk-p1: ``Mbar c + Cbar qdot + Gbar + Fbar`` (eq. 22/28 with A = I); p2, p3 absent."""
    ctrl = _uk("uk-p1", eta=50.0, iota0=5.0)
    for k in range(5):
        state = _state(arm, rng)
        _, c = _hand(state, task, 0.1 * k)
        expected = state.M @ c + state.h + state.F
        np.testing.assert_allclose(ctrl.compute(state, 0.1 * k, task), expected, rtol=1e-12)
    assert np.abs(state.F).min() > 0  # the nominal friction is part of it


@pytest.mark.parametrize(("eta", "P"), [(7.0, 1.0), (7.0, 0.25), (20.0, 3.0)])
def test_p2_is_minus_eta_mbar_rho_over_p(arm, task, rng, eta, P):
    """Eq. 29 with A = I: ``p2 = -eta Mbar P^-1 rho``; uk-p1p2 has no p3 (a large iota0 would
    show it)."""
    p1p2 = _uk("uk-p1p2", eta=eta, P=P, iota0=5.0)
    p1 = _uk("uk-p1")
    for k in range(4):
        state = _state(arm, rng)
        rho, _ = _hand(state, task, 0.2 * k)
        p2 = p1p2.compute(state, 0.2 * k, task).copy() - p1.compute(state, 0.2 * k, task)
        np.testing.assert_allclose(p2, -eta / P * state.M @ rho, rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize("P", [1.0, 0.4])
@pytest.mark.parametrize("branch", ["outside", "inside"])
def test_p3_both_branches_of_gamma(arm, task, rng, branch, P):
    """``p3 = -Mbar P^-1 rho gamma Pi^2``, ``Pi = iota . [1, ||qdot||, ||qdot||^2]``,
    ``gamma = 1 / (||rho|| Pi)`` outside the boundary ``epsilon``, ``1 / epsilon`` inside."""
    for k in range(4):
        state = _state(arm, rng, speed=1.3)
        rho, _ = _hand(state, task, 0.3 * k)
        Pi = np.dot(IOTA0, _pitilde(state))
        phi = np.linalg.norm(rho) * Pi
        eps = 1e-9 if branch == "outside" else 3.0 * phi  # inside: gamma = 1 / (3 phi)
        arc = _uk("uk-arc", eta=0.0, P=P, epsilon=eps, iota0=IOTA0)
        p1 = _uk("uk-p1")
        assert (phi > eps) == (branch == "outside")
        gamma = 1.0 / phi if branch == "outside" else 1.0 / eps
        p3 = arc.compute(state, 0.3 * k, task).copy() - p1.compute(state, 0.3 * k, task)
        expected = -(1.0 / P) * state.M @ rho * gamma * Pi**2
        np.testing.assert_allclose(p3, expected, rtol=1e-9)
        if branch == "outside":  # the robust push has magnitude Pi along Mbar rho / ||rho||
            np.testing.assert_allclose(
                p3, -(Pi / P) * state.M @ (rho / np.linalg.norm(rho)), rtol=1e-10
            )


def test_p2_and_p3_on_the_general_path(arm, rng):
    """Non-identity A: ``-(eta + gamma Pi^2) Mbar A^T (A A^T)^-1 P^-1 rho``."""
    eta, P, eps = 3.0, 0.5, 1e-9
    for m in (1, 2):
        A, b, c = rng.normal(size=(m, 3)), rng.normal(size=m), rng.normal(size=m)
        con = FixedConstraint(A, b, c)
        state = _state(arm, rng)
        arc = _uk("uk-arc", eta=eta, P=P, epsilon=eps, iota0=IOTA0)
        p1 = _uk("uk-p1")
        rho = A @ state.qdot - b
        Pi = np.dot(IOTA0, _pitilde(state))
        gamma = 1.0 / (np.linalg.norm(rho) * Pi)
        direction = state.M @ A.T @ np.linalg.solve(A @ A.T, rho / P)
        got = arc.compute(state, 0.0, con).copy() - p1.compute(state, 0.0, con)
        np.testing.assert_allclose(got, -(eta + gamma * Pi**2) * direction, rtol=1e-9)


@pytest.mark.parametrize("order", [0, 1, 2, 3])
def test_bounding_function_is_powers_of_the_speed(arm, rng, order):
    ctrl = _uk("uk-arc", bound_order=order, iota0=0.1)
    assert ctrl.n_bound == order + 1 and ctrl.iota.shape == (order + 1,)
    for _ in range(3):
        state = _state(arm, rng, speed=1.7)
        np.testing.assert_allclose(ctrl.bounding_function(state), _pitilde(state, order))
    state = arm.update(np.zeros(3), np.array([3.0, 0.0, -4.0]))  # ||qdot|| = 5
    np.testing.assert_allclose(ctrl.bounding_function(state), [5.0**k for k in range(order + 1)])
    assert ctrl.diagnostic_sizes(FixedConstraint(np.eye(2, 3), [0, 0], [0, 0]))["iota"] == order + 1


def test_leakage_law_against_a_hand_integration(arm, task, rng):
    """Eq. 36, ``d iota/dt = eta1 Pitilde ||rho|| - eta2 iota``, over 12 steps of varying state:
    the controller's iota equals the exact solution with the forcing held over each period,
    and p3 at each step uses the iota of that step (before its update)."""
    eta1, eta2, dt, eps = 3.0, 0.7, 0.02, 1e-9
    ctrl = _uk("uk-arc", dt=dt, eta=0.0, eta1=eta1, eta2=eta2, epsilon=eps, iota0=IOTA0)
    p1 = _uk("uk-p1", dt=dt)
    iota = np.array(IOTA0)
    decay = math.exp(-eta2 * dt)
    for k in range(12):
        t = k * dt
        state = _state(arm, rng)
        rho, _ = _hand(state, task, t)
        pit = _pitilde(state)
        Pi = iota @ pit
        p3 = ctrl.compute(state, t, task).copy() - p1.compute(state, t, task)
        np.testing.assert_allclose(p3, -state.M @ rho * Pi / np.linalg.norm(rho), rtol=1e-10)
        iota = decay * iota + (eta1 / eta2) * np.linalg.norm(rho) * (1.0 - decay) * pit
        np.testing.assert_allclose(ctrl.iota, iota, rtol=1e-12)
    # the same 12 periods integrated with a fine Euler scheme of eq. 36 itself
    ctrl.reset()
    np.testing.assert_array_equal(ctrl.iota, IOTA0)
    euler = np.array(IOTA0)
    for k in range(12):
        state = _state(arm, rng)
        rho, _ = _hand(state, task, k * dt)
        pit = _pitilde(state)
        ctrl.compute(state, k * dt, task)
        for _ in range(2000):
            euler += (dt / 2000) * (eta1 * pit * np.linalg.norm(rho) - eta2 * euler)
    np.testing.assert_allclose(ctrl.iota, euler, rtol=1e-4)


@pytest.mark.parametrize(("eta1", "eta2"), [(10.0, 0.1), (2.0, 5.0)])
def test_leakage_settles_at_eta1_over_eta2(arm, eta1, eta2):
    """Constant rho and speed: iota -> (eta1 / eta2) ||rho|| Pitilde, from any iota0."""
    con = FixedConstraint(np.eye(3), [0.3, -0.4, 0.0], np.zeros(3))  # rho = qdot - b
    ctrl = _uk("uk-arc", dt=0.01, eta1=eta1, eta2=eta2, iota0=IOTA0)
    state = arm.update(np.zeros(3), np.array([0.5, 0.0, 0.0]))
    rho = np.linalg.norm(state.qdot - con.b)
    for _ in range(round(12.0 / eta2 / 0.01)):
        ctrl.compute(state, 0.0, con)
    np.testing.assert_allclose(ctrl.iota, eta1 / eta2 * rho * np.array([1, 0.5, 0.25]), rtol=1e-4)


def test_iota0_is_the_initial_bound_and_the_reset_state(arm, task, rng):
    ctrl = _uk("uk-arc", iota0=IOTA0)
    np.testing.assert_array_equal(ctrl.iota, IOTA0)
    np.testing.assert_array_equal(_uk("uk-arc", iota0=0.4).iota, [0.4, 0.4, 0.4])
    for k in range(3):
        ctrl.compute(_state(arm, rng), 0.1 * k, task)
    assert np.all(ctrl.iota != IOTA0)
    ctrl.reset()
    np.testing.assert_array_equal(ctrl.iota, IOTA0)
    # a larger iota0 gives a proportionally larger first p3 (outside the layer)
    state = _state(arm, rng)
    small = _uk("uk-arc", eta=0.0, epsilon=1e-9, iota0=IOTA0).compute(state, 0.0, task).copy()
    big = _uk("uk-arc", eta=0.0, epsilon=1e-9, iota0=[2 * x for x in IOTA0])
    base = _uk("uk-p1").compute(state, 0.0, task).copy()
    np.testing.assert_allclose(big.compute(state, 0.0, task) - base, 2 * (small - base))


def test_diagnostics_are_rho_and_iota(arm, task, rng):
    ctrl = _uk("uk-arc", iota0=IOTA0)
    state = _state(arm, rng)
    ctrl.compute(state, 0.1, task)
    rho, _ = _hand(state, task, 0.1)
    d = ctrl.diagnostics()
    np.testing.assert_allclose(d["rho"], rho, rtol=1e-12)
    np.testing.assert_array_equal(d["iota"], ctrl.iota)
    assert ctrl.diagnostic_sizes(task)["rho"] == 3


def test_gain_defaults_and_bound_order_range():
    from cobot_uk.controllers.udwadia_kalaba import UdwadiaKalabaController, UKBLGains, UKGains
    from cobot_uk.errors import InvalidParameterError, ScenarioError

    g = UKGains()
    assert (g.eta, g.P, g.epsilon, g.eta1, g.eta2, g.iota0, g.bound_order) == (
        20.0, 1.0, 0.05, 10.0, 0.1, 0.1, 2
    )  # fmt: skip
    assert UKBLGains().slope == 100.0
    assert UdwadiaKalabaController.follows_constraint is True
    for order in (0, 4):
        assert UKGains(bound_order=order).bound_order == order
    for order in (-1, 5):
        with pytest.raises((InvalidParameterError, ScenarioError), match=r"must be in 0\.\.4"):
            UKGains(bound_order=order)


def test_diagnostics_match_their_sizes(arm, task, rng):
    for name in ("uk-arc", "uk-p1p2", "uk-arc-bl"):
        ctrl = _uk(name, iota0=IOTA0)
        ctrl.compute(_state(arm, rng), 0.1, task)
        sizes = ctrl.diagnostic_sizes(task)
        d = ctrl.diagnostics()
        assert set(d) == set(sizes)
        for key, size in sizes.items():
            assert np.shape(d[key]) == (size,), (name, key)


def test_p1_p3_without_p2(arm, task, rng):
    """A variant with p3 and no p2: tau - p1 is p3 alone (p2's scale is 0, not eta)."""
    from cobot_uk.controllers.udwadia_kalaba import UdwadiaKalabaController

    class P1P3(UdwadiaKalabaController):
        name = "uk-p1p3"
        use_p2 = False

    ctrl = P1P3(_ctx(), {"eta": 50.0, "epsilon": 1e-9, "iota0": IOTA0})
    state = _state(arm, rng)
    rho, _ = _hand(state, task, 0.0)
    Pi = np.dot(IOTA0, _pitilde(state))
    got = ctrl.compute(state, 0.0, task).copy() - _uk("uk-p1").compute(state, 0.0, task)
    np.testing.assert_allclose(got, -state.M @ rho * Pi / np.linalg.norm(rho), rtol=1e-10)


def test_singular_constraints_use_the_pseudo_inverse(arm, rng):
    """Two identical rows: A Mbar^-1 A^T and A A^T are exactly singular (Cholesky fails); p1
    still satisfies eq. 40 and p2 is ``-eta Mbar A^T (A A^T)^+ P^-1 rho``."""
    a = np.array([1.0, 0.0, 0.0])
    A = np.vstack([a, a])
    con = FixedConstraint(A, [0.2, 0.2], [0.7, 0.7])
    state = _state(arm, rng)
    with pytest.warns(SingularityWarning, match="lose rank"):
        p1 = _uk("uk-p1").compute(state, 0.0, con).copy()
    np.testing.assert_allclose(A @ state.solve(p1 - state.h - state.F), [0.7, 0.7], atol=1e-9)
    single = _uk("uk-p1").compute(state, 0.0, FixedConstraint(a[None, :], [0.2], [0.7]))
    np.testing.assert_allclose(p1, single, atol=1e-9)
    eta, P = 3.0, 0.5
    with pytest.warns(SingularityWarning):
        p2 = _uk("uk-p1p2", eta=eta, P=P).compute(state, 0.0, con).copy() - p1
    rho = A @ state.qdot - con.b
    expected = -eta * state.M @ A.T @ np.linalg.pinv(A @ A.T) @ (rho / P)
    np.testing.assert_allclose(p2, expected, rtol=1e-9, atol=1e-12)


def test_constraint_force_defaults_to_the_general_path(arm, rng):
    ctrl = _uk("uk-p1")
    state = _state(arm, rng)
    A, c = rng.normal(size=(2, 3)), rng.normal(size=2)
    p1 = ctrl.constraint_force(state, A, c)
    np.testing.assert_allclose(A @ state.solve(p1 - state.h - state.F), c, atol=1e-9)
    rho = rng.normal(size=2)
    d = ctrl._correction_direction(state, A, rho)
    np.testing.assert_allclose(d, state.M @ A.T @ np.linalg.solve(A @ A.T, rho), rtol=1e-9)


def test_a_zero_row_makes_the_factorisations_fail_exactly(arm, rng):
    """A = [e1; 0]: A Mbar^-1 A^T and A A^T have an exact zero pivot, so both Cholesky
    factorisations fail and the pseudo-inverse path must give the force and the correction."""
    from scipy.linalg import lapack

    A = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    con = FixedConstraint(A, [0.3, 0.0], [0.7, 0.0])
    state = _state(arm, rng)
    assert lapack.dpotrf(A @ state.solve(A.T), lower=1)[1] > 0
    assert lapack.dpotrf(A @ A.T, lower=1)[1] > 0
    with pytest.warns(SingularityWarning):
        p1 = _uk("uk-p1").compute(state, 0.0, con).copy()
    assert np.all(np.isfinite(p1))
    np.testing.assert_allclose(A @ state.solve(p1 - state.h - state.F), [0.7, 0.0], atol=1e-9)
    single = _uk("uk-p1").compute(state, 0.0, FixedConstraint(A[:1], [0.3], [0.7]))
    np.testing.assert_allclose(p1, single, atol=1e-9)
    p2 = _uk("uk-p1p2", eta=2.0, P=0.5).compute(state, 0.0, con).copy() - p1
    rho = A @ state.qdot - con.b
    expected = -2.0 * state.M @ A.T @ np.linalg.pinv(A @ A.T) @ (rho / 0.5)
    np.testing.assert_allclose(p2, expected, rtol=1e-9, atol=1e-12)
