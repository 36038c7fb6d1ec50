"""Field-oriented current control: PI loops on i_d and i_q, vectorised over joints.

Each axis has a PI controller tuned by pole-zero cancellation of the R-L winding,
``k_p = L omega_c`` with the integral gain set so the PI's zero sits exactly on the sampled
winding pole, ``k_i h = k_p (1 - exp(-R h / L))`` (the sampled form of ``k_i = R omega_c``).
Decoupling and back-EMF compensation are exact for the sampled plant (a complex-vector design):
the PI output ``v`` is turned into the voltage ``u`` that makes the winding at speed
``omega_e`` move exactly as the winding at rest would under ``v``,

    u = j omega_e Psi_f + (gamma_0 v + (phi_0 - phi) z) / gamma,

with ``(phi, gamma)`` the one-sample response of the winding at ``omega_e`` and
``(phi_0, gamma_0)`` at rest. The unsaturated loop is then a first-order lag of bandwidth about
``omega_c`` at every speed, without overshoot, so the current never overshoots its limited
reference. The dq voltage vector is
limited to the circle ``|u| <= V_bus / sqrt(3)``; while it is limited the integrators stop
(conditional-integration anti-windup), and they are clamped to that circle as well.
"""

from __future__ import annotations

from collections.abc import Sequence

import numba
import numpy as np

from cobot_uk.actuators.params import CurrentLoopParams, MotorParams


@numba.njit(cache=True, inline="always")
def decoupling(phi: complex, admittance: complex, phi_0: float, R: float, emf: complex) -> tuple:
    """``(a, b, c)`` with ``u = a v + b z + c`` (the exact decoupling of the module docstring)."""
    gamma = (1.0 - phi) * admittance
    gamma_0 = (1.0 - phi_0) / R
    return gamma_0 / gamma, (phi_0 - phi) / gamma, emf


@numba.njit(cache=True, inline="always")
def pi_voltage(
    z_ref: complex,
    z: complex,
    xi: complex,
    kp: float,
    ki: float,
    v_max: float,
    h: float,
    dec_a: complex,
    dec_b: complex,
    dec_c: complex,
) -> tuple[complex, complex, bool]:
    """One current-loop sample: returns ``(u, xi_next, saturated)`` (complex dq, volts)."""
    e = z_ref - z
    u = dec_a * (kp * e + xi) + dec_b * z + dec_c
    mag = abs(u)
    saturated = mag > v_max
    if saturated:
        u = u * (v_max / mag)
    else:
        xi = xi + ki * h * e
    xi_mag = abs(xi)
    if xi_mag > v_max:
        xi = xi * (v_max / xi_mag)
    return u, xi, saturated


class FOCCurrentController:
    """Gains and integrator states of the PI current loops of ``n`` motors."""

    def __init__(self, motors: Sequence[MotorParams], loops: Sequence[CurrentLoopParams]):
        motors, loops = tuple(motors), tuple(loops)
        self.n = len(motors)
        omega_c = 2.0 * np.pi * np.array([lp.bandwidth_hz for lp in loops])
        h = 1.0 / np.array([lp.rate_hz for lp in loops])
        self.L = np.array([m.L for m in motors])
        R = np.array([m.R for m in motors])
        self.kp = self.L * omega_c
        self.ki = self.kp * -np.expm1(-R * h / self.L) / h
        self.psi_f = np.array([m.psi_f for m in motors])
        self.pole_pairs = np.array([m.pole_pairs for m in motors], dtype=float)
        self.v_max = np.array([m.v_max for m in motors])
        self.xi = np.zeros(self.n, dtype=complex)  # integrator states (d + j q) [V]

    def reset(self) -> None:
        self.xi[:] = 0.0
