"""Invariants of the UK adaptive robust controller (paper eqs. 40, 42, 44, Remark 6)."""

import numpy as np
import pytest

from cobot_uk.constraints import JointTrajectoryConstraint
from cobot_uk.controllers import ControllerContext, make_controller
from cobot_uk.controllers.udwadia_kalaba import UKGains
from cobot_uk.errors import InvalidParameterError, ScenarioError, SingularityWarning
from cobot_uk.trajectories import SineTrajectory
from tests.conftest import FixedConstraint

NAMES = ("j1", "j2", "j3")


def _context(n=3):
    return ControllerContext(n, 1e-3, np.full(n, 50.0), np.ones(n))


def _nominal_qddot(state, tau):
    return state.solve(tau - state.h - state.F)


@pytest.mark.parametrize("m", [1, 2, 3])
def test_p1_makes_the_nominal_model_satisfy_the_constraint(arm, rng, m):
    """Eq. 40: A Mbar^-1 (p1 - Cbar qdot - Gbar - Fbar) = c, full-row-rank A."""
    ctrl = make_controller("uk-p1", _context())
    for _ in range(10):
        state = arm.update(rng.uniform(-2, 2, 3), rng.uniform(-2, 2, 3))
        con = FixedConstraint(rng.normal(size=(m, 3)), rng.normal(size=m), rng.normal(size=m))
        tau = ctrl.compute(state, 0.0, con)
        np.testing.assert_allclose(con.A @ _nominal_qddot(state, tau), con.c, atol=1e-9)


def test_p1_with_rank_deficient_A_uses_the_pseudo_inverse(arm, rng):
    """A repeated row (consistent c): A Mbar^-1/2 has no full row rank; eq. 40 still holds."""
    ctrl = make_controller("uk-p1", _context())
    state = arm.update(rng.uniform(-2, 2, 3), rng.uniform(-2, 2, 3))
    a = rng.normal(size=3)
    con = FixedConstraint(np.vstack([a, 2 * a]), [0.0, 0.0], [0.7, 1.4])
    with pytest.warns(SingularityWarning, match="lose rank"):
        tau = ctrl.compute(state, 0.0, con)
    assert np.all(np.isfinite(tau))
    np.testing.assert_allclose(con.A @ _nominal_qddot(state, tau), con.c, atol=1e-9)
    # minimum-norm (Gauss) force: the same as with the single independent row
    tau_single = ctrl.compute(state, 0.0, FixedConstraint(a[None, :], [0.0], [0.7]))
    np.testing.assert_allclose(tau, tau_single, atol=1e-9)


def _well_conditioned(rng, m, n=3):
    """A random (m, n) matrix with singular values in [0.5, 2] (Assumption 3 holds with room:
    the controller's singularity damping, below 1 % of the largest, stays out of it)."""
    U, _ = np.linalg.qr(rng.normal(size=(m, m)))
    V, _ = np.linalg.qr(rng.normal(size=(n, n)))
    return U @ np.diag(rng.uniform(0.5, 2.0, m)) @ V[:m]


@pytest.mark.parametrize("P", [1.0, 0.3, 4.0])
def test_p2_gives_the_eq_42_decrease(arm, rng, P):
    """2 rho^T P A Mbar^-1 p2 = -2 eta ||rho||^2 (A of full row rank)."""
    eta = 7.0
    full = make_controller("uk-p1p2", _context(), {"eta": eta, "P": P})
    only_p1 = make_controller("uk-p1", _context())
    for m in (1, 2, 3):
        state = arm.update(rng.uniform(-2, 2, 3), rng.uniform(-2, 2, 3))
        con = FixedConstraint(_well_conditioned(rng, m), rng.normal(size=m), rng.normal(size=m))
        p2 = full.compute(state, 0.0, con).copy() - only_p1.compute(state, 0.0, con)
        rho = con.A @ state.qdot - con.b
        lhs = 2 * rho @ (P * con.A @ state.solve(p2))
        assert lhs == pytest.approx(-2 * eta * rho @ rho, rel=1e-9)


def test_p3_gives_the_eq_44_decrease(arm, rng):
    """2 rho^T P A Mbar^-1 p3 = -2 gamma ||Phi||^2, in and outside the boundary layer."""
    for eps in (1e-6, 1e3):  # outside / inside ||Phi|| <= epsilon
        ctrl = make_controller("uk-arc", _context(), {"eta": 0.0, "epsilon": eps, "P": 2.0})
        p1 = make_controller("uk-p1", _context())
        state = arm.update(rng.uniform(-2, 2, 3), rng.uniform(-2, 2, 3))
        con = FixedConstraint(rng.normal(size=(2, 3)), rng.normal(size=2), rng.normal(size=2))
        iota = ctrl.iota.copy()
        p3 = ctrl.compute(state, 0.0, con).copy() - p1.compute(state, 0.0, con)
        rho = con.A @ state.qdot - con.b
        speed = np.linalg.norm(state.qdot)
        Pi = iota @ np.array([1.0, speed, speed**2])
        phi = np.linalg.norm(rho) * Pi
        gamma = 1 / phi if phi > eps else 1 / eps
        lhs = 2 * rho @ (2.0 * con.A @ state.solve(p3))
        assert lhs == pytest.approx(-2 * gamma * phi**2, rel=1e-9)


def test_identity_fast_path_equals_the_general_path(arm, rng):
    traj = SineTrajectory(np.zeros(3), [0.5, 0.4, 0.3], [2.0, 2.5, 3.0])
    joint_task = JointTrajectoryConstraint(traj, 6.0)
    for name in ("uk-p1", "uk-p1p2", "uk-arc"):
        a = make_controller(name, _context())
        b = make_controller(name, _context())
        for k in range(5):
            state = arm.update(rng.uniform(-2, 2, 3), rng.uniform(-2, 2, 3))
            A, bb, c = joint_task.evaluate(state, 0.1 * k)
            general = FixedConstraint(A.copy(), bb.copy(), c.copy())
            np.testing.assert_allclose(
                a.compute(state, 0.1 * k, joint_task), b.compute(state, 0.1 * k, general), atol=1e-9
            )
            np.testing.assert_allclose(a.iota, b.iota)


def test_p1_p2_with_identity_is_computed_torque(arm, rng):
    """With A = I, p1 + p2 is CTC with kp = kappa eta and kd = kappa + eta."""
    kappa, eta = 6.0, 6.0
    traj = SineTrajectory(np.zeros(3), [0.5, 0.4, 0.3], [2.0, 2.5, 3.0])
    task = JointTrajectoryConstraint(traj, kappa)
    uk = make_controller("uk-p1p2", _context(), {"eta": eta})
    ctc = make_controller("ctc", _context(), {"bandwidth": 6.0})  # kp = w^2, kd = 2 w
    for k in range(5):
        state = arm.update(rng.uniform(-2, 2, 3), rng.uniform(-2, 2, 3))
        np.testing.assert_allclose(
            uk.compute(state, 0.2 * k, task), ctc.compute(state, 0.2 * k, task), atol=1e-9
        )


def test_iota_stays_positive_under_any_input(arm, rng):
    """Remark 6: the leakage law keeps every iota_i > 0 (huge, tiny and zero rho)."""
    ctrl = make_controller("uk-arc", _context(), {"eta2": 50.0, "iota0": [1e-3, 1e-3, 1e-3]})
    for scale in (0.0, 1e-12, 1.0, 1e6, 0.0, 0.0):
        for _ in range(200):
            state = arm.update(rng.uniform(-2, 2, 3), scale * rng.normal(size=3))
            con = FixedConstraint(np.eye(3), scale * rng.normal(size=3), np.zeros(3))
            ctrl.compute(state, 0.0, con)
            assert np.all(ctrl.iota > 0) and np.all(np.isfinite(ctrl.iota))


def test_leakage_decays_iota_exponentially_when_rho_is_zero(arm):
    ctrl = make_controller("uk-arc", _context(), {"eta2": 2.0, "iota0": 1.0})
    state = arm.update(np.zeros(3), np.zeros(3))
    con = FixedConstraint(np.eye(3), np.zeros(3), np.zeros(3))  # rho = 0
    for _ in range(500):
        ctrl.compute(state, 0.0, con)
    np.testing.assert_allclose(ctrl.iota, np.exp(-2.0 * 0.5), rtol=1e-9)
    ctrl.reset()
    np.testing.assert_allclose(ctrl.iota, 1.0)


@pytest.mark.parametrize(
    ("gains", "message"),
    [
        ({"epsilon": 0.0}, "epsilon must be > 0"),
        ({"eta2": -1.0}, "eta2 must be > 0"),
        ({"iota0": [0.1, -0.1, 0.1]}, "iota0 must be > 0"),
        ({"iota0": [0.1, 0.1]}, "iota0 must be a number or 3 numbers"),
        ({"P": float("inf")}, "P must be finite"),
        ({"bound_order": 1.5}, "bound_order must be an integer"),
    ],
)
def test_bad_gains(gains, message):
    with pytest.raises((InvalidParameterError, ScenarioError), match=message):
        UKGains.from_mapping(gains)


def test_unknown_gain_lists_the_valid_ones():
    with pytest.raises(ScenarioError, match=r"unknown key\(s\) 'kappa'.*allowed: .*epsilon"):
        UKGains.from_mapping({"kappa": 3.0})


def test_logged_terms_add_up_to_the_command(arm, rng):
    """Diagnostics p2 and p3 are the terms of tau: tau - p2 - p3 is p1 alone."""
    ctrl = make_controller("uk-arc", _context(), {"eta": 5.0, "epsilon": 1e-3, "iota0": 2.0})
    p1 = make_controller("uk-p1", _context())
    for _ in range(5):
        state = arm.update(rng.uniform(-2, 2, 3), rng.uniform(-2, 2, 3))
        con = FixedConstraint(rng.normal(size=(2, 3)), rng.normal(size=2), rng.normal(size=2))
        iota = ctrl.iota.copy()
        tau = ctrl.compute(state, 0.0, con).copy()
        d = ctrl.diagnostics()
        np.testing.assert_allclose(tau - d["p2"] - d["p3"], p1.compute(state, 0.0, con), atol=1e-9)
        speed = np.linalg.norm(state.qdot)
        assert d["Pi"][0] == pytest.approx(iota @ [1.0, speed, speed**2])
        assert np.linalg.norm(d["p3"]) > 0.0 and np.linalg.norm(d["p2"]) > 0.0


def test_boundary_layer_variant_widens_with_the_bound(arm, rng):
    """uk-arc-bl: epsilon_eff = max(epsilon, Pi^2 / slope), so inside the layer p3 is linear in
    rho with a gain of at most `slope`; with a huge slope it is uk-arc exactly."""
    state = arm.update(rng.uniform(-2, 2, 3), rng.uniform(-2, 2, 3))
    rho = 1e-4 * rng.normal(size=3)  # a small constraint error: inside the widened layer
    con = FixedConstraint(np.eye(3), state.qdot - rho, np.zeros(3))
    gains = {"eta": 0.0, "epsilon": 1e-6, "iota0": 3.0, "P": 1.0}
    speed = np.linalg.norm(state.qdot)
    Pi = 3.0 * (1 + speed + speed**2)
    for slope in (10.0, 300.0):
        bl = make_controller("uk-arc-bl", _context(), {**gains, "slope": slope})
        bl.compute(state, 0.0, con)
        p3 = bl.diagnostics()["p3"]
        # inside: p3 = -Mbar rho Pi^2 / eps_eff = -slope Mbar rho
        np.testing.assert_allclose(p3, -slope * state.M @ rho, rtol=1e-9)
    paper = make_controller("uk-arc", _context(), gains)
    paper.compute(state, 0.0, con)
    p3_paper = paper.diagnostics()["p3"].copy()  # the paper's layer is tiny: p3 switches
    np.testing.assert_allclose(
        np.linalg.norm(np.linalg.solve(state.M, p3_paper)), Pi, rtol=1e-9
    )  # magnitude Pi in the Mbar-weighted direction of rho
    huge = make_controller("uk-arc-bl", _context(), {**gains, "slope": 1e300})
    huge.compute(state, 0.0, con)
    np.testing.assert_allclose(huge.diagnostics()["p3"], p3_paper, rtol=1e-12)
