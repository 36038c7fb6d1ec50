"""What the gain search may change, per controller: named parameters on log-uniform ranges.

Every range spans two to four decades around the library default, wide enough that the
search, not the range, decides; ranges are the same for every scenario.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cobot_uk.errors import UnknownNameError


@dataclass(frozen=True)
class Parameter:
    name: str
    low: float
    high: float

    def to_unit(self, value: float) -> float:
        v = min(max(float(value), self.low), self.high)
        return (math.log(v) - math.log(self.low)) / (math.log(self.high) - math.log(self.low))

    def from_unit(self, u: float) -> float:
        u = min(max(float(u), 0.0), 1.0)
        return math.exp(math.log(self.low) + u * (math.log(self.high) - math.log(self.low)))


_KAPPA = Parameter("kappa", 2.0, 2000.0)  # constraint rate [1/s]
_ETA = Parameter("eta", 1.0, 3000.0)  # p2 gain [1/s]

SPACES: dict[str, tuple[Parameter, ...]] = {
    "uk-p1": (_KAPPA,),
    "uk-p1p2": (_KAPPA, _ETA),
    "uk-arc": (
        _KAPPA,
        _ETA,
        Parameter("epsilon", 1e-3, 10.0),
        Parameter("eta1", 0.1, 3000.0),
        Parameter("eta2", 1e-3, 10.0),
    ),
    "pid": (
        Parameter("kp", 5.0, 5e6),  # [N m / rad]
        Parameter("ki", 5.0, 5e8),  # [N m / (rad s)]
        Parameter("kd", 0.1, 5e4),  # [N m s / rad]
    ),
    "smc": (Parameter("bandwidth", 2.0, 2000.0), Parameter("K", 0.1, 3000.0)),
    "asmc": (
        Parameter("bandwidth", 2.0, 2000.0),
        Parameter("K", 0.1, 1000.0),
        Parameter("gamma", 0.1, 3000.0),
        Parameter("mu", 1e-3, 1.0),
    ),
    "ctc": (Parameter("kp", 4.0, 4e6), Parameter("kd", 1.0, 4000.0)),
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
        out[p.name] = float(np.atleast_1d(value)[0])
    return out


def to_gains(controller: str, unit: np.ndarray) -> dict[str, float]:
    return {
        p.name: float(f"{p.from_unit(u):.4g}")
        for p, u in zip(space_for(controller), unit, strict=True)
    }


def to_unit(controller: str, gains: dict[str, float]) -> np.ndarray:
    return np.array([p.to_unit(gains[p.name]) for p in space_for(controller)])
