"""Adaptive sliding-mode control: the switching gain adapts (Plestan et al., 2010 form).

As :mod:`sliding_mode`, with a per-joint gain ``K_i`` that grows while the joint is outside a
vicinity ``mu`` of the surface and shrinks inside it:
``dK_i/dt = gamma |s_i| sgn(|s_i| - mu)``, ``K_i >= K_min``. (F. Plestan, Y. Shtessel,
V. Bregeault, A. Poznyak, "New methodologies for adaptive sliding mode control", Int. J.
Control 83(9), 2010.) Gains rule: ``lam = omega``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cobot_uk.controllers.base import ControllerContext, Gain, check_gain, per_joint
from cobot_uk.controllers.compiled import CompiledLaw, LoopBuffers
from cobot_uk.controllers.parameter import Parameter
from cobot_uk.controllers.sliding_mode import (
    SMC_SPACE,
    SlidingModeController,
    SMCGains,
    _smc_compiled,
)


@dataclass(frozen=True)
class ASMCGains(SMCGains):
    K: Gain = 1.0  # initial switching gain [rad/s^2]
    gamma: Gain = 20.0  # adaptation rate [rad/s^2 per (rad/s) per s]
    mu: Gain = 0.05  # vicinity of the surface [rad/s]; must exceed the discrete chattering K dt
    K_min: Gain = 0.1  # lower bound of the gain [rad/s^2]

    def __post_init__(self) -> None:
        super().__post_init__()
        check_gain("gamma", self.gamma, positive=False)
        check_gain("mu", self.mu)
        check_gain("K_min", self.K_min, positive=False)


class AdaptiveSlidingModeController(SlidingModeController):
    name = "asmc"
    Gains = ASMCGains
    # initial gain K, adaptation rate gamma, the vicinity mu where the gain shrinks, its floor
    # K_min (Plestan et al. 2010), and the sliding-mode boundary layer
    search_space = (
        *SMC_SPACE,
        Parameter("gamma", 0.1, 3000.0),
        Parameter("mu", 1e-3, 1.0),
        Parameter("K_min", 1e-3, 100.0),
    )

    def __init__(self, context: ControllerContext, gains=None):
        super().__init__(context, gains)
        g = self.gains
        self.K0 = self.K.copy()
        self.gamma = per_joint("gamma", g.gamma, self.n)
        self.mu = per_joint("mu", g.mu, self.n, positive=True)
        self.K_min = per_joint("K_min", g.K_min, self.n)
        self.K_hat = np.maximum(self.K0, self.K_min)

    def reset(self) -> None:
        self.K_hat[:] = np.maximum(self.K0, self.K_min)

    def switching_gain(self, s: np.ndarray) -> np.ndarray:
        K = self.K_hat.copy()
        a = np.abs(s)
        self.K_hat += self.dt * self.gamma * a * np.sign(a - self.mu)
        np.maximum(self.K_hat, self.K_min, out=self.K_hat)
        return K

    def diagnostics(self) -> dict[str, np.ndarray]:
        return {"s": self.s, "K": self.K_hat}

    def diagnostic_sizes(self, task) -> dict[str, int]:
        return {"s": self.n, "K": self.n}

    def diagnostic_units(self, task) -> dict[str, str]:
        return {"s": "rad/s", "K": "rad/s^2"}  # the switching gain, in acceleration units

    def compiled_law(self, task, buffers: LoopBuffers, diagnostics) -> CompiledLaw:
        return _smc_compiled(self, buffers, diagnostics, adaptive=True)
