"""Computed-torque control: nominal inverse dynamics plus PD.

``tau = Mbar (qddot_d + kd (qdot_d - qdot) + kp (q_d - q)) + Cbar qdot + Gbar + Fbar``.
Gains rule: error dynamics with a double pole at ``-omega``, ``kp = omega^2``, ``kd = 2 omega``.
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
class CTCGains(Gains):
    bandwidth: Gain = 20.0  # omega [rad/s]

    def __post_init__(self) -> None:
        check_gain("bandwidth", self.bandwidth)


class ComputedTorqueController(Controller):
    name = "ctc"
    Gains = CTCGains

    def __init__(self, context: ControllerContext, gains=None):
        super().__init__(context, gains)
        w = per_joint("bandwidth", self.gains.bandwidth, self.n, positive=True)
        self.kp, self.kd = w**2, 2.0 * w

    def compute(self, state: RobotState, t: float, task: Constraint) -> np.ndarray:
        ref = joint_reference(self, task, t)
        acc = ref.qddot + self.kd * (ref.qdot - state.qdot) + self.kp * (ref.q - state.q)
        self._tau[:] = state.M @ acc + state.h + state.F
        return self._tau
