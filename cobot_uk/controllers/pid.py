"""Independent-joint PID with conditional-integration anti-windup.

``tau_i = kp_i e_i + ki_i int e_i dt + kd_i (qdot_d,i - qdot_i)``, ``e = q_d - q``: no model.
Gains rule (shared with the other controllers through one bandwidth ``omega``): a triple pole
at ``-omega`` for the nominal joint inertia ``J_i`` (diagonal of Mbar at the initial posture),
``J s^3 + kd s^2 + kp s + ki = J (s + omega)^3``, i.e. ``kp = 3 J omega^2``,
``ki = J omega^3``, ``kd = 3 J omega``. Explicit ``kp``/``ki``/``kd`` override the rule.
Anti-windup: the integrator holds while the command is beyond the joint's torque limit and the
error would push it further.

Derivative filter: the velocity the controller sees is a differenced, quantised encoder
reading, so industrial PIDs low-pass the derivative term (K. J. Astrom, T. Hagglund, *Advanced
PID Control*, ISA 2006, sec. 3.3: a first-order filter, typically of time constant ``Td / N``
with ``N`` from 2 to 20). ``derivative_filter_hz`` sets its cutoff (discretised exactly at the
control period); ``None`` (the default) uses the velocity estimate as it is.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from cobot_uk import validation as v
from cobot_uk.constraints.base import Constraint
from cobot_uk.controllers.base import (
    Controller,
    ControllerContext,
    Gain,
    Gains,
    check_gain,
    joint_reference,
    per_joint,
)
from cobot_uk.controllers.compiled import CompiledLaw, LoopBuffers, sign
from cobot_uk.controllers.parameter import Parameter
from cobot_uk.dynamics.model import RobotState


@dataclass(frozen=True)
class PIDGains(Gains):
    bandwidth: Gain = 20.0  # omega [rad/s]
    kp: Gain | None = None  # [N m / rad]
    ki: Gain | None = None  # [N m / (rad s)]
    kd: Gain | None = None  # [N m s / rad]
    derivative_filter_hz: float | None = None  # cutoff of the derivative's low-pass [Hz]

    def __post_init__(self) -> None:
        check_gain("bandwidth", self.bandwidth)
        for name in ("kp", "ki", "kd"):
            if getattr(self, name) is not None:
                check_gain(name, getattr(self, name), positive=False)
        if self.derivative_filter_hz is not None:
            v.positive("derivative_filter_hz", self.derivative_filter_hz)


class PIDController(Controller):
    name = "pid"
    Gains = PIDGains
    # the derivative's low-pass (K. J. Astrom, T. Hagglund, Advanced PID Control, 2006, sec.
    # 3.3); 450 Hz, near the 500 Hz Nyquist limit of the 1 kHz loop, is practically no filter
    search_space = (
        Parameter("kp", 5.0, 5e6),  # [N m / rad]
        Parameter("ki", 5.0, 5e8),  # [N m / (rad s)]
        Parameter("kd", 0.1, 5e4),  # [N m s / rad]
        Parameter("derivative_filter_hz", 1.0, 450.0, unset=450.0),
    )

    def __init__(self, context: ControllerContext, gains=None):
        super().__init__(context, gains)
        g, n = self.gains, self.n
        w = per_joint("bandwidth", g.bandwidth, n, positive=True)
        J = context.inertia
        self.kp = per_joint("kp", g.kp, n) if g.kp is not None else 3.0 * J * w**2
        self.ki = per_joint("ki", g.ki, n) if g.ki is not None else J * w**3
        self.kd = per_joint("kd", g.kd, n) if g.kd is not None else 3.0 * J * w
        self.integral = np.zeros(n)
        self.limit = context.torque_limit
        f = g.derivative_filter_hz
        self.alpha = 0.0 if f is None else math.exp(-2.0 * math.pi * f * self.dt)
        self.de = np.zeros(n)  # (filtered) derivative of the error [rad/s]
        self._fresh = np.ones(1, dtype=bool)  # the derivative filter starts on its input

    def reset(self) -> None:
        self.integral[:] = 0.0
        self._fresh[0] = True

    def compute(self, state: RobotState, t: float, task: Constraint) -> np.ndarray:
        ref = joint_reference(self, task, t)
        e = ref.q - state.q
        de = self.de
        if self._fresh[0] or self.alpha == 0.0:  # the filter starts on its input (no kick)
            np.subtract(ref.qdot, state.qdot, out=de)
            self._fresh[0] = False
        else:
            de *= self.alpha
            de += (1.0 - self.alpha) * (ref.qdot - state.qdot)
        tau = self._tau
        tau[:] = self.kp * e + self.ki * self.integral + self.kd * de
        # conditional integration: hold where saturated and the error drives further out
        winding = (np.abs(tau) >= self.limit) & (np.sign(e) == np.sign(tau))
        self.integral += np.where(winding, 0.0, e * self.dt)
        return tau

    def compiled_law(self, task: Constraint, buffers: LoopBuffers, diagnostics) -> CompiledLaw:
        b = buffers
        return CompiledLaw(_pid_law, (b.q_ref, b.qdot_ref, b.q, b.qdot, b.tau, self.kp, self.ki,
                                      self.kd, self.limit, self.alpha, self.dt, self.integral,
                                      self.de, self._fresh))  # fmt: skip


@numba.njit(cache=True)
def _pid_law(
    k, q_ref, qdot_ref, q, qdot, tau, kp, ki, kd, limit, alpha, dt, integral, de, fresh
):  # pragma: no cover - compiled
    """:meth:`PIDController.compute` at step ``k``, compiled (the same arithmetic)."""
    start = fresh[0] or alpha == 0.0
    fresh[0] = False
    for j in range(q.shape[0]):
        e = q_ref[k, j] - q[j]
        if start:
            de[j] = qdot_ref[k, j] - qdot[j]
        else:
            de[j] = de[j] * alpha + (1.0 - alpha) * (qdot_ref[k, j] - qdot[j])
        t = kp[j] * e + ki[j] * integral[j] + kd[j] * de[j]
        tau[j] = t
        if not (abs(t) >= limit[j] and sign(e) == sign(t)):
            integral[j] += e * dt
