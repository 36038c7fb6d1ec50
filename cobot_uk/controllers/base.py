"""What every controller shares: its context, its gains, its interface.

A controller turns the nominal-model state, the time and the task (a servo constraint) into the
joint torque it commands [N m], keeping its own state (integrators, adaptive gains) behind
:meth:`Controller.reset`. Every controller's command goes through the same joint-module actuator.
"""

from __future__ import annotations

import types
import typing
from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any, ClassVar

import numpy as np

from cobot_uk import validation as v
from cobot_uk.constraints.base import Constraint
from cobot_uk.dynamics.model import RobotState
from cobot_uk.errors import InvalidParameterError, ScenarioError, described
from cobot_uk.imports import user_code
from cobot_uk.trajectories.base import TrajectoryPoint

Gain = float | tuple[float, ...]


@dataclass(frozen=True)
class ControllerContext:
    """What a controller may know besides its gains, fixed for the run.

    ``n`` joints; ``dt`` the control period [s]; ``torque_limit`` each joint's largest torque
    [N m] (n,) by the nominal module data (the actuator saturates there whatever is commanded);
    ``inertia`` the diagonal of the nominal inertia matrix at the initial posture [kg m^2]
    (n,), used by the gain rule of torque-space controllers (PID).

    At every step a controller reads, besides this context and its gains, only what
    :meth:`Controller.compute` is given: the nominal-model :class:`RobotState` (measured ``q``,
    estimated ``qdot``, ``M``, ``chol`` / ``solve``, ``h``, ``Cqdot``, ``G``, the nominal
    friction ``F``, and the pose ``p``, ``R``, Jacobian ``J`` and ``Jdot_qdot`` of every frame
    the task names), the time, and the task (:class:`~cobot_uk.constraints.base.Constraint`:
    ``evaluate`` gives ``A``, ``b``, ``c``; ``joint_reference(t)`` the joint reference where
    the task has one; ``task_terms`` the error coordinates of a task-space constraint). The
    true plant (payload, friction, disturbance) stays hidden from it.
    """

    n: int
    dt: float  # control period [s]
    torque_limit: np.ndarray  # per joint [N m]
    inertia: np.ndarray  # per joint [kg m^2]

    def __post_init__(self) -> None:
        v.positive_int("n", self.n)
        v.positive("dt", self.dt)
        object.__setattr__(
            self, "torque_limit", v.vector("torque_limit", self.torque_limit, self.n)
        )
        object.__setattr__(self, "inertia", v.vector("inertia", self.inertia, self.n))


@dataclass(frozen=True)
class Gains:
    """Base of every controller's gains: frozen, validated, built from a mapping.

    A gain may be a number or one number per joint (a list), unless noted.
    """

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any] | None, where: str = "gains") -> Gains:
        data = dict(data or {})
        v.check_keys(where, data, [f.name for f in fields(cls)])
        data = {k: tuple(x) if isinstance(x, list) else x for k, x in data.items()}
        try:
            if cls.__module__.partition(".")[0] == "cobot_uk":
                gains = cls(**data)
            else:  # a user's gains: a check of its own failing is bad input, named with its line
                with user_code(where, f"{cls.__qualname__}(**gains)"):
                    gains = cls(**data)
        except InvalidParameterError as exc:
            raise ScenarioError(f"{where}: {exc}") from exc
        try:
            gains.check_values()
            return gains
        except InvalidParameterError as exc:
            raise ScenarioError(f"{where}: {exc}") from exc

    def check_values(self) -> None:
        """Check every field by its annotation, as the library's gains check theirs
        (:func:`check_gain`): a ``float`` / ``int`` field holds one finite number, a
        :data:`Gain` (or ``tuple[float, ...]``) field a finite number or a list of them, and no
        field of another type holds a non-finite number; ``None`` passes (a default unset).
        An :class:`InvalidParameterError` names the field and what it takes."""
        try:
            hints = typing.get_type_hints(type(self))
        except Exception:  # an annotation that does not resolve: checked by value only
            hints = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if value is None:
                continue
            scalar, sequence = _numeric_annotation(hints.get(f.name, f.type))
            if scalar and not sequence:
                if isinstance(value, (list, tuple, np.ndarray)):
                    raise InvalidParameterError(
                        f"{f.name} must be a number (its Gains declares it one number), "
                        f"got {list(value) if isinstance(value, tuple) else value!r}"
                    )
                v.real(f.name, value)
            elif sequence:
                if not v.vector(f.name, value).size:
                    raise InvalidParameterError(
                        f"{f.name} must be a number or a list of numbers, got []"
                    )
            elif _has_number(value):
                v.vector(f.name, value)  # a number in a field of another type: finite

    def as_dict(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


def check_recordable(controller: str, gains: Mapping[str, Any]) -> None:
    """Refuse ``gains`` (a controller's, by name) that a run's record cannot hold as JSON (an
    Enum, a path, a callable, NaN, infinity: :func:`~cobot_uk.validation.json_problem`),
    naming the controller and the gain: every run records the gains it ran with
    (``metrics.json``, a campaign's records)."""
    problem = v.json_problem(dict(gains))
    if problem is not None:
        path, what = problem
        raise ScenarioError(
            f"controller {controller!r}: its gain {path} {what}; a run records the gains it "
            "ran with as JSON (metrics.json, a campaign's records): give it as a finite "
            "number, a string, a boolean, a list or a table of those"
        )


def _numeric_annotation(hint: Any) -> tuple[bool, bool]:
    """(one number allowed, a list of numbers allowed) by a gain field's annotation: both
    False where it is not a numeric one (``str``, ``bool``, ``Any``, an unresolved name)."""
    if isinstance(hint, str):  # an annotation that did not resolve: read as written
        parts = tuple(
            {"float": float, "int": int, "None": type(None), "Gain": Gain}.get(p.strip(), p)
            for p in hint.split("|")
        )
        parts = tuple(x for p in parts for x in (typing.get_args(p) if p is Gain else (p,)))
        parts = tuple(tuple if isinstance(p, str) and p.strip().startswith("tuple") else p
                      for p in parts)  # fmt: skip
    elif typing.get_origin(hint) in (typing.Union, types.UnionType):
        parts = typing.get_args(hint)
    else:
        parts = (hint,)
    scalar = sequence = False
    for part in parts:
        if part is type(None):
            continue
        if part in (float, int):
            scalar = True
        elif part is tuple or typing.get_origin(part) is tuple:
            sequence = True
        else:
            return False, False
    return scalar, sequence


def _has_number(value: Any) -> bool:
    """Whether ``value`` is a number (not a bool) or a list of numbers."""
    items = value if isinstance(value, (list, tuple)) else (value,)
    return any(
        isinstance(x, (int, float, np.integer, np.floating)) and not isinstance(x, bool)
        for x in items
    )


def per_joint(name: str, value: Gain, n: int, *, positive: bool = False) -> np.ndarray:
    """A gain as an array of shape (n,), checked finite (and > 0 if ``positive``)."""
    arr = v.vector(name, value)
    if arr.size == 1:
        arr = np.full(n, arr[0])
    elif arr.size != n:
        raise InvalidParameterError(f"{name} must be a number or {n} numbers, got {arr.size}")
    if positive and np.any(arr <= 0):
        raise InvalidParameterError(f"{name} must be > 0, got {arr}")
    if not positive and np.any(arr < 0):
        raise InvalidParameterError(f"{name} must be >= 0, got {arr}")
    return arr


def check_gain(name: str, value: Gain, *, positive: bool = True) -> None:
    """Validate a gain field at construction (number or list of numbers)."""
    arr = v.vector(name, value)
    if positive and np.any(arr <= 0):
        raise InvalidParameterError(f"{name} must be > 0, got {value!r}")
    if not positive and np.any(arr < 0):
        raise InvalidParameterError(f"{name} must be >= 0, got {value!r}")


class Controller(ABC):
    """Joint-torque controller; subclasses set ``name`` and ``Gains`` and implement
    :meth:`compute`.

    A controller of one's own is a subclass anywhere on the Python path: register it in
    ``CONTROLLERS`` to call it by name, or name it by import path (``"package.module:Class"``)
    on the command line and in scenario files. ``search_space`` (a tuple of
    :class:`~cobot_uk.controllers.parameter.Parameter`) makes it tunable by the project's rule;
    ``test_gains`` are the gains the generated tests run it with. Allocate buffers in
    ``__init__`` and write into them in ``compute`` (it runs once per control period).
    """

    name: ClassVar[str]
    Gains: ClassVar[type[Gains]]
    # True for controllers that follow the servo constraint itself (its kappa matters to them)
    follows_constraint: ClassVar[bool] = False
    # True for controllers that run end-effector tasks on the task's own rows; the others
    # follow the joint reference that inverse kinematics makes of the task
    task_space: ClassVar[bool] = False
    # the gains the tuning rule searches, each on a log-uniform range (empty: not tunable)
    search_space: ClassVar[tuple] = ()
    # gains the generated tests use (default: the library defaults)
    test_gains: ClassVar[dict] = {}
    # the methods a compiled law (compiled_law) reproduces: a subclass that redefines one of
    # them, and not compiled_law as well, runs on the Python path
    compiled_reproduces: ClassVar[tuple[str, ...]] = ("compute",)

    def __init__(self, context: ControllerContext, gains: Gains | Mapping[str, Any] | None = None):
        if not isinstance(gains, Gains):
            gains = self.Gains.from_mapping(gains, where=f"controllers.{self.name}")
        elif not isinstance(gains, self.Gains):
            raise InvalidParameterError(
                f"controller {self.name!r} needs {self.Gains.__name__}, got {type(gains).__name__}"
            )
        self.context = context
        self.gains = gains
        self.n = context.n
        self.dt = context.dt
        self._tau = np.zeros(self.n)

    def reset(self) -> None:  # noqa: B027 - stateless controllers need no reset
        """Forget integrator / adaptive state (called before every run)."""

    @abstractmethod
    def compute(self, state: RobotState, t: float, task: Constraint) -> np.ndarray:
        """Joint torque command [N m], shape (n,) (a buffer reused by the next call), from the
        nominal-model ``state`` at time ``t`` [s] and the ``task`` (see
        :class:`ControllerContext` for what each carries)."""

    def compiled_law(self, task: Constraint, buffers, diagnostics: dict[str, np.ndarray]):
        """This controller's step in compiled code on ``task``, or ``None`` (the default): the
        closed loop then calls :meth:`compute` (the Python path, slower, the same results).

        ``buffers`` is the run's :class:`~cobot_uk.controllers.compiled.LoopBuffers`,
        ``diagnostics`` the log's arrays (steps, size) by :meth:`diagnostic_sizes`' names.
        Returns a :class:`~cobot_uk.controllers.compiled.CompiledLaw`; see
        :mod:`cobot_uk.controllers.compiled` for its contract."""
        return None

    def compiled_step(self, task: Constraint, buffers, diagnostics: dict[str, np.ndarray]):
        """:meth:`compiled_law`, where it still reproduces this object's :meth:`compute`: ``None``
        when a subclass redefines one of ``compiled_reproduces`` below the class that gives
        the compiled law, or the object has its own (an attribute set on it)."""
        if not self.reproduced_by_compiled_law():
            return None
        return self.compiled_law(task, buffers, diagnostics)

    def reproduced_by_compiled_law(self) -> bool:
        """Whether the class that gives :meth:`compiled_law` still defines every method of
        ``compiled_reproduces`` this object runs (no subclass below it, no attribute set on
        the object, redefines one)."""
        mro = type(self).__mro__
        owner = next(c for c in mro if "compiled_law" in vars(c))
        for name in self.compiled_reproduces:
            if name in vars(self):  # replaced on this object
                return False
            defined = next((c for c in mro if name in vars(c)), None)
            if defined is not None and defined is not owner and issubclass(defined, owner):
                return False
        return True

    def diagnostics(self) -> dict[str, np.ndarray]:
        """Internal signals worth logging (e.g. ``rho``, ``iota``); arrays are copied by the log."""
        return {}

    def diagnostic_sizes(self, task: Constraint) -> dict[str, int]:
        """Shape of each diagnostic for ``task`` (so the log can be allocated up front)."""
        return {}

    def diagnostic_units(self, task: Constraint) -> dict[str, str | tuple[str, ...]]:
        """The unit of each diagnostic for ``task`` (one for all its components, or one each),
        named in the log's headers; a diagnostic not named here is logged as ``[-]``."""
        return {}


def diagnostic_layout(sizes: Any, units: Any) -> tuple[dict[str, int], dict[str, Any]]:
    """What a controller's ``diagnostic_sizes(task)`` and ``diagnostic_units(task)`` returned,
    checked: a dict of name -> number of components (an integer >= 0), and a dict of some of
    those names -> one unit (a string) or one per component (a list of strings). Returned as
    plain dicts; else an :class:`InvalidParameterError` naming the method, the entry and what
    it takes."""
    if not isinstance(sizes, Mapping):
        raise InvalidParameterError(
            f"its diagnostic_sizes(task) returned {described(sizes)}; it returns a dict of "
            "diagnostic name -> number of components (an integer >= 0), {} for none"
        )
    checked: dict[str, int] = {}
    for name, size in sizes.items():
        if not isinstance(name, str) or not name:
            raise InvalidParameterError(
                f"its diagnostic_sizes(task) has the name {described(name)}; a diagnostic's "
                "name is a non-empty string"
            )
        if isinstance(size, (bool, np.bool_)) or not isinstance(size, (int, np.integer)) or (
                size < 0):  # fmt: skip
            raise InvalidParameterError(
                f"its diagnostic_sizes(task) gives {name!r} = {described(size)}; a diagnostic's "
                "size is its number of components, an integer >= 0"
            )
        checked[name] = int(size)
    if not isinstance(units, Mapping):
        raise InvalidParameterError(
            f"its diagnostic_units(task) returned {described(units)}; it returns a dict of "
            "diagnostic name -> unit (a string, or a list of one per component), {} for none"
        )
    unit_of: dict[str, Any] = {}
    for name, unit in units.items():
        if name not in checked:
            raise InvalidParameterError(
                f"its diagnostic_units(task) names {described(name)}, which its "
                f"diagnostic_sizes(task) does not declare (declared: "
                f"{', '.join(map(repr, checked)) or 'none'})"
            )
        size = checked[name]
        if isinstance(unit, str):
            unit_of[name] = unit
        elif isinstance(unit, (list, tuple)) and len(unit) == size and all(
                isinstance(u, str) for u in unit):  # fmt: skip
            unit_of[name] = tuple(unit)
        else:
            raise InvalidParameterError(
                f"its diagnostic_units(task) gives {name!r} = {described(unit)}; a diagnostic's "
                f"unit is a string, or a list of {size} strings (one per component)"
            )
    return checked, unit_of


def joint_reference(controller: Controller, task: Constraint, t: float) -> TrajectoryPoint:
    """The task's joint reference, or a clear error for controllers that need one."""
    ref = task.joint_reference(t)
    if ref is None:
        raise InvalidParameterError(
            f"controller {controller.name!r} tracks joint references, but the task "
            f"{type(task).__name__} gives none; use a 'uk-*' controller for task-space constraints"
        )
    return ref
