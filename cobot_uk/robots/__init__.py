"""Robots by name: each builder returns a :class:`RobotDescription`."""

from __future__ import annotations

import inspect
from collections.abc import Callable
from typing import Any

from cobot_uk.errors import ScenarioError, UnknownNameError
from cobot_uk.robots.arms import panda, ur5
from cobot_uk.robots.description import RobotDescription, check_within_limits
from cobot_uk.robots.joint_module import joint_module_robot

ROBOTS: dict[str, Callable[..., RobotDescription]] = {
    "joint_module": joint_module_robot,
    "panda": panda,
    "ur5": ur5,
}


def load_robot(name: str, **options: Any) -> RobotDescription:
    """Build the robot registered as ``name`` (options are passed to its builder)."""
    if name not in ROBOTS:
        raise UnknownNameError("robot", name, list(ROBOTS))
    builder = ROBOTS[name]
    allowed = list(inspect.signature(builder).parameters)
    unknown = sorted(set(options) - set(allowed))
    if unknown:
        raise ScenarioError(
            f"unknown key(s) {', '.join(map(repr, unknown))} in robot.options of {name!r}; "
            f"allowed: {', '.join(allowed)}"
        )
    return builder(**options)


__all__ = ["ROBOTS", "RobotDescription", "check_within_limits", "load_robot"]
