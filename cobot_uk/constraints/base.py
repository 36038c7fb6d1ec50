"""Servo constraints ``A(q, t) qdot = b(q, t)`` and their derivative ``A qddot = c``.

A constraint is the task the UK controller follows (paper eqs. 18-19). ``rho = A qdot - b``
measures how far the state is from the constraint manifold.

A constraint may also give its error coordinates (:class:`TaskTerms`), which a task-space
controller that is not built on the UK equation (the operational-space baseline) needs, and
from which a :class:`TaskSpaceConstraint` derives ``b`` and ``c`` with its rates ``kappa``:
``b = A qdot - v - kappa e``, ``c = a_ref - kappa edot``, so that on ``rho = 0`` every error
coordinate decays as ``edot = -kappa e`` (docs/task_space.md).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import NamedTuple

import numpy as np

from cobot_uk.dynamics.model import RobotState
from cobot_uk.trajectories.base import TrajectoryPoint


class ConstraintTerms(NamedTuple):
    """``A`` (m, n), ``b`` (m,), ``c`` (m,) at one state and time."""

    A: np.ndarray
    b: np.ndarray
    c: np.ndarray


class TaskTerms(NamedTuple):
    """Error coordinates of ``m`` constraint rows at one state and time.

    ``A`` (m, n): the rows' Jacobian, ``y' = A qdot`` for the task output ``y``; ``e`` (m,) the
    error; ``edot`` (m,) its rate; ``v`` (m,) the velocity error, ``A qdot`` minus the reference
    rate; ``a_ref`` (m,) the reference's acceleration minus ``Adot qdot``. A controller that
    commands ``A qddot = a_ref - Kd v - Kp e`` is the operational-space law on these rows.
    """

    A: np.ndarray
    e: np.ndarray
    edot: np.ndarray
    v: np.ndarray
    a_ref: np.ndarray


class Constraint(ABC):
    """``m`` servo constraints on ``n`` joints.

    ``units`` names the unit of each row's error ("rad" for joints, "m" or "rad" in task space);
    ``frames`` the frames the nominal model must compute for it; ``posture`` an optional
    :class:`~cobot_uk.constraints.posture.Posture` for the freedom the rows leave free.
    """

    m: int
    n: int
    identity_A: bool = False  # True when A is the identity for every state (joint tracking)
    units: tuple[str, ...] = ()
    frames: tuple[str, ...] = ()
    posture = None

    @abstractmethod
    def evaluate(self, state: RobotState, t: float) -> ConstraintTerms:
        """``(A, b, c)`` at the state's ``(q, qdot)`` and time ``t`` [s]."""

    def residual(self, state: RobotState, t: float) -> np.ndarray:
        """``rho = A qdot - b``, shape (m,)."""
        A, b, _ = self.evaluate(state, t)
        return A @ state.qdot - b

    def joint_reference(self, t: float) -> TrajectoryPoint | None:
        """The joint-space reference, for joint-space constraints; ``None`` otherwise."""
        return None

    def task_terms(self, state: RobotState, t: float) -> TaskTerms:
        """The error coordinates of the rows (needed by controllers that are not UK)."""
        raise NotImplementedError(
            f"{type(self).__name__} gives no error coordinates (task_terms); only the "
            "uk-* controllers can follow it"
        )


def check_dimensions(constraint: Constraint, n_joints: int) -> None:
    """Raise :class:`~cobot_uk.errors.InvalidParameterError` unless ``constraint`` has integer
    attributes ``m >= 1`` (rows) and ``n`` equal to the robot's ``n_joints``."""
    from cobot_uk.errors import InvalidParameterError

    name = type(constraint).__name__
    if not isinstance(constraint, Constraint):
        raise InvalidParameterError(
            f"a task must be a cobot_uk Constraint, got {type(constraint).__name__}"
        )
    for attr in ("m", "n"):
        value = getattr(constraint, attr, None)
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
            raise InvalidParameterError(
                f"constraint {name}: {attr} (number of {'rows' if attr == 'm' else 'joints'}) "
                f"must be an integer attribute, got {value!r}"
            )
    m, n = int(constraint.m), int(constraint.n)
    if n != n_joints:
        raise InvalidParameterError(
            f"constraint {name} acts on n = {n} joints, the robot has {n_joints}"
        )
    if m < 1:
        raise InvalidParameterError(f"constraint {name}: needs m >= 1 rows, got m = {m}")


def check_constraint(constraint: Constraint, state: RobotState, t: float = 0.0) -> None:
    """Raise :class:`~cobot_uk.errors.InvalidParameterError` unless ``constraint`` has integer
    ``m >= 1`` and ``n`` (the state's joints) and gives finite ``A`` (m, n), ``b`` (m,), ``c``
    (m,) at ``state``: every message names the constraint and what was expected."""
    from cobot_uk.errors import InvalidParameterError

    check_dimensions(constraint, state.n)
    m, n = int(constraint.m), int(constraint.n)
    name = type(constraint).__name__
    terms = constraint.evaluate(state, t)
    if not (isinstance(terms, tuple) and len(terms) == 3):
        raise InvalidParameterError(
            f"constraint {name}: evaluate() must return ConstraintTerms(A, b, c), got "
            f"{type(terms).__name__}"
        )
    for label, value, shape in zip("Abc", terms, ((m, n), (m,), (m,)), strict=True):
        arr = np.asarray(value)
        if arr.shape != shape:
            raise InvalidParameterError(
                f"constraint {name}: expected {label} of shape {shape}, got {arr.shape}"
            )
        if not np.all(np.isfinite(arr)):
            raise InvalidParameterError(f"constraint {name}: {label} is not finite at t = {t:g}")


class TaskSpaceConstraint(Constraint):
    """A constraint defined by its error coordinates: ``b`` and ``c`` follow from
    :meth:`task_terms` and the per-row rates ``kappa`` [1/s]."""

    def __init__(self, m: int, n: int, kappa, units: tuple[str, ...], frames: tuple[str, ...]):
        from cobot_uk import validation as v
        from cobot_uk.errors import InvalidParameterError

        self.m, self.n = int(m), int(n)
        self.kappa = np.broadcast_to(v.vector("kappa", kappa), (self.m,)).copy()
        if np.any(self.kappa <= 0):
            raise InvalidParameterError(f"kappa must be > 0, got {self.kappa}")
        if len(units) != self.m:
            raise InvalidParameterError(f"units must name {self.m} rows, got {units}")
        self.units = tuple(units)
        self.frames = tuple(frames)
        self._b = np.zeros(self.m)
        self._c = np.zeros(self.m)

    @abstractmethod
    def task_terms(self, state: RobotState, t: float) -> TaskTerms:
        """The rows' error coordinates at ``(q, qdot)`` and ``t``."""

    def reference_position(self, t: float) -> np.ndarray | None:
        """The reference position of the frame [m] at ``t`` (a copy), if the rows have one."""
        return None

    def evaluate(self, state: RobotState, t: float) -> ConstraintTerms:
        A, e, edot, v, a_ref = self.task_terms(state, t)
        b, c = self._b, self._c
        np.matmul(A, state.qdot, out=b)  # b = A qdot - v - kappa e
        b -= v
        b -= self.kappa * e
        np.multiply(self.kappa, edot, out=c)  # c = a_ref - kappa edot
        np.subtract(a_ref, c, out=c)
        return ConstraintTerms(A, b, c)
