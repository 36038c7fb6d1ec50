"""What the gain search may change, per controller: named parameters on log-uniform ranges.

Every range spans two to four decades around the library default, wide enough that the
search, not the range, decides; ranges are the same for every scenario. Each controller's
space holds its standard tools (the references are beside each range): the UK law all of its
gains, sliding mode its boundary layer, adaptive sliding mode its adaptation parameters, PID
its derivative filter.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cobot_uk.errors import UnknownNameError


@dataclass(frozen=True)
class Parameter:
    """A gain searched log-uniformly over ``[low, high]``; ``unset`` is the value in the range
    that stands for a library default of ``None`` (the tool not used)."""

    name: str
    low: float
    high: float
    unset: float | None = None

    def to_unit(self, value: float) -> float:
        v = min(max(float(value), self.low), self.high)
        return (math.log(v) - math.log(self.low)) / (math.log(self.high) - math.log(self.low))

    def from_unit(self, u: float) -> float:
        u = min(max(float(u), 0.0), 1.0)
        return math.exp(math.log(self.low) + u * (math.log(self.high) - math.log(self.low)))


_KAPPA = Parameter("kappa", 2.0, 2000.0)  # constraint rate [1/s]
_ETA = Parameter("eta", 1.0, 3000.0)  # p2 gain [1/s]
# The UK law's own tools (eqs. 29-36): P weights p2 and p3 (with eta free, P only scales p3),
# epsilon is gamma's boundary, eta1 / eta2 the adaptation gain and leakage, iota0 the initial
# bound. Pitilde's order stays at the documented reading [1, ||qdot||, ||qdot||^2].
_UK_ROBUST = (
    Parameter("P", 0.05, 20.0),
    Parameter("epsilon", 1e-3, 10.0),
    Parameter("eta1", 0.1, 3000.0),
    Parameter("eta2", 1e-3, 10.0),
    Parameter("iota0", 1e-3, 100.0),
)
# Sliding mode: lambda (the surface's bandwidth), the switching gain and its boundary layer,
# sat(s / Phi) in place of sgn(s) (J.-J. E. Slotine, W. Li, Applied Nonlinear Control, 1991,
# sec. 7.3); 1e-5 rad/s is below one count of the velocity estimate, i.e. the sign function.
_SMC = (
    Parameter("bandwidth", 2.0, 2000.0),
    Parameter("K", 0.1, 3000.0),
    Parameter("boundary_layer", 1e-5, 10.0),
)

SPACES: dict[str, tuple[Parameter, ...]] = {
    "uk-p1": (_KAPPA,),
    "uk-p1p2": (_KAPPA, _ETA),  # P = 1: with A = I only eta / P acts in p2
    "uk-arc": (_KAPPA, _ETA, *_UK_ROBUST),
    # the variant adds the largest slope of p3 inside its widened layer [1/s]
    "uk-arc-bl": (_KAPPA, _ETA, *_UK_ROBUST, Parameter("slope", 1.0, 1e4)),
    # PID with the derivative's low-pass (K. J. Astrom, T. Hagglund, Advanced PID Control, 2006,
    # sec. 3.3); 450 Hz, near the 500 Hz Nyquist limit of the 1 kHz loop, is practically no filter
    "pid": (
        Parameter("kp", 5.0, 5e6),  # [N m / rad]
        Parameter("ki", 5.0, 5e8),  # [N m / (rad s)]
        Parameter("kd", 0.1, 5e4),  # [N m s / rad]
        Parameter("derivative_filter_hz", 1.0, 450.0, unset=450.0),
    ),
    "smc": _SMC,
    # adaptive sliding mode (Plestan et al. 2010): initial gain K, adaptation rate gamma, the
    # vicinity mu where the gain shrinks, its floor K_min, and the same boundary layer
    "asmc": (
        *_SMC,
        Parameter("gamma", 0.1, 3000.0),
        Parameter("mu", 1e-3, 1.0),
        Parameter("K_min", 1e-3, 100.0),
    ),
    "ctc": (Parameter("kp", 4.0, 4e6), Parameter("kd", 1.0, 4000.0)),
    # operational space: the same PD in the task's coordinates (O. Khatib 1987)
    "osc": (Parameter("kp", 4.0, 4e6), Parameter("kd", 1.0, 4000.0)),
}


def space_for(controller: str) -> tuple[Parameter, ...]:
    if controller not in SPACES:
        raise UnknownNameError("tunable controller", controller, list(SPACES))
    return SPACES[controller]


def start_point(controller: str, sim) -> dict[str, float]:
    """The library default of a built simulation, expressed in the search parameters."""
    ctrl = sim.controller
    gains = sim.effective_gains()
    out = {}
    for p in space_for(controller):
        value = gains.get(p.name)
        if value is None and hasattr(ctrl, p.name):  # rule-derived (pid/ctc kp, ki, kd)
            value = float(np.atleast_1d(getattr(ctrl, p.name))[0])
        if value is None:  # the tool is off by default
            value = p.unset
        out[p.name] = float(np.atleast_1d(value)[0])
    return out


def to_gains(controller: str, unit: np.ndarray) -> dict[str, float]:
    return {
        p.name: float(f"{p.from_unit(u):.4g}")
        for p, u in zip(space_for(controller), unit, strict=True)
    }


def to_unit(controller: str, gains: dict[str, float]) -> np.ndarray:
    return np.array([p.to_unit(gains[p.name]) for p in space_for(controller)])
