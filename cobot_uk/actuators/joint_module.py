"""The joint module as the controllers see it: joint torque in, joint torque out.

``JointModuleActuator.step`` takes the joint torque commanded by a controller, turns it into a
q-axis current reference through the *drive's* constants (``i_q* = tau / (eta N k_t)``, clipped
to the current limit, ``i_d* = 0``), runs the FOC current loop and the PMSM's electrical dynamics
at the current-loop rate (10 kHz by default) inside the control period with the rotor speed
``N qdot`` frozen, and returns the joint torque that actually reaches the link,
``eta N k_t i_q`` averaged over the period, after the current and voltage limits.

Reading of eqs. 6-7 implemented here: the efficiency eta scales the motor torque passed through
the reducer; the rotor's inertia and damping reach the joint as ``N^2 J`` and ``N^2 B``, which the
rigid-body model carries (MuJoCo joint armature / damping, Pinocchio armature).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numba
import numpy as np

from cobot_uk import validation as v
from cobot_uk.actuators.foc import FOCCurrentController, decoupling, pi_voltage
from cobot_uk.actuators.params import JointModuleParams
from cobot_uk.actuators.pmsm import PMSM, advance, step_coefficients
from cobot_uk.errors import InvalidParameterError


class ActuatorOutput(NamedTuple):
    """One control period of the actuators (arrays of shape (n,), overwritten every step)."""

    tau: np.ndarray  # joint torque reaching the link, mean over the period [N m]
    i_q: np.ndarray  # q-axis current at the end of the period [A]
    i_q_ref: np.ndarray  # q-axis current reference after the current limit [A]
    u_q: np.ndarray  # q-axis voltage of the last current-loop sample [V]
    voltage_saturated: np.ndarray  # bool: the voltage limit was active during the period


class JointModuleActuator:
    """``n`` joint modules driven at the control period ``dt``.

    ``modules`` are the physical (true) modules; ``drive_modules`` are the constants the drive
    uses to convert torque to current (the nominal module; default: the true ones).
    """

    def __init__(
        self,
        modules: Sequence[JointModuleParams],
        dt: float,
        drive_modules: Sequence[JointModuleParams] | None = None,
    ):
        self.modules = tuple(modules)
        self.drive_modules = tuple(drive_modules) if drive_modules is not None else self.modules
        if len(self.drive_modules) != len(self.modules):
            raise InvalidParameterError(
                f"drive_modules must have {len(self.modules)} entries, "
                f"got {len(self.drive_modules)}"
            )
        self.n = len(self.modules)
        self.dt = v.positive("dt", dt)
        rates = {m.current_loop.rate_hz for m in self.modules}
        if len(rates) != 1:
            raise InvalidParameterError(
                f"current_loop.rate_hz must be the same for all joints, got {sorted(rates)}"
            )
        rate = rates.pop()
        substeps = rate * self.dt
        self.substeps = max(1, round(substeps))
        if abs(substeps - self.substeps) > 1e-6 * substeps:
            raise InvalidParameterError(
                f"current_loop.rate_hz * dt must be an integer, got {rate:g} Hz * {dt:g} s"
            )
        self.h = self.dt / self.substeps
        self.motor = PMSM([m.motor for m in self.modules])
        self.current_loop = FOCCurrentController(
            [m.motor for m in self.modules], [m.current_loop for m in self.modules]
        )
        self.ratio = np.array([m.reducer.ratio for m in self.modules])
        self.gain = np.array([m.joint_torque_constant for m in self.modules])
        self.drive_gain = np.array([m.joint_torque_constant for m in self.drive_modules])
        self.i_max = np.array([m.motor.i_max for m in self.modules])
        self.torque_limit = np.array([m.torque_limit for m in self.modules])
        m, lp = self.motor, self.current_loop
        self._params = np.ascontiguousarray(
            np.vstack(
                [self.ratio, m.R, m.L, m.psi_f, m.pole_pairs, lp.kp, lp.ki, m.v_max, self.gain]
            )
        )
        self._out = np.zeros((3, self.n))
        self._tau, self._i_q, self._u_q = self._out[0], self._out[1], self._out[2]
        self._i_ref = np.zeros(self.n)
        self._sat = np.zeros(self.n, dtype=bool)

    def reset(self) -> None:
        self.motor.reset()
        self.current_loop.reset()

    def current_reference(self, tau_cmd: np.ndarray) -> np.ndarray:
        """q-axis current reference [A] for a joint torque command [N m], current-limited."""
        return np.clip(tau_cmd / self.drive_gain, -self.i_max, self.i_max)

    def step(self, tau_cmd: np.ndarray, qdot: np.ndarray) -> ActuatorOutput:
        """Run one control period with command ``tau_cmd`` [N m] at joint speed ``qdot`` [rad/s]."""
        i_ref = self._i_ref
        np.clip(tau_cmd / self.drive_gain, -self.i_max, self.i_max, out=i_ref)
        _control_period(
            i_ref, qdot, self._params, self.substeps, self.h,
            self.motor.z, self.current_loop.xi, self._out, self._sat,
        )  # fmt: skip
        return ActuatorOutput(self._tau, self._i_q, self._i_ref, self._u_q, self._sat)

    def compiled_args(self) -> tuple:
        """The arguments of :func:`step_compiled` after ``tau_cmd, qdot``: the constants and
        this actuator's own state and output buffers (what :meth:`step` returns)."""
        return (self.drive_gain, self.i_max, self._params, self.substeps, self.h, self.motor.z,
                self.current_loop.xi, self._out, self._sat, self._i_ref)  # fmt: skip


@numba.njit(cache=True)
def step_compiled(
    tau_cmd, qdot, drive_gain, i_max, params, substeps, h, z, xi, out, sat_out, i_ref
):  # pragma: no cover - compiled
    """:meth:`JointModuleActuator.step` in compiled code (the same arithmetic)."""
    for j in range(tau_cmd.shape[0]):
        i_ref[j] = min(max(tau_cmd[j] / drive_gain[j], -i_max[j]), i_max[j])
    _control_period(i_ref, qdot, params, substeps, h, z, xi, out, sat_out)


@numba.njit(cache=True)
def _control_period(i_ref, qdot, params, substeps, h, z, xi, out, sat_out):
    """Every current-loop sample of one control period, for every joint (in place).

    ``params`` rows: ratio, R, L, psi_f, pole_pairs, kp, ki, v_max, gain; ``out`` rows:
    tau, i_q, u_q.
    """
    ratio, R, L, psi_f, pole_pairs = params[0], params[1], params[2], params[3], params[4]
    kp, ki, v_max, gain = params[5], params[6], params[7], params[8]
    tau_out, i_q_out, u_q_out = out[0], out[1], out[2]
    for j in range(z.shape[0]):
        omega_e = pole_pairs[j] * ratio[j] * qdot[j]
        emf = 1j * omega_e * psi_f[j]
        phi, mean, admittance = step_coefficients(R[j], L[j], omega_e, h)
        phi_0 = math.exp(-R[j] * h / L[j])
        dec_a, dec_b, dec_c = decoupling(phi, admittance, phi_0, R[j], emf)
        z_ref = 1j * i_ref[j]
        zj, xij = z[j], xi[j]
        i_q_sum = 0.0
        saturated = False
        u = 0j
        for _ in range(substeps):
            u, xij, sat = pi_voltage(z_ref, zj, xij, kp[j], ki[j], v_max[j], h, dec_a, dec_b, dec_c)
            saturated = saturated or sat
            zj, z_mean = advance(zj, u, emf, phi, mean, admittance)
            i_q_sum += z_mean.imag
        z[j], xi[j] = zj, xij
        tau_out[j] = gain[j] * i_q_sum / substeps
        i_q_out[j] = zj.imag
        u_q_out[j] = u.imag
        sat_out[j] = saturated
