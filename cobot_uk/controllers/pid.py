"""Independent-joint PID with conditional-integration anti-windup.

``tau_i = kp_i e_i + ki_i int e_i dt + kd_i (qdot_d,i - qdot_i)``, ``e = q_d - q``: no model.
Gains rule (shared with the other controllers through one bandwidth ``omega``): a triple pole
at ``-omega`` for the nominal joint inertia ``J_i`` (diagonal of Mbar at the initial posture),
``J s^3 + kd s^2 + kp s + ki = J (s + omega)^3``, i.e. ``kp = 3 J omega^2``,
``ki = J omega^3``, ``kd = 3 J omega``. Explicit ``kp``/``ki``/``kd`` override the rule.
Anti-windup: the integrator holds while the command is beyond the joint's torque limit and the
error would push it further.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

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
from cobot_uk.dynamics.model import RobotState


@dataclass(frozen=True)
class PIDGains(Gains):
    bandwidth: Gain = 20.0  # omega [rad/s]
    kp: Gain | None = None  # [N m / rad]
    ki: Gain | None = None  # [N m / (rad s)]
    kd: Gain | None = None  # [N m s / rad]

    def __post_init__(self) -> None:
        check_gain("bandwidth", self.bandwidth)
        for name in ("kp", "ki", "kd"):
            if getattr(self, name) is not None:
                check_gain(name, getattr(self, name), positive=False)


class PIDController(Controller):
    name = "pid"
    Gains = PIDGains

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

    def reset(self) -> None:
        self.integral[:] = 0.0

    def compute(self, state: RobotState, t: float, task: Constraint) -> np.ndarray:
        ref = joint_reference(self, task, t)
        e = ref.q - state.q
        tau = self._tau
        tau[:] = self.kp * e + self.ki * self.integral + self.kd * (ref.qdot - state.qdot)
        # conditional integration: hold where saturated and the error drives further out
        winding = (np.abs(tau) >= self.limit) & (np.sign(e) == np.sign(tau))
        self.integral += np.where(winding, 0.0, e * self.dt)
        return tau
