"""The baselines' laws term by term against hand computations: PID (and its anti-windup),
sliding mode (and its boundary layer), adaptive sliding mode (its gain grows outside the
vicinity mu and shrinks inside it), computed torque; and the shared gain checks."""

import numpy as np
import pytest

from cobot_uk.constraints import JointTrajectoryConstraint
from cobot_uk.constraints.base import Constraint, ConstraintTerms
from cobot_uk.controllers import ControllerContext, Gains, make_controller
from cobot_uk.controllers.base import check_gain, per_joint
from cobot_uk.controllers.pid import PIDGains
from cobot_uk.controllers.sliding_mode import switching
from cobot_uk.dynamics.model import RobotState
from cobot_uk.errors import InvalidParameterError, ScenarioError
from cobot_uk.trajectories import SineTrajectory

DT = 1e-3
LIMIT = np.array([50.0, 30.0])


@pytest.fixture(scope="module")
def task():
    return JointTrajectoryConstraint(SineTrajectory(np.zeros(2), [0.5, 0.3], [2.0, 3.0]), 5.0)


def _ctx(inertia=(0.5, 2.0)):
    return ControllerContext(2, DT, LIMIT, np.array(inertia))


def _state(q, qdot):
    s = RobotState(2)
    s.q[:] = q
    s.qdot[:] = qdot
    s.M[:] = [[1.5, 0.2], [0.2, 0.8]]
    s.h[:] = [0.7, -0.3]
    s.F[:] = [0.1, 0.05]
    return s


def _ref(task, t):
    return task.trajectory.evaluate(t)


# --- PID ----------------------------------------------------------------------------------------


def test_pid_is_kp_e_plus_ki_integral_plus_kd_edot(task, rng):
    pid = make_controller("pid", _ctx(), {"kp": [3.0, 5.0], "ki": [7.0, 2.0], "kd": [0.4, 0.9]})
    integral = np.zeros(2)
    for k in range(20):
        t = k * DT
        state = _state(rng.uniform(-0.1, 0.1, 2), rng.uniform(-0.5, 0.5, 2))
        ref = _ref(task, t)
        e = ref.q - state.q
        expected = [3.0, 5.0] * e + [7.0, 2.0] * integral + [0.4, 0.9] * (ref.qdot - state.qdot)
        np.testing.assert_allclose(pid.compute(state, t, task), expected, rtol=1e-12)
        integral += e * DT
        np.testing.assert_allclose(pid.integral, integral, rtol=1e-12)
    pid.reset()
    np.testing.assert_array_equal(pid.integral, 0.0)


def test_pid_anti_windup_holds_only_when_saturated_and_driving_outwards(task):
    pid = make_controller("pid", _ctx(), {"kp": 1000.0, "ki": 10.0, "kd": 0.0})
    ref = _ref(task, 0.0)
    # e = +0.1 on both joints: tau = 100 N m, beyond both limits and of the error's sign: hold
    pid.compute(_state(ref.q - 0.1, ref.qdot), 0.0, task)
    np.testing.assert_array_equal(pid.integral, 0.0)
    # saturated, but the integral pulls the other way (tau < 0 while e > 0): integrate
    pid.integral[:] = -20.0
    pid.compute(_state(ref.q - 0.1, ref.qdot), 0.0, task)  # tau = 100 - 200 = -100
    np.testing.assert_allclose(pid.integral, -20.0 + 0.1 * DT)
    # below the limits: integrate
    pid.reset()
    pid.compute(_state(ref.q - 0.01, ref.qdot), 0.0, task)  # tau = 10 N m
    np.testing.assert_allclose(pid.integral, 0.01 * DT)
    # joint-wise: 40 N m is beyond joint 2's 30 N m limit only
    pid.reset()
    pid.compute(_state(ref.q - 0.04, ref.qdot), 0.0, task)
    np.testing.assert_allclose(pid.integral, [0.04 * DT, 0.0])
    # exactly at the limit counts as saturated
    pid.reset()
    pid.compute(_state(ref.q - np.array([0.05, 0.03]), ref.qdot), 0.0, task)
    np.testing.assert_allclose(pid.integral, [0.0, 0.0], atol=1e-18)


def test_pid_gain_rule_is_a_triple_pole():
    pid = make_controller("pid", _ctx(), {"bandwidth": [10.0, 4.0]})
    J, w = np.array([0.5, 2.0]), np.array([10.0, 4.0])
    np.testing.assert_allclose(pid.kp, 3 * J * w**2)
    np.testing.assert_allclose(pid.ki, J * w**3)
    np.testing.assert_allclose(pid.kd, 3 * J * w)
    np.testing.assert_array_equal(pid.limit, LIMIT)


def test_pid_derivative_filter_recurrence(task, rng):
    """First sample: the raw error rate; then ``de_k = a de_k-1 + (1 - a) edot_k``,
    ``a = exp(-2 pi f dt)``."""
    f = 40.0
    pid = make_controller(
        "pid", _ctx(), {"kp": 0.0, "ki": 0.0, "kd": 1.0, "derivative_filter_hz": f}
    )
    a = np.exp(-2 * np.pi * f * DT)
    de = None
    for k in range(8):
        t = k * DT
        state = _state(np.zeros(2), rng.uniform(-1, 1, 2))
        edot = _ref(task, t).qdot - state.qdot
        de = edot.copy() if de is None else a * de + (1 - a) * edot
        np.testing.assert_allclose(pid.compute(state, t, task), de, rtol=1e-12)
    pid.reset()
    state = _state(np.zeros(2), np.array([0.3, -0.2]))
    np.testing.assert_allclose(pid.compute(state, 0.0, task), _ref(task, 0.0).qdot - state.qdot)


# --- sliding mode -------------------------------------------------------------------------------


def test_switching_is_sign_or_saturation():
    s = np.array([-2.0, -0.05, 0.0, 0.02, 3.0])
    np.testing.assert_array_equal(switching(s, np.zeros(5)), [-1, -1, 0, 1, 1])
    np.testing.assert_allclose(switching(s, np.full(5, 0.1)), [-1, -0.5, 0, 0.2, 1])
    np.testing.assert_allclose(switching(s, np.full(5, 4.0)), s / 4.0)


@pytest.mark.parametrize("layer", [0.0, 0.3])
def test_smc_is_the_equivalent_control_plus_switching(task, rng, layer):
    K, lam = np.array([10.0, 4.0]), np.array([20.0, 8.0])
    smc = make_controller("smc", _ctx(), {"bandwidth": [20.0, 8.0], "K": [10.0, 4.0],
                                          "boundary_layer": layer})  # fmt: skip
    for k in range(10):
        t = 0.05 * k
        ref = _ref(task, t)
        spread = 1.0 if k % 2 else 0.005  # odd steps far from the surface, even ones in the layer
        state = _state(
            ref.q + rng.uniform(-spread, spread, 2), ref.qdot + rng.uniform(-0.1, 0.1, 2)
        )
        ed = ref.qdot - state.qdot
        s = ed + lam * (ref.q - state.q)
        assert (np.abs(s).max() < 0.3) == (k % 2 == 0)
        sw = np.sign(s) if layer == 0 else np.clip(s / layer, -1, 1)
        acc = ref.qddot + lam * ed + K * sw
        np.testing.assert_allclose(smc.compute(state, t, task), state.M @ acc + state.h + state.F)
        np.testing.assert_allclose(smc.diagnostics()["s"], s)
    assert smc.diagnostic_sizes(task) == {"s": 2}


# --- adaptive sliding mode ----------------------------------------------------------------------


def test_asmc_gain_grows_outside_mu_and_shrinks_inside(task):
    gamma, mu = 50.0, 0.2
    asmc = make_controller("asmc", _ctx(), {"K": 2.0, "gamma": gamma, "mu": mu, "K_min": 0.5,
                                            "bandwidth": 10.0})  # fmt: skip
    ref = _ref(task, 0.0)
    K = np.array([2.0, 2.0])
    # joint 1: |s| = 0.5 > mu (grows); joint 2: |s| = 0.1 < mu (shrinks)
    for _ in range(5):
        state = _state(ref.q, ref.qdot - np.array([0.5, -0.1]))
        tau = asmc.compute(state, 0.0, task)
        s = asmc.s.copy()
        np.testing.assert_allclose(np.abs(s), [0.5, 0.1])
        # the command uses the gain before this step's update
        acc = ref.qddot + 10.0 * (ref.qdot - state.qdot) + K * np.sign(s)
        np.testing.assert_allclose(tau, state.M @ acc + state.h + state.F)
        K = np.maximum(K + DT * gamma * np.abs(s) * np.sign(np.abs(s) - mu), 0.5)
        np.testing.assert_allclose(asmc.K_hat, K, rtol=1e-12)
    assert asmc.K_hat[0] > 2.0 > asmc.K_hat[1]
    np.testing.assert_array_equal(asmc.diagnostics()["K"], asmc.K_hat)
    assert asmc.diagnostic_sizes(task) == {"s": 2, "K": 2}


def test_asmc_gain_floor_and_reset(task):
    asmc = make_controller("asmc", _ctx(), {"K": 0.3, "gamma": 1e4, "mu": 1.0, "K_min": 0.2})
    ref = _ref(task, 0.0)
    for _ in range(3):
        asmc.compute(_state(ref.q, ref.qdot - 0.5), 0.0, task)  # |s| = 0.5 < mu: shrink
    np.testing.assert_array_equal(asmc.K_hat, [0.2, 0.2])
    asmc.reset()
    np.testing.assert_array_equal(asmc.K_hat, [0.3, 0.3])
    low = make_controller("asmc", _ctx(), {"K": 0.1, "K_min": 0.4})
    np.testing.assert_array_equal(low.K_hat, [0.4, 0.4])  # starts at its floor
    low.K_hat[:] = 9.0
    low.reset()
    np.testing.assert_array_equal(low.K_hat, [0.4, 0.4])


# --- computed torque ----------------------------------------------------------------------------


def test_ctc_is_inverse_dynamics_plus_pd(task, rng):
    ctc = make_controller("ctc", _ctx(), {"bandwidth": [5.0, 3.0]})
    np.testing.assert_array_equal(ctc.kp, [25.0, 9.0])
    np.testing.assert_array_equal(ctc.kd, [10.0, 6.0])
    explicit = make_controller("ctc", _ctx(), {"kp": 4.0, "kd": [1.0, 2.0]})
    for k in range(5):
        t = 0.1 * k
        state = _state(rng.uniform(-0.2, 0.2, 2), rng.uniform(-1, 1, 2))
        ref = _ref(task, t)
        for c, kp, kd in ((ctc, [25.0, 9.0], [10.0, 6.0]), (explicit, 4.0, [1.0, 2.0])):
            acc = (
                ref.qddot
                + np.multiply(kd, ref.qdot - state.qdot)
                + np.multiply(kp, ref.q - state.q)
            )
            np.testing.assert_allclose(c.compute(state, t, task), state.M @ acc + state.h + state.F)


# --- what the controllers share -----------------------------------------------------------------


def test_per_joint_and_check_gain():
    np.testing.assert_array_equal(per_joint("k", 2.0, 3), [2.0, 2.0, 2.0])
    np.testing.assert_array_equal(per_joint("k", (1.0, 0.0), 2), [1.0, 0.0])
    with pytest.raises(InvalidParameterError, match="k must be a number or 2 numbers, got 3"):
        per_joint("k", (1.0, 2.0, 3.0), 2)
    with pytest.raises(InvalidParameterError, match="k must be > 0"):
        per_joint("k", (1.0, 0.0), 2, positive=True)
    with pytest.raises(InvalidParameterError, match="k must be >= 0"):
        per_joint("k", -1.0, 2)
    check_gain("k", 0.0, positive=False)
    check_gain("k", (1.0, 2.0))
    with pytest.raises(InvalidParameterError, match="k must be > 0"):
        check_gain("k", 0.0)
    with pytest.raises(InvalidParameterError, match="k must be >= 0"):
        check_gain("k", (1.0, -2.0), positive=False)


def test_gains_from_mapping_and_type_check():
    g = PIDGains.from_mapping({"kp": [1.0, 2.0]})
    assert g.kp == (1.0, 2.0) and g.as_dict()["bandwidth"] == 20.0
    assert PIDGains.from_mapping(None) == PIDGains()
    with pytest.raises(ScenarioError, match=r"where: bandwidth must be > 0"):
        PIDGains.from_mapping({"bandwidth": 0.0}, where="where")
    with pytest.raises(ScenarioError, match=r"unknown key"):
        PIDGains.from_mapping({"omega": 1.0})

    class Other(Gains):
        pass

    with pytest.raises(InvalidParameterError, match="controller 'pid' needs PIDGains, got Other"):
        make_controller("pid", _ctx(), Other())
    assert make_controller("pid", _ctx(), PIDGains(kp=3.0)).kp[0] == 3.0


def test_joint_reference_is_required_by_the_baselines():
    class TaskSpace(Constraint):
        m, n = 1, 2

        def evaluate(self, state, t):
            return ConstraintTerms(np.ones((1, 2)), np.zeros(1), np.zeros(1))

    for name in ("pid", "smc", "asmc", "ctc"):
        with pytest.raises(InvalidParameterError, match=f"controller '{name}' tracks joint"):
            make_controller(name, _ctx()).compute(
                _state(np.zeros(2), np.zeros(2)), 0.0, TaskSpace()
            )


def test_context_validation():
    with pytest.raises(InvalidParameterError, match="torque_limit"):
        ControllerContext(2, DT, [1.0], [1.0, 1.0])
    with pytest.raises(InvalidParameterError, match="dt"):
        ControllerContext(2, 0.0, [1.0, 1.0], [1.0, 1.0])


def test_asmc_defaults_and_zero_gains_allowed():
    from cobot_uk.controllers.adaptive_sliding_mode import ASMCGains
    from cobot_uk.controllers.sliding_mode import SMCGains

    g = ASMCGains()
    assert (g.K, g.gamma, g.mu, g.K_min) == (1.0, 20.0, 0.05, 0.1)
    assert ASMCGains(gamma=0.0, K_min=0.0).gamma == 0.0
    assert SMCGains(K=0.0).K == 0.0
    with pytest.raises(InvalidParameterError, match="mu must be > 0"):
        ASMCGains(mu=0.0)


def test_asmc_gain_holds_on_the_edge_of_the_vicinity():
    """|s| == mu exactly: sgn(|s| - mu) = 0, the gain neither grows nor shrinks."""
    from cobot_uk.trajectories import StepTrajectory

    hold = JointTrajectoryConstraint(StepTrajectory(np.zeros(2), np.zeros(2)), 5.0)
    asmc = make_controller("asmc", _ctx(), {"K": 2.0, "gamma": 50.0, "mu": 0.25})
    asmc.compute(_state(np.zeros(2), np.array([-0.25, 0.25])), 0.0, hold)
    np.testing.assert_array_equal(np.abs(asmc.s), [0.25, 0.25])
    np.testing.assert_array_equal(asmc.K_hat, [2.0, 2.0])


def test_pid_integrates_when_a_saturated_command_opposes_a_negative_error(task):
    pid = make_controller("pid", _ctx(), {"kp": 1000.0, "ki": 10.0, "kd": 0.0})
    ref = _ref(task, 0.0)
    pid.integral[:] = 20.0
    pid.compute(_state(ref.q + 0.1, ref.qdot), 0.0, task)  # e = -0.1, tau = -100 + 200 = +100
    np.testing.assert_allclose(pid.integral, 20.0 - 0.1 * DT)


def test_pid_and_smc_gain_checks_and_defaults():
    from cobot_uk.controllers.sliding_mode import SMCGains

    for name in ("kp", "ki", "kd"):
        with pytest.raises(InvalidParameterError, match=f"{name} must be >= 0"):
            PIDGains(**{name: -1.0})
    assert PIDGains(kp=0.0).kp == 0.0
    g = SMCGains()
    assert (g.bandwidth, g.K, g.boundary_layer) == (20.0, 10.0, 0.0)


def test_ctc_gain_checks_and_defaults():
    from cobot_uk.controllers.computed_torque import CTCGains

    assert CTCGains().bandwidth == 20.0
    assert CTCGains(kp=0.0, kd=0.0).kp == 0.0
    for name in ("kp", "kd"):
        with pytest.raises(InvalidParameterError, match=f"{name} must be >= 0"):
            CTCGains(**{name: -1.0})


def test_shared_checks_reject_what_they_must():
    from dataclasses import FrozenInstanceError

    from cobot_uk.controllers.pid import PIDController

    with pytest.raises(InvalidParameterError, match="k must be > 0"):
        per_joint("k", -1.0, 2, positive=True)
    with pytest.raises(InvalidParameterError):
        per_joint("k", (), 2)
    with pytest.raises(FrozenInstanceError):
        _ctx().n = 3
    assert PIDController.follows_constraint is False


def test_gain_checks_at_their_edges():
    from cobot_uk.controllers.base import Controller

    with pytest.raises(InvalidParameterError, match="k must be a number or 3 numbers, got 2"):
        per_joint("k", (1.0, 2.0), 3)
    with pytest.raises(InvalidParameterError, match="k must be > 0"):
        check_gain("k", -1.0)
    with pytest.raises(InvalidParameterError, match="k must be >= 0"):
        check_gain("k", -0.5, positive=False)
    with pytest.raises(InvalidParameterError, match="k must be >= 0"):
        per_joint("k", -0.5, 2)

    class NoLaw(Controller):
        name = "no-law"
        Gains = PIDGains

    with pytest.raises(TypeError, match="abstract"):
        NoLaw(_ctx())
