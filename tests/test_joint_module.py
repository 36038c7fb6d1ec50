"""The joint-module actuator: torque in, limited torque out, through FOC and the PMSM."""

import numpy as np
import pytest

from cobot_uk.actuators import JointModuleActuator
from cobot_uk.errors import InvalidParameterError


def test_delivers_the_commanded_torque_at_rest(module):
    act = JointModuleActuator([module], 1e-3)
    for _ in range(30):
        out = act.step(np.array([20.0]), np.array([0.0]))
    assert out.tau[0] == pytest.approx(20.0, rel=1e-6)
    assert out.i_q[0] == pytest.approx(20.0 / module.joint_torque_constant, rel=1e-6)
    assert abs(act.motor.i_d[0]) < 1e-9  # i_d = 0 control


def test_current_lags_by_the_loop_bandwidth(module):
    """First period after a step: the mean torque is below the command (first-order lag)."""
    act = JointModuleActuator([module], 1e-3)
    first = act.step(np.array([20.0]), np.array([0.0])).tau[0]
    assert 0.7 * 20.0 < first < 20.0


@pytest.mark.parametrize("speed", [0.0, 1.0, -2.0, 4.0])
def test_current_and_voltage_limits_hold(module, speed):
    act = JointModuleActuator([module], 1e-3)
    i_max, v_max = module.motor.i_max, module.motor.v_max
    for k in range(50):
        cmd = 1e4 if (k // 10) % 2 == 0 else -1e4
        out = act.step(np.array([cmd]), np.array([speed]))
        assert abs(out.i_q_ref[0]) <= i_max
        assert abs(act.motor.z[0]) <= i_max * (1 + 1e-9)
        assert abs(out.u_q[0]) <= v_max * (1 + 1e-12)
        assert abs(out.tau[0]) <= module.torque_limit * (1 + 1e-9)


def test_voltage_limit_caps_torque_at_high_speed(module):
    """Back-EMF near the bus voltage leaves no headroom: the torque falls short."""
    act = JointModuleActuator([module], 1e-3)
    m = module.motor
    speed = 0.98 * m.v_max / (m.pole_pairs * m.psi_f * module.reducer.ratio)  # joint rad/s
    for _ in range(20):
        out = act.step(np.array([40.0]), np.array([speed]))
    assert out.voltage_saturated[0]
    assert out.tau[0] < 0.5 * 40.0


def test_drive_constants_differ_from_the_true_motor(module):
    """The drive converts torque with its nominal k_t; a stronger true motor over-delivers."""
    strong = module.with_deviation(k_t_scale=1.1)
    act = JointModuleActuator([strong], 1e-3, drive_modules=[module])
    for _ in range(30):
        out = act.step(np.array([10.0]), np.array([0.0]))
    assert out.tau[0] == pytest.approx(11.0, rel=1e-6)


def test_joints_are_independent(module):
    act = JointModuleActuator([module] * 3, 1e-3)
    out = act.step(np.array([5.0, -5.0, 0.0]), np.zeros(3))
    assert out.tau[0] == pytest.approx(-out.tau[1]) and out.tau[2] == 0.0


def test_rate_must_divide_the_period(module):
    with pytest.raises(InvalidParameterError, match="rate_hz \\* dt must be an integer"):
        JointModuleActuator([module], 1.05e-3)
