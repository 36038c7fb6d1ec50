"""Small checks shared by the parameter dataclasses; each names the offending field."""

from __future__ import annotations

import math
import tomllib
from collections.abc import Iterable, Mapping
from dataclasses import fields
from pathlib import Path
from typing import Any

import numpy as np

from cobot_uk.errors import InvalidParameterError, ScenarioError


def real(name: str, value: Any) -> float:
    """Return ``value`` as a finite float, or raise naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InvalidParameterError(f"{name} must be a real number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise InvalidParameterError(f"{name} must be finite, got {value!r}")
    return value


def positive(name: str, value: Any) -> float:
    value = real(name, value)
    if value <= 0.0:
        raise InvalidParameterError(f"{name} must be > 0, got {value!r}")
    return value


def nonnegative(name: str, value: Any) -> float:
    value = real(name, value)
    if value < 0.0:
        raise InvalidParameterError(f"{name} must be >= 0, got {value!r}")
    return value


def in_range(name: str, value: Any, low: float, high: float, *, low_open: bool = False) -> float:
    value = real(name, value)
    bad_low = value <= low if low_open else value < low
    if bad_low or value > high:
        bracket = "(" if low_open else "["
        raise InvalidParameterError(f"{name} must be in {bracket}{low}, {high}], got {value!r}")
    return value


def positive_int(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value <= 0:
        raise InvalidParameterError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


# the largest seed: a TOML integer is 64-bit signed (TOML v1.0.0, "Integer",
# https://toml.io/en/v1.0.0#integer), so that a scenario file can hold any seed a run used
MAX_SEED = 2**63 - 1


def seed(name: str, value: Any) -> int:
    """A random seed: an integer in [0, :data:`MAX_SEED`], else an error naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise InvalidParameterError(f"{name} must be an integer, got {value!r}")
    if not 0 <= value <= MAX_SEED:
        raise InvalidParameterError(
            f"{name} must be in [0, 2**63 - 1] (a TOML integer, 64-bit signed, so that a "
            f"scenario file can hold it), got {value}"
        )
    return int(value)


def vector(name: str, value: Any, size: int | None = None) -> np.ndarray:
    """Return ``value`` as a finite 1-D float array (of length ``size`` if given)."""
    if isinstance(value, (str, bytes, bool, np.bool_)) or (
        isinstance(value, (list, tuple)) and any(isinstance(x, (str, bytes, bool)) for x in value)
    ):
        raise InvalidParameterError(f"{name} must be a number or a list of numbers, got {value!r}")
    try:
        arr = np.array(value, dtype=float, ndmin=1)
    except (TypeError, ValueError) as exc:
        raise InvalidParameterError(f"{name} must be a vector of numbers, got {value!r}") from exc
    if arr.ndim != 1:
        raise InvalidParameterError(f"{name} must be 1-D, got shape {arr.shape}")
    if size is not None and arr.shape != (size,):
        raise InvalidParameterError(f"{name} must have shape ({size},), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InvalidParameterError(f"{name} must be finite, got {arr}")
    return arr


# the most control steps a run may have: a log of more (97 bytes a step at the least, one
# joint) would be beyond the largest simulation.max_log_gb, 10^6 GB
MAX_CONTROL_STEPS = 10**13


def control_steps(duration: float, dt: float, name: str = "duration", dt_name: str = "dt") -> int:
    """The number of control periods ``dt`` in ``duration`` [s]: at least one, at most
    :data:`MAX_CONTROL_STEPS`, and a whole number of them (else an error naming both fields)."""
    ratio = duration / dt
    if not ratio <= MAX_CONTROL_STEPS:  # an infinite ratio (1e308 / 1e-3) too
        raise InvalidParameterError(
            f"{name} = {duration:g} s is {ratio:.3g} control periods {dt_name} = {dt:g} s, more "
            f"than any run can log (at most {MAX_CONTROL_STEPS:.0e}); shorten it"
        )
    steps = round(ratio)
    if steps < 1:
        raise InvalidParameterError(
            f"{name} = {duration:g} s is shorter than one control period {dt_name} = {dt:g} s"
        )
    if abs(steps * dt - duration) > 1e-9 * max(1.0, duration):
        raise InvalidParameterError(
            f"{name} = {duration:g} s is not a whole number of control periods {dt_name} = "
            f"{dt:g} s (nearest: {steps * dt:g} s)"
        )
    return steps


def distinct(name: str, values: Iterable[Any]) -> None:
    """Refuse a list that holds a value twice, naming ``name`` and the value."""
    values = list(values)
    twice = sorted({str(x) for x in values if values.count(x) > 1})
    if twice:
        raise InvalidParameterError(f"{name} names {', '.join(twice)} more than once")


def check_keys(where: str, data: Mapping[str, Any], allowed: Iterable[str]) -> None:
    """Reject keys of ``data`` that are not in ``allowed``, listing the valid ones."""
    allowed = sorted(allowed)
    unknown = sorted(set(data) - set(allowed))
    if unknown:
        raise ScenarioError(
            f"unknown key(s) {', '.join(repr(k) for k in unknown)} in {where}; "
            f"allowed: {', '.join(allowed)}"
        )


def from_table(cls: type, data: Any, where: str) -> Any:
    """Build the dataclass ``cls`` from a TOML table, rejecting unknown keys (lists -> tuples)."""
    if not isinstance(data, dict):
        raise ScenarioError(f"{where} must be a table, got {type(data).__name__}")
    check_keys(where, data, [f.name for f in fields(cls)])
    data = {k: tuple(x) if isinstance(x, list) else x for k, x in data.items()}
    try:
        return cls(**data)
    except TypeError as exc:
        raise ScenarioError(f"{where}: {exc}") from exc
    except InvalidParameterError as exc:  # the field's own check: say where it sits
        message, bare = str(exc), where.strip("[]")
        if message.startswith((bare, where)):
            raise
        head, _, last = bare.rpartition(".")
        if message.startswith(f"{last}.") and head:  # "motor.R ..." in modules.large.motor
            raise InvalidParameterError(f"{head}.{message}") from exc
        raise InvalidParameterError(f"{bare}: {message}") from exc


def read_toml(path: str | Path, what: str) -> dict[str, Any]:
    """Parse a TOML file; a missing or malformed file is a :class:`ScenarioError`."""
    path = Path(path)
    if not str(path):
        raise ScenarioError(f"{what} file: the path is empty")
    try:
        with path.open("rb") as fh:
            raw = fh.read()
    except FileNotFoundError as exc:
        raise ScenarioError(f"{what} file not found: {path}") from exc
    except IsADirectoryError as exc:
        raise ScenarioError(f"{what} file {path} is a directory, not a TOML file") from exc
    except OSError as exc:
        raise ScenarioError(f"cannot read the {what} file {path}: {exc.strerror or exc}") from exc
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(
            f"{path}: not a UTF-8 text file (byte {exc.start}); a {what} file is TOML text"
        ) from exc
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}") from exc
    except RecursionError:  # tomllib parses nested inline tables and arrays recursively
        raise ScenarioError(
            f"{path}: tables or arrays nested too deeply to read (hundreds of levels); a "
            f"{what} file nests a few"
        ) from None
    if not data:
        raise ScenarioError(f"{path}: the {what} file is empty")
    return data


def json_problem(x: Any, path: str = "") -> tuple[str, str] | None:
    """The first part of ``x`` that JSON does not hold faithfully (an Enum, a path, a
    callable, NaN, infinity), as (its path, what it is: "is a PosixPath ('/tmp')"), or None
    where JSON holds all of it. NumPy arrays and scalars and tuples are taken as the lists
    and numbers they are written as."""
    if isinstance(x, np.ndarray):
        x = x.tolist()
    elif isinstance(x, np.generic):
        x = x.item()
    if x is None or isinstance(x, (bool, int, str)):
        return None
    if isinstance(x, float):
        return None if math.isfinite(x) else (path, f"is {x!r}, not a finite number")
    if isinstance(x, (list, tuple)):
        return next((p for i, y in enumerate(x) if (p := json_problem(y, f"{path}[{i}]"))), None)
    if isinstance(x, dict):
        return next((p for k, y in x.items()
                     if (p := json_problem(y, f"{path}.{k}" if path else str(k)))),
                    None)  # fmt: skip
    try:
        text = repr(x)
    except Exception:  # a user's object whose repr fails
        text = "?"
    return path, f"is a {type(x).__qualname__} ({text[:60]}{'...' if len(text) > 60 else ''})"
