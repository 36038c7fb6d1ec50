"""Surface-mounted PMSM in the rotor (dq) frame, vectorised over joints.

Electrical model (paper eq. 1 as docs/paper_reading.md reads it, ``L_d = L_q = L``):

    L di_d/dt = -R i_d + omega_e L i_q + u_d
    L di_q/dt = -R i_q - omega_e L i_d - omega_e Psi_f + u_q

with ``omega_e = n_p omega_m``. Written for the complex current ``z = i_d + j i_q`` this is one
linear equation ``L dz/dt = -(R + j omega_e L) z + u - j omega_e Psi_f``, which
:func:`exact_step` advances *exactly* over a step with the voltage held (zero-order hold) and the
rotor speed frozen: no integration error, back-EMF and d-q coupling included. Torque is
``tau_m = k_t i_q`` (eq. 4).
"""

from __future__ import annotations

import cmath
from collections.abc import Sequence

import numba
import numpy as np

from cobot_uk.actuators.params import MotorParams


@numba.njit(cache=True, inline="always")
def step_coefficients(R: float, L: float, omega_e: float, h: float) -> tuple:
    """``(phi, mean, admittance)`` of an exact step of ``h`` [s] at electrical speed ``omega_e``.

    Over the step, with ``z_inf = (u - j omega_e Psi_f) admittance``:
    ``z(h) = z_inf + (z0 - z_inf) phi``; the mean current is ``z_inf + (z0 - z_inf) mean``.
    """
    impedance = complex(R, omega_e * L)
    lam_h = -impedance / L * h
    phi = cmath.exp(lam_h)
    return phi, (phi - 1.0) / lam_h, 1.0 / impedance


@numba.njit(cache=True, inline="always")
def advance(
    z: complex, u: complex, emf: complex, phi: complex, mean: complex, admittance: complex
) -> tuple[complex, complex]:
    """``(z(h), mean z)`` for :func:`step_coefficients`'s coefficients; ``emf = j w_e Psi_f``."""
    z_inf = (u - emf) * admittance
    dz = z - z_inf
    return z_inf + dz * phi, z_inf + dz * mean


@numba.njit(cache=True, inline="always")
def exact_step(
    z: complex, u: complex, R: float, L: float, omega_e: float, psi_f: float, h: float
) -> tuple[complex, complex]:
    """Advance the complex current ``z`` [A] by ``h`` [s] under voltage ``u`` [V].

    Returns ``(z(h), mean of z over the step)``.
    """
    phi, mean, admittance = step_coefficients(R, L, omega_e, h)
    return advance(z, u, 1j * omega_e * psi_f, phi, mean, admittance)


class PMSM:
    """Parameters and electrical state of ``n`` motors; currents in A, voltages in V."""

    def __init__(self, motors: Sequence[MotorParams]):
        self.motors = tuple(motors)
        self.n = len(self.motors)
        self.R = np.array([m.R for m in self.motors])
        self.L = np.array([m.L for m in self.motors])
        self.pole_pairs = np.array([m.pole_pairs for m in self.motors], dtype=float)
        self.k_t = np.array([m.k_t for m in self.motors])
        self.psi_f = np.array([m.psi_f for m in self.motors])
        self.v_max = np.array([m.v_max for m in self.motors])
        self.i_max = np.array([m.i_max for m in self.motors])
        self.z = np.zeros(self.n, dtype=complex)  # i_d + j i_q [A]

    def reset(self) -> None:
        self.z[:] = 0.0

    @property
    def i_d(self) -> np.ndarray:
        return self.z.real

    @property
    def i_q(self) -> np.ndarray:
        return self.z.imag

    def torque(self) -> np.ndarray:
        """Electromagnetic torque k_t i_q [N m] (eq. 4)."""
        return self.k_t * self.z.imag

    def advance(self, u_d: np.ndarray, u_q: np.ndarray, omega_m: np.ndarray, h: float) -> None:
        """Open-loop step: hold ``u_d, u_q`` [V] for ``h`` [s] at rotor speed ``omega_m``."""
        u = np.broadcast_to(np.asarray(u_d, float) + 1j * np.asarray(u_q, float), (self.n,))
        w = np.broadcast_to(self.pole_pairs * np.asarray(omega_m, float), (self.n,))
        for j in range(self.n):
            self.z[j] = exact_step(self.z[j], u[j], self.R[j], self.L[j], w[j], self.psi_f[j], h)[0]
