"""Computed-torque control: nominal inverse dynamics plus PD.

``tau = Mbar (qddot_d + kd (qdot_d - qdot) + kp (q_d - q)) + Cbar qdot + Gbar + Fbar``.
Gains rule: error dynamics with a double pole at ``-omega``, ``kp = omega^2``, ``kd = 2 omega``;
explicit ``kp`` [1/s^2] / ``kd`` [1/s] override it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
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
from cobot_uk.controllers.compiled import CompiledLaw, LoopBuffers, model_torque
from cobot_uk.controllers.parameter import Parameter
from cobot_uk.dynamics.model import RobotState


@dataclass(frozen=True)
class CTCGains(Gains):
    bandwidth: Gain = 20.0  # omega [rad/s]
    kp: Gain | None = None  # [1/s^2]
    kd: Gain | None = None  # [1/s]

    def __post_init__(self) -> None:
        check_gain("bandwidth", self.bandwidth)
        for name in ("kp", "kd"):
            if getattr(self, name) is not None:
                check_gain(name, getattr(self, name), positive=False)


class ComputedTorqueController(Controller):
    name = "ctc"
    Gains = CTCGains
    search_space = (Parameter("kp", 4.0, 4e6), Parameter("kd", 1.0, 4000.0))

    def __init__(self, context: ControllerContext, gains=None):
        super().__init__(context, gains)
        g, n = self.gains, self.n
        w = per_joint("bandwidth", g.bandwidth, n, positive=True)
        self.kp = per_joint("kp", g.kp, n) if g.kp is not None else w**2
        self.kd = per_joint("kd", g.kd, n) if g.kd is not None else 2.0 * w

    def compute(self, state: RobotState, t: float, task: Constraint) -> np.ndarray:
        ref = joint_reference(self, task, t)
        acc = ref.qddot + self.kd * (ref.qdot - state.qdot) + self.kp * (ref.q - state.q)
        self._tau[:] = state.M @ acc + state.h + state.F
        return self._tau

    def compiled_law(self, task: Constraint, buffers: LoopBuffers, diagnostics) -> CompiledLaw:
        b = buffers
        return CompiledLaw(_ctc_law, (b.q_ref, b.qdot_ref, b.qddot_ref, b.q, b.qdot, b.M, b.h,
                                      b.F, b.tau, self.kp, self.kd, np.zeros(self.n)))  # fmt: skip


@numba.njit(cache=True)
def _ctc_law(
    k, q_ref, qdot_ref, qddot_ref, q, qdot, M, h, F, tau, kp, kd, acc
):  # pragma: no cover - compiled
    """:meth:`ComputedTorqueController.compute` at step ``k``, compiled."""
    for j in range(q.shape[0]):
        acc[j] = qddot_ref[k, j] + kd[j] * (qdot_ref[k, j] - qdot[j]) + kp[j] * (q_ref[k, j] - q[j])
    model_torque(M, acc, h, F, tau)
