"""The FOC current loop of the joint module against a hand-written recurrence: PI gains by
pole-zero cancellation, the exact R-L step, the decoupling at speed, the integrator clamp."""

import math

import numpy as np
import pytest

from cobot_uk.actuators import FOCCurrentController, JointModuleActuator
from cobot_uk.actuators.foc import pi_voltage


def test_pi_gains_cancel_the_winding_pole(module):
    m, lp = module.motor, module.current_loop
    foc = FOCCurrentController([m], [lp])
    h = 1.0 / lp.rate_hz
    kp = m.L * 2.0 * math.pi * lp.bandwidth_hz
    assert foc.kp[0] == pytest.approx(kp, rel=1e-14)
    assert foc.ki[0] == pytest.approx(kp * (1.0 - math.exp(-m.R * h / m.L)) / h, rel=1e-12)
    assert foc.v_max[0] == pytest.approx(m.V_bus / math.sqrt(3.0), rel=1e-14)
    np.testing.assert_array_equal(foc.xi, 0.0)


def _hand_period(module, i_ref, z=0j, xi=0j):
    """One control period at rest (no back-EMF, no coupling), written out by hand."""
    m, lp = module.motor, module.current_loop
    h = 1.0 / lp.rate_hz
    kp = m.L * 2.0 * math.pi * lp.bandwidth_hz
    ki = kp * (1.0 - math.exp(-m.R * h / m.L)) / h
    phi = math.exp(-m.R * h / m.L)
    mean = (phi - 1.0) / (-m.R * h / m.L)
    total = 0.0
    for _ in range(round(lp.rate_hz * 1e-3)):
        e = 1j * i_ref - z
        u = kp * e + xi
        xi = xi + ki * h * e
        z_inf = u / m.R
        total += (z_inf + (z - z_inf) * mean).imag
        z = z_inf + (z - z_inf) * phi
    return z, xi, module.joint_torque_constant * total / round(lp.rate_hz * 1e-3)


def test_period_at_rest_is_the_hand_recurrence(module):
    act = JointModuleActuator([module], 1e-3)
    z, xi = 0j, 0j
    for cmd in (5.0, 5.0, -3.0, 12.0):
        out = act.step(np.array([cmd]), np.zeros(1))
        z, xi, tau = _hand_period(module, cmd / module.joint_torque_constant, z, xi)
        assert out.i_q[0] == pytest.approx(z.imag, rel=1e-10)
        assert act.current_loop.xi[0] == pytest.approx(xi, rel=1e-10)
        assert out.tau[0] == pytest.approx(tau, rel=1e-10)
        assert out.i_q_ref[0] == pytest.approx(cmd / module.joint_torque_constant, rel=1e-14)
        assert not out.voltage_saturated[0]


@pytest.mark.parametrize("speed", [1.5, -3.0])
def test_decoupling_makes_the_loop_at_speed_the_loop_at_rest(module, speed):
    """Exact decoupling: unsaturated, the current at any speed is, at every sample, the
    current at rest."""
    rest = JointModuleActuator([module], 1e-3)
    moving = JointModuleActuator([module], 1e-3)
    for cmd in (4.0, 4.0, -6.0, 2.0, 2.0):
        a = rest.step(np.array([cmd]), np.zeros(1))
        b = moving.step(np.array([cmd]), np.array([speed]))
        assert not b.voltage_saturated[0]
        # exact at the samples; the mean within a sample differs (the winding turns)
        assert b.i_q[0] == pytest.approx(a.i_q[0], rel=1e-12)
        assert b.tau[0] == pytest.approx(a.tau[0], rel=1e-4)
        assert abs(moving.motor.i_d[0]) < 1e-9
    # the voltage differs by the back-EMF the drive compensates
    emf = module.motor.pole_pairs * module.reducer.ratio * speed * module.motor.psi_f
    assert b.u_q[0] - a.u_q[0] == pytest.approx(emf, rel=0.05)


def test_integrator_is_clamped_to_the_voltage_circle():
    v_max = 8.0
    xi = 6.0 + 8.0j  # |xi| = 10, beyond the circle (and |u| = 10, beyond the limit)
    u, xi_next, sat = pi_voltage(0j, 0j, xi, 1.0, 1.0, v_max, 1e-4, 1.0 + 0j, 0j, 0j)
    assert sat and abs(u) == pytest.approx(v_max)
    assert u == pytest.approx(xi * 0.8, rel=1e-14)  # scaled onto the circle
    assert xi_next == pytest.approx(xi * 0.8, rel=1e-14)  # same direction, held (no e)
    # inside the circle and unsaturated: a plain PI step
    u, xi_next, sat = pi_voltage(1j, 0.5j, 1.0 + 0j, 2.0, 3.0, v_max, 1e-4, 1.0 + 0j, 0j, 0j)
    assert not sat
    assert u == pytest.approx(2.0 * 0.5j + 1.0)
    assert xi_next == pytest.approx(1.0 + 3.0 * 1e-4 * 0.5j)


def test_current_limit_and_torque_constant_path(module):
    """i_q* = tau / (eta N k_t), clipped to i_max; the joint sees eta N k_t i_q."""
    act = JointModuleActuator([module], 1e-3)
    k = module.reducer.efficiency * module.reducer.ratio * module.motor.k_t
    assert module.joint_torque_constant == pytest.approx(k, rel=1e-15)
    np.testing.assert_allclose(act.current_reference(np.array([10.0])), [10.0 / k], rtol=1e-15)
    big = act.current_reference(np.array([-1e3]))
    assert big[0] == -module.motor.i_max
    assert module.torque_limit == min(k * module.motor.i_max, module.reducer.peak_torque)
    for _ in range(40):
        out = act.step(np.array([1e3]), np.zeros(1))
    assert out.i_q_ref[0] == module.motor.i_max
    assert out.tau[0] == pytest.approx(k * module.motor.i_max, rel=1e-6)


def test_reset_restarts_the_loop(module):
    act = JointModuleActuator([module], 1e-3)
    first = [act.step(np.array([8.0]), np.array([1.0])).tau[0] for _ in range(3)]
    act.reset()
    np.testing.assert_array_equal(act.current_loop.xi, 0.0)
    np.testing.assert_array_equal(act.motor.z, 0.0)
    again = [act.step(np.array([8.0]), np.array([1.0])).tau[0] for _ in range(3)]
    assert again == first


def test_substeps_of_the_control_period(module):
    from cobot_uk.errors import InvalidParameterError

    assert JointModuleActuator([module], 1e-4).substeps == 1  # one current-loop sample
    fine = JointModuleActuator([module], 3e-4)  # 3e-4 * 1e4 is 3 up to rounding
    assert fine.substeps == 3 and fine.h == pytest.approx(1e-4, rel=1e-12)
    with pytest.raises(InvalidParameterError, match="must be an integer"):
        JointModuleActuator([module], 0.4e-4)


def test_drive_modules_must_match_and_rates_agree(module):
    from dataclasses import replace

    from cobot_uk.actuators.params import CurrentLoopParams
    from cobot_uk.errors import InvalidParameterError

    for drive in ([module], [module] * 3):
        with pytest.raises(InvalidParameterError, match=f"must have 2 entries, got {len(drive)}"):
            JointModuleActuator([module, module], 1e-3, drive_modules=drive)
    other = replace(module, current_loop=CurrentLoopParams(bandwidth_hz=1000.0, rate_hz=20000.0))
    with pytest.raises(InvalidParameterError, match="must be the same for all joints"):
        JointModuleActuator([module, other], 1e-3)
