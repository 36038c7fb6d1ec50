"""Controllers by name. Adding one: a module, a line in ``CONTROLLERS``, a test."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from cobot_uk.controllers.adaptive_sliding_mode import AdaptiveSlidingModeController
from cobot_uk.controllers.base import Controller, ControllerContext, Gains
from cobot_uk.controllers.computed_torque import ComputedTorqueController
from cobot_uk.controllers.operational_space import OperationalSpaceController
from cobot_uk.controllers.pid import PIDController
from cobot_uk.controllers.sliding_mode import SlidingModeController
from cobot_uk.controllers.udwadia_kalaba import (
    UdwadiaKalabaController,
    UKBoundaryLayerController,
    UKP1Controller,
    UKP1P2Controller,
)
from cobot_uk.errors import UnknownNameError

CONTROLLERS: dict[str, type[Controller]] = {
    cls.name: cls
    for cls in (
        UdwadiaKalabaController,
        UKP1Controller,
        UKP1P2Controller,
        UKBoundaryLayerController,
        PIDController,
        SlidingModeController,
        AdaptiveSlidingModeController,
        ComputedTorqueController,
        OperationalSpaceController,
    )
}


def controller_class(name: str) -> type[Controller]:
    if name not in CONTROLLERS:
        raise UnknownNameError("controller", name, list(CONTROLLERS))
    return CONTROLLERS[name]


def make_controller(
    name: str, context: ControllerContext, gains: Mapping[str, Any] | Gains | None = None
) -> Controller:
    """Build the controller registered as ``name``."""
    return controller_class(name)(context, gains)


__all__ = [
    "CONTROLLERS",
    "Controller",
    "ControllerContext",
    "Gains",
    "controller_class",
    "make_controller",
]
