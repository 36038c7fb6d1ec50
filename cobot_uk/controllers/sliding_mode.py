"""Sliding-mode control: nominal equivalent control plus a switching term.

Sliding variable ``s = (qdot_d - qdot) + lam (q_d - q)``;
``tau = Mbar (qddot_d + lam (qdot_d - qdot) + K sgn(s)) + Cbar qdot + Gbar + Fbar``
(equivalent control on the nominal model, switching gain ``K`` in acceleration units so one
value fits every joint). ``boundary_layer = 0`` (the default) is the textbook discontinuous
sign; a positive value replaces ``sgn(s)`` by ``sat(s / boundary_layer)``.
Gains rule: ``lam = omega``.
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
from cobot_uk.controllers.compiled import CompiledLaw, LoopBuffers, model_torque, sign
from cobot_uk.controllers.parameter import Parameter
from cobot_uk.dynamics.model import RobotState


@dataclass(frozen=True)
class SMCGains(Gains):
    bandwidth: Gain = 20.0  # lam = omega [1/s]
    K: Gain = 10.0  # switching gain [rad/s^2]
    boundary_layer: Gain = 0.0  # [rad/s]; 0 = sign function

    def __post_init__(self) -> None:
        check_gain("bandwidth", self.bandwidth)
        check_gain("K", self.K, positive=False)
        check_gain("boundary_layer", self.boundary_layer, positive=False)


def switching(s: np.ndarray, width: np.ndarray) -> np.ndarray:
    """``sgn(s)`` where ``width == 0``, ``sat(s / width)`` elsewhere."""
    safe = np.where(width > 0, width, 1.0)
    return np.where(width > 0, np.clip(s / safe, -1.0, 1.0), np.sign(s))


# lambda (the surface's bandwidth), the switching gain and its boundary layer, sat(s / Phi) in
# place of sgn(s) (J.-J. E. Slotine, W. Li, Applied Nonlinear Control, 1991, sec. 7.3); 1e-5
# rad/s is below one count of the velocity estimate, i.e. the sign function
SMC_SPACE = (
    Parameter("bandwidth", 2.0, 2000.0),
    Parameter("K", 0.1, 3000.0),
    Parameter("boundary_layer", 1e-5, 10.0),
)


class SlidingModeController(Controller):
    name = "smc"
    Gains = SMCGains
    compiled_reproduces = ("compute", "switching_gain")
    search_space = SMC_SPACE

    def __init__(self, context: ControllerContext, gains=None):
        super().__init__(context, gains)
        g = self.gains
        self.lam = per_joint("bandwidth", g.bandwidth, self.n, positive=True)
        self.K = per_joint("K", g.K, self.n)
        self.width = per_joint("boundary_layer", g.boundary_layer, self.n)
        self.s = np.zeros(self.n)

    def switching_gain(self, s: np.ndarray) -> np.ndarray:
        return self.K

    def compute(self, state: RobotState, t: float, task: Constraint) -> np.ndarray:
        ref = joint_reference(self, task, t)
        ed = ref.qdot - state.qdot
        self.s[:] = ed + self.lam * (ref.q - state.q)
        acc = (
            ref.qddot + self.lam * ed + self.switching_gain(self.s) * switching(self.s, self.width)
        )
        self._tau[:] = state.M @ acc + state.h + state.F
        return self._tau

    def diagnostics(self) -> dict[str, np.ndarray]:
        return {"s": self.s}

    def diagnostic_sizes(self, task: Constraint) -> dict[str, int]:
        return {"s": self.n}

    def diagnostic_units(self, task: Constraint) -> dict[str, str]:
        return {"s": "rad/s"}

    def compiled_law(self, task: Constraint, buffers: LoopBuffers, diagnostics) -> CompiledLaw:
        return _smc_compiled(self, buffers, diagnostics, adaptive=False)


def _smc_compiled(ctrl, b: LoopBuffers, diagnostics, adaptive: bool) -> CompiledLaw:
    """The compiled law of ``smc`` (``adaptive = False``) or ``asmc``."""
    if adaptive:
        K, extra = ctrl.K_hat, (ctrl.gamma, ctrl.mu, ctrl.K_min, diagnostics["K"])
    else:
        K, extra = ctrl.K, (ctrl.K, ctrl.K, ctrl.K, np.zeros((0, ctrl.n)))
    return CompiledLaw(_smc_law, (b.q_ref, b.qdot_ref, b.qddot_ref, b.q, b.qdot, b.M, b.h, b.F,
                                  b.tau, ctrl.lam, K, ctrl.width, ctrl.s, np.zeros(ctrl.n),
                                  diagnostics["s"], adaptive, ctrl.dt, *extra))  # fmt: skip


@numba.njit(cache=True)
def _smc_law(
    k,
    q_ref,
    qdot_ref,
    qddot_ref,
    q,
    qdot,
    M,
    h,
    F,
    tau,
    lam,
    K,
    width,
    s,
    acc,
    s_log,
    adaptive,
    dt,
    gamma,
    mu,
    K_min,
    K_log,
):  # pragma: no cover - compiled
    """:meth:`SlidingModeController.compute` at step ``k`` (and the adaptive gain of
    ``asmc`` where ``adaptive``), compiled."""
    for j in range(q.shape[0]):
        ed = qdot_ref[k, j] - qdot[j]
        s[j] = ed + lam[j] * (q_ref[k, j] - q[j])
        sw = min(max(s[j] / width[j], -1.0), 1.0) if width[j] > 0 else sign(s[j])
        gain = K[j]
        if adaptive:
            a = abs(s[j])
            K[j] += dt * gamma[j] * a * sign(a - mu[j])
            if K[j] < K_min[j]:
                K[j] = K_min[j]
            K_log[k, j] = K[j]
        acc[j] = qddot_ref[k, j] + lam[j] * ed + gain * sw
        s_log[k, j] = s[j]
    model_torque(M, acc, h, F, tau)
