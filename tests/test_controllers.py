"""One generated test per registered controller, plus the baselines' own behaviour."""

from dataclasses import replace

import numpy as np
import pytest

from cobot_uk.analysis.metrics import tracking_metrics
from cobot_uk.controllers import CONTROLLERS, ControllerContext, make_controller
from cobot_uk.errors import InvalidParameterError, UnknownNameError
from cobot_uk.scenario import NominalSpec, PlantSpec, Scenario, TaskSpec, build_simulation

NOMINAL = Scenario(
    name="nominal_slow_sine",
    task=TaskSpec(kind="sine", amplitude_deg=30.0, period_s=6.0, duration_s=3.0),
    plant=PlantSpec(payload_kg=0.0, friction="coulomb_viscous"),
    nominal=NominalSpec(payload_kg=0.0, friction="coulomb_viscous"),
)


@pytest.mark.parametrize("name", sorted(CONTROLLERS))
def test_registered_controller_tracks_a_slow_sine_on_the_nominal_joint(name):
    """Plant = nominal model (no load, same friction law), started on the reference (a
    compatible initial state): every controller follows it, at its class's test gains."""
    sim = build_simulation(NOMINAL, name, dict(CONTROLLERS[name].test_gains))
    sim.qdot0 = sim.task.joint_reference(0.0).qdot.copy()
    result = sim.run(NOMINAL.task.duration_s)
    m = tracking_metrics(result)
    assert result.completed
    assert m.max_error < 1.0, m  # degrees, on a 30 degree sine
    assert m.steady_error < 0.5, m
    assert np.all(np.abs(result.current) <= 8.5 + 1e-9)


@pytest.mark.parametrize("name", sorted(CONTROLLERS))
def test_registered_controller_is_finite_and_resets(name, joint_robot):
    sim = build_simulation(NOMINAL, name)
    first = sim.run(0.2)
    second = sim.run(0.2)  # reset between runs: identical logs
    np.testing.assert_array_equal(first.tau_cmd, second.tau_cmd)
    assert np.all(np.isfinite(first.tau_cmd))


def test_p1_alone_keeps_an_initial_incompatibility():
    """Started at rest on a moving reference, p1 holds rho(0): error -> rho(0) / kappa."""
    sim = build_simulation(NOMINAL, "uk-p1")
    result = sim.run(NOMINAL.task.duration_s)
    rho0 = -sim.task.joint_reference(0.0).qdot[0]
    expected = np.rad2deg(-rho0 / NOMINAL.task.kappa)
    assert tracking_metrics(result).steady_error == pytest.approx(abs(expected), rel=0.05)


def test_unknown_controller_lists_the_registry():
    ctx = ControllerContext(1, 1e-3, [50.0], [0.5])
    with pytest.raises(UnknownNameError, match=r"unknown controller 'pdi'; available: .*uk-arc"):
        make_controller("pdi", ctx)


def test_pid_gain_rule_and_overrides():
    ctx = ControllerContext(2, 1e-3, [50.0, 50.0], [0.5, 2.0])
    pid = make_controller("pid", ctx, {"bandwidth": 10.0})
    np.testing.assert_allclose(pid.kp, 3 * np.array([0.5, 2.0]) * 100)
    np.testing.assert_allclose(pid.ki, np.array([0.5, 2.0]) * 1000)
    np.testing.assert_allclose(pid.kd, 3 * np.array([0.5, 2.0]) * 10)
    pid = make_controller("pid", ctx, {"kp": [1.0, 2.0]})
    np.testing.assert_allclose(pid.kp, [1.0, 2.0])


def test_pid_integrator_does_not_wind_up_at_the_limit():
    scenario = replace(NOMINAL, task=TaskSpec(kind="step", step_deg=60.0, duration_s=1.5))
    sim = build_simulation(scenario, "pid", {"bandwidth": 60.0})
    result = sim.run(1.5)
    # the command saturates during the rise, yet the overshoot stays moderate
    assert np.any(np.abs(result.tau_cmd) >= 53.0)
    assert tracking_metrics(result, step=(np.zeros(1), np.deg2rad([60.0]))).step.overshoot_pct < 25


def test_smc_switching_chatters_and_boundary_layer_smooths():
    scenario = replace(NOMINAL, plant=PlantSpec(payload_kg=0.5))
    sign = tracking_metrics(build_simulation(scenario, "smc", {"K": 20.0}).run(3.0))
    layer = tracking_metrics(
        build_simulation(scenario, "smc", {"K": 20.0, "boundary_layer": 0.5}).run(3.0)
    )
    assert sign.current_tv_A_per_s > 5 * layer.current_tv_A_per_s


def test_asmc_gain_adapts_and_stays_above_its_floor():
    scenario = replace(NOMINAL, plant=PlantSpec(payload_kg=1.0))
    sim = build_simulation(scenario, "asmc", {"K": 0.5, "gamma": 50.0, "mu": 0.05, "K_min": 0.2})
    result = sim.run(3.0)
    K = result.diagnostics["K"][:, 0]
    assert K.max() > 0.5  # grew while away from the surface
    assert K.min() >= 0.2


def test_per_joint_gain_of_wrong_length():
    ctx = ControllerContext(2, 1e-3, [50.0, 50.0], [0.5, 2.0])
    with pytest.raises(InvalidParameterError, match="bandwidth must be a number or 2 numbers"):
        make_controller("ctc", ctx, {"bandwidth": [1.0, 2.0, 3.0]})


def test_ctc_explicit_gains_override_the_rule():
    ctx = ControllerContext(1, 1e-3, [50.0], [0.5])
    ctc = make_controller("ctc", ctx, {"bandwidth": 10.0, "kd": 3.0})
    assert ctc.kp[0] == 100.0 and ctc.kd[0] == 3.0


def test_pid_derivative_filter_is_a_first_order_low_pass():
    """derivative_filter_hz: de_k = a de_(k-1) + (1 - a) (qdot_d - qdot)_k, a = exp(-2 pi f dt),
    started on its input; without it the derivative is the raw velocity error."""
    from cobot_uk.constraints.base import Constraint
    from cobot_uk.dynamics.model import RobotState
    from cobot_uk.trajectories.base import TrajectoryPoint

    class Hold(Constraint):
        m = n = 1
        identity_A = True

        def evaluate(self, state, t):  # pragma: no cover - PID reads the reference only
            raise AssertionError

        def joint_reference(self, t):
            return TrajectoryPoint(np.zeros(1), np.zeros(1), np.zeros(1))

    ctx = ControllerContext(1, 1e-3, [1e6], [1.0])
    filt = make_controller("pid", ctx, {"kp": 0.0, "ki": 0.0, "kd": 1.0,
                                        "derivative_filter_hz": 20.0})  # fmt: skip
    raw = make_controller("pid", ctx, {"kp": 0.0, "ki": 0.0, "kd": 1.0})
    a = np.exp(-2 * np.pi * 20.0 * 1e-3)
    state = RobotState(1)
    speeds = np.random.default_rng(3).normal(size=50)
    expected = -speeds[0]
    for k, w in enumerate(speeds):
        state.qdot[:] = w
        if k:
            expected = a * expected + (1 - a) * (-w)
        assert filt.compute(state, 0.0, Hold())[0] == pytest.approx(expected, rel=1e-12)
        assert raw.compute(state, 0.0, Hold())[0] == -w
