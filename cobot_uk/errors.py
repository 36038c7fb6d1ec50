"""Exceptions raised by cobot_uk.

Every error the package raises on purpose derives from :class:`CobotUKError`, so a caller can
catch the package's errors without catching unrelated ones.
"""

from __future__ import annotations

from typing import Any


class CobotUKError(Exception):
    """Base class of every error raised by cobot_uk."""


class InvalidParameterError(CobotUKError, ValueError):
    """A parameter is of the wrong type, not finite, or physically impossible."""


class ScenarioError(CobotUKError, ValueError):
    """A scenario file or a command-line value is malformed."""


class UnknownNameError(CobotUKError, ValueError):
    """A name (robot, controller, task, frame, ...) is not registered."""

    def __init__(self, kind: str, name: str, available: list[str] | tuple[str, ...]):
        self.kind = kind
        self.name = name
        self.available = tuple(sorted(available))
        super().__init__(f"unknown {kind} {name!r}; available: {', '.join(self.available)}")


class ModelError(CobotUKError):
    """A robot model could not be built or the two model back-ends disagree."""


class SimulationDivergedError(CobotUKError, RuntimeError):
    """The simulated state became non-finite or absurd.

    ``result`` holds what was logged up to (and including) the step that diverged, so nothing is
    lost: the caller can still write the log.
    """

    def __init__(self, message: str, result: Any = None):
        super().__init__(message)
        self.result = result


class SingularityWarning(UserWarning):
    """A task's constraint rows lost rank (a singular configuration); the controller damps
    the weak directions and goes on."""
