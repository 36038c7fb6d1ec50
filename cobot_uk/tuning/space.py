"""What the gain search may change, per controller: named parameters on log-uniform ranges.

Each controller class declares its own ``search_space`` (so a new controller is one module);
this module reads them.

Every range spans two to four decades around the library default, wide enough that the
search, not the range, decides; ranges are the same for every scenario. Each controller's
space holds its standard tools (the references are beside each range): the UK law all of its
gains, sliding mode its boundary layer, adaptive sliding mode its adaptation parameters, PID
its derivative filter.
"""

from __future__ import annotations

import numpy as np

from cobot_uk.controllers.parameter import Parameter
from cobot_uk.errors import UnknownNameError


def spaces() -> dict[str, tuple[Parameter, ...]]:
    """Every registered controller's search space (its class's ``search_space``)."""
    from cobot_uk.controllers import CONTROLLERS

    return {name: cls.search_space for name, cls in CONTROLLERS.items() if cls.search_space}


def space_for(controller: str) -> tuple[Parameter, ...]:
    """The search space of a controller (a registered name or an import path)."""
    from cobot_uk.controllers import controller_class

    cls = controller_class(controller)
    if not cls.search_space:
        raise UnknownNameError("tunable controller", controller, list(spaces()))
    return cls.search_space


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
