"""Controllers by name. Adding one: a module, a line in ``CONTROLLERS``, a test."""

from __future__ import annotations

import inspect
from collections.abc import Mapping
from typing import Any

from cobot_uk.controllers.adaptive_sliding_mode import AdaptiveSlidingModeController
from cobot_uk.controllers.base import Controller, ControllerContext, Gains, check_recordable
from cobot_uk.controllers.compiled import CompiledLaw, LoopBuffers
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
from cobot_uk.errors import InvalidParameterError, ScenarioError, UnknownNameError
from cobot_uk.imports import is_import_path, load_object, user_code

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
    """The controller registered as ``name``, or a user's class by import path
    (``"package.module:Class"``, a :class:`Controller` subclass with ``name`` and ``Gains``)."""
    if name in CONTROLLERS:
        return CONTROLLERS[name]
    if not is_import_path(name):
        raise UnknownNameError("controller", name, list(CONTROLLERS))
    cls = load_object(name, "controller")
    if not (isinstance(cls, type) and issubclass(cls, Controller)):
        raise ScenarioError(
            f"controller {name!r}: {cls!r} is not a subclass of cobot_uk.controllers.Controller"
        )
    for attr in ("name", "Gains"):
        if not hasattr(cls, attr):
            raise ScenarioError(f"controller {name!r}: the class must set {attr!r}")
    if not (isinstance(cls.Gains, type) and issubclass(cls.Gains, Gains)):
        raise ScenarioError(
            f"controller {name!r}: its Gains must be a subclass of cobot_uk.controllers.Gains"
        )
    if inspect.isabstract(cls):
        missing = ", ".join(sorted(cls.__abstractmethods__))
        raise ScenarioError(
            f"controller {name!r}: {cls.__qualname__} does not define {missing} (a Controller "
            "implements compute(state, t, task), the joint torque [N m] of each step)"
        )
    return cls


def make_controller(
    name: str, context: ControllerContext, gains: Mapping[str, Any] | Gains | None = None
) -> Controller:
    """Build the controller registered as ``name``; an error in its gains names
    ``controllers.NAME``."""
    cls = controller_class(name)
    try:
        if name in CONTROLLERS:
            return cls(context, gains)
        # a user's class: its own code failing is bad input, named with its line
        with user_code(f"controller {name!r}", f"{cls.__qualname__}(context, gains)"):
            ctrl = cls(context, gains)
        if not isinstance(getattr(ctrl, "gains", None), Gains) or not hasattr(ctrl, "context"):
            raise InvalidParameterError(
                f"controllers.{name}: its __init__ did not call super().__init__(context, "
                "gains) (the controller has no gains, context or joint count); call it first"
            )
        check_recordable(name, ctrl.gains.as_dict())  # what a run records, checked now
        return ctrl
    except InvalidParameterError as exc:
        if str(exc).startswith(f"controllers.{name}"):
            raise
        raise InvalidParameterError(f"controllers.{name}: {exc}") from exc


__all__ = [
    "CONTROLLERS",
    "CompiledLaw",
    "Controller",
    "ControllerContext",
    "Gains",
    "LoopBuffers",
    "controller_class",
    "make_controller",
]
