"""The PMSM's electrical model against an ODE integration and against MuJoCo's dcmotor."""

import mujoco
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from cobot_uk.actuators import PMSM


def test_exact_step_matches_the_dq_equations(module):
    """Eq. 1 (corrected, L_d = L_q): the exact step equals an accurate ODE solution."""
    m = module.motor
    motor = PMSM([m])
    motor.z[0] = 1.0 + 2.0j
    u_d, u_q, omega = 3.0, 7.0, 40.0  # rotor speed [rad/s]
    we = m.pole_pairs * omega
    h = 2e-4

    def rhs(_, x):
        i_d, i_q = x
        return [
            (-m.R * i_d + we * m.L * i_q + u_d) / m.L,
            (-m.R * i_q - we * m.L * i_d - we * m.psi_f + u_q) / m.L,
        ]

    ref = solve_ivp(rhs, (0, h), [1.0, 2.0], rtol=1e-12, atol=1e-12).y[:, -1]
    motor.advance(u_d, u_q, omega, h)
    assert motor.i_d[0] == pytest.approx(ref[0], abs=1e-9)
    assert motor.i_q[0] == pytest.approx(ref[1], abs=1e-9)


def test_q_axis_voltage_step_matches_mujoco_dcmotor(module):
    """Rotor held, i_d = 0: the q axis is a DC motor with the same R, L and k_t."""
    m = module.motor
    h, steps, volts = 1e-5, 400, 2.0
    xml = f"""<mujoco><option timestep="{h}"/>
      <worldbody><body><joint name="j" type="hinge" axis="0 1 0" armature="1e9"/>
      <geom type="sphere" size="0.1" mass="1"/></body></worldbody>
      <actuator><dcmotor joint="j" resistance="{m.R}" motorconst="{m.k_t}"
        inductance="{m.L} 0"/></actuator></mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    data.ctrl[0] = volts
    motor = PMSM([m])
    for _ in range(steps):
        mujoco.mj_step(model, data)
        motor.advance(0.0, volts, 0.0, h)
        assert motor.i_q[0] == pytest.approx(data.act[0], rel=1e-6)
        assert motor.torque()[0] == pytest.approx(data.actuator_force[0], rel=1e-6)
    assert motor.i_d[0] == 0.0
    # and the response is a genuine R-L rise, not a constant
    assert motor.i_q[0] == pytest.approx(volts / m.R * (1 - np.exp(-m.R / m.L * h * steps)))


def test_back_emf_opposes_the_current(module):
    motor = PMSM([module.motor])
    for _ in range(400):
        motor.advance(0.0, 0.0, 50.0, 1e-4)
    # shorted winding driven at speed: current settles to -omega_e Psi_f / (R + j omega_e L)
    we = module.motor.pole_pairs * 50.0
    expected = -1j * we * module.motor.psi_f / (module.motor.R + 1j * we * module.motor.L)
    assert motor.z[0] == pytest.approx(expected, rel=1e-9)
