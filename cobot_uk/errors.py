"""Exceptions raised by cobot_uk.

Every error the package raises on purpose derives from :class:`CobotUKError`, so a caller can
catch the package's errors without catching unrelated ones.

Every :class:`CobotUKError` pickles as itself, whatever its ``__init__`` takes (an
``UnknownNameError(kind, name, available)`` included): the base class keeps the arguments it was
built with and rebuilds the error from them, then restores its attributes. So an error raised
in a worker process (``run_campaign``'s 'process' and 'ray' engines) reaches the caller with its
own type, message and attributes; a subclass of one's own gets this without doing anything.
"""

from __future__ import annotations

import contextlib
import inspect
import os
import sys
import traceback
from typing import Any


def _rebuild(cls: type, args: tuple, kwargs: dict[str, Any]) -> BaseException:
    return cls(*args, **kwargs)


class CobotUKError(Exception):
    """Base class of every error raised by cobot_uk."""

    def __new__(cls, *args: Any, **kwargs: Any):
        self = super().__new__(cls, *args)
        self._init_args = (args, kwargs)  # what __reduce__ rebuilds the error from
        return self

    def __reduce__(self):
        args, kwargs = self.__dict__.get("_init_args", (self.args, {}))
        state = {k: v for k, v in self.__dict__.items() if k != "_init_args"}
        return (_rebuild, (type(self), args, kwargs), state)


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


class ControllerError(CobotUKError, RuntimeError):
    """A controller's own code failed during a run: its ``reset``, ``compute`` or
    ``diagnostics`` raised, or ``compute`` returned something that is not a joint torque
    command. A failed run, reported as a divergence is (:class:`SimulationDivergedError`):
    ``result`` holds the log of the steps that finished, ``where`` the line that raised
    ("file:line in function"; empty for a wrong command) and ``traceback`` the exception's
    traceback as text.
    """

    def __init__(self, message: str, result: Any = None, where: str = "", traceback: str = ""):
        super().__init__(message)
        self.result = result
        self.where = where
        self.traceback = traceback


class PackageBugError(ControllerError):
    """cobot_uk's own code failed during a run (a built-in controller's, the runner's): not a
    failed run of the user's input, which is never recorded as one, but a bug to report; the
    campaign stops, its finished runs kept."""


class ViewerUnavailableError(CobotUKError, RuntimeError):
    """The live meshcat viewer could not be started or reached in time, or stopped answering.

    ``zmq_url`` is the server's address (None when a server of our own failed to start).
    """

    def __init__(self, message: str, zmq_url: str | None = None):
        super().__init__(message)
        self.zmq_url = zmq_url


class WorkerError(CobotUKError, RuntimeError):
    """An exception raised in a worker process that could not be sent back as itself (it does
    not pickle); ``type_name`` and ``message`` are the original's, ``remote_traceback`` its
    traceback as text."""

    def __init__(self, type_name: str, message: str, remote_traceback: str = ""):
        super().__init__(f"{type_name}: {message}" if message else type_name)
        self.type_name = type_name
        self.message = message
        self.remote_traceback = remote_traceback


class SingularityWarning(UserWarning):
    """A task's constraint rows lost rank (a singular configuration); the controller damps
    the weak directions and goes on."""


ONE_LINE_CHARS = 300


def short_repr(obj: object, limit: int = 60) -> str:
    """``repr(obj)``, cut to ``limit`` characters ending "..." where longer; empty where the
    object's ``__repr__`` fails (a user's object)."""
    try:
        text = repr(obj)
    except Exception:
        return ""
    return text if len(text) <= limit else text[: limit - 3] + "..."


def described(obj: object) -> str:
    """``obj`` in a message: its :func:`short_repr`, else its type ("a Thing")."""
    return short_repr(obj) or f"a {type(obj).__qualname__}"


def message_of(exc: BaseException) -> str:
    """``str(exc)``, or, where that raises (a user's exception whose ``__str__`` fails, or
    returns something other than a string), a stand-in that says so: a message about a
    failure is made without calling anything that can fail again."""
    try:
        text = str(exc)
    except KeyboardInterrupt:
        raise
    except BaseException:  # the user's __str__, whatever it raises (SystemExit too)
        return f"(its message could not be made: {type(exc).__name__}.__str__ failed)"
    return text


def one_line(exc: BaseException, limit: int = ONE_LINE_CHARS) -> str:
    """``exc`` in one line, "Type: message": its message's whitespace (newlines included)
    collapsed, cut to ``limit`` characters ending "..." where longer, "(no message)" where it
    has none. The one form every message that quotes an exception uses."""
    text = " ".join(message_of(exc).split()) or "(no message)"
    if len(text) > limit:
        text = text[: limit - 3] + "..."
    return f"{type(exc).__name__}: {text}"


_PACKAGE_DIR = os.path.dirname(os.path.realpath(__file__))


def _in_package(path: str) -> bool:
    return os.path.realpath(path).startswith(_PACKAGE_DIR + os.sep)


def _is_packages(cls: type) -> bool:
    """Whether ``cls`` is a class of the package's own: its module is one of cobot_uk's and
    holds it by its name (a class made by ``type()`` takes the module of the code that made it,
    ``abc`` under ``ABCMeta``: a user's factory's class is not taken for the package's)."""
    module_name = getattr(cls, "__module__", "") or ""
    if module_name.partition(".")[0] != "cobot_uk":
        return False
    qualname = getattr(cls, "__qualname__", "")
    if "<locals>" in qualname:  # made in one of the package's functions: by its own code alone
        return all(_in_package(f.__code__.co_filename) for f in _functions(cls))
    found: Any = sys.modules.get(module_name)
    for part in qualname.split("."):
        found = getattr(found, part, None)
    return found is cls


def _functions(cls: type) -> list[Any]:
    """The functions ``cls`` defines itself (methods, static and class methods, properties'
    accessors), unwrapped."""
    out = []
    for value in vars(cls).values():
        if isinstance(value, (staticmethod, classmethod)):
            value = value.__func__
        items = (value.fget, value.fset, value.fdel) if isinstance(value, property) else (value,)
        out.extend(inspect.unwrap(f) for f in items if inspect.isfunction(f))
    return out


def users_files(owner: type | None) -> frozenset[str]:
    """The files of a user's class ``owner`` (:func:`is_users`) and of the user's classes it
    derives from (those before the first of the package's in its MRO): the modules that hold
    them and those of the functions they define (a closure made in a factory included); none
    for the package's own."""
    if owner is None or not is_users(owner):
        return frozenset()
    files = set()
    for cls in owner.__mro__:
        if _is_packages(cls):  # the user's classes come first; the package's bases then
            break
        with contextlib.suppress(TypeError, OSError):
            module = sys.modules.get(cls.__module__)
            if module is not None and getattr(module, cls.__qualname__, None) is cls:
                files.add(os.path.realpath(inspect.getfile(cls)))
        files.update(os.path.realpath(f.__code__.co_filename) for f in _functions(cls))
    return frozenset(f for f in files if not _in_package(f) and not f.startswith("<"))


def is_users(owner: type | None) -> bool:
    """Whether ``owner`` (a controller's or a constraint's class) is a user's: any class not
    of the package's own (:func:`_is_packages`), wherever and however it was made (by
    ``type()`` in a factory too). A user's controller that fails in any of its methods is the
    user's run failing; only a built-in controller's failure is a bug of the package."""
    return owner is not None and not _is_packages(owner)


def raised_in_users_code(exc: BaseException, owner: type | None) -> bool:
    """Whether ``exc`` was raised in, or passed through, a file of a user's class ``owner``
    (:func:`users_files`): the user's code failed, not the package's."""
    files = users_files(owner)
    if not files:
        return False
    frames = traceback.extract_tb(exc.__traceback__)
    return any(os.path.realpath(f.filename) in files for f in frames)


def raised_at(exc: BaseException, owner: type | None = None) -> str:
    """Where ``exc`` was raised, "file:line in function": the innermost frame in a file of
    ``owner`` (a controller's class: :func:`users_files` for a user's) where it passed through
    one, else the innermost frame; empty without a traceback."""
    frames = traceback.extract_tb(exc.__traceback__)
    if not frames:
        return ""
    files = users_files(owner)
    if owner is not None and not files:  # the package's own class: the file that defines it
        with contextlib.suppress(TypeError, OSError):
            files = frozenset({os.path.realpath(inspect.getfile(owner))})
    mine = [f for f in frames if os.path.realpath(f.filename) in files]
    frame = (mine or frames)[-1]
    return f"{frame.filename}:{frame.lineno} in {frame.name}"
