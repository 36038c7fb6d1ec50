"""Scenario keys set from the command line: ``--set plant.payload_kg=1.5``.

An override is ``KEY=VALUE``. ``KEY`` is a TOML dotted key into the scenario's tables
(``plant.payload_kg``, ``controllers.pid.kp``; a part that holds dots or a colon is quoted, as
in TOML: ``controllers."mypkg.ctl:PD".kp``). ``VALUE`` is a TOML value (``1.5``, ``300``,
``[1, 2]``, ``"text"``, ``true``, ``{ amplitude_m = 0.1 }``); one that is not TOML, a bare word
such as ``stribeck`` or ``mypkg.mod:factory``, is the string it spells.

:func:`apply_overrides` sets them into the scenario's raw mapping (as read from its TOML file)
before the schema reads it, so that every value is typed and checked by the schema, with its
messages; :func:`blamed` finds the overrides an error message is about, so that the message
can name them.
"""

from __future__ import annotations

import copy
import json
import re
import tomllib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

from cobot_uk.errors import ScenarioError

_BARE = re.compile(r"[A-Za-z0-9_-]+")
EXAMPLE = "plant.payload_kg=1.5 or controllers.pid.kp=300"


@dataclass(frozen=True)
class Override:
    """One ``KEY=VALUE``: ``path`` the key's parts, ``value`` the parsed value."""

    path: tuple[str, ...]
    value: Any
    text: str  # the value as given

    @property
    def key(self) -> str:
        """The key as a dotted TOML key (parts that need it quoted)."""
        return ".".join(p if _BARE.fullmatch(p) else json.dumps(p) for p in self.path)

    def within(self, path: Sequence[str]) -> bool:
        """Whether this override sets ``path`` or a table above or below it."""
        n = min(len(path), len(self.path))
        return tuple(path[:n]) == self.path[:n]


def _split(text: str) -> tuple[str, str]:
    """``KEY=VALUE`` at the first ``=`` outside quotes."""
    quote = None
    for i, ch in enumerate(text):
        if quote:
            if ch == quote:
                quote = None
        elif ch in "\"'":
            quote = ch
        elif ch == "=":
            return text[:i].strip(), text[i + 1 :].strip()
    raise ScenarioError(f"--set {text!r}: expected KEY=VALUE, e.g. --set {EXAMPLE}")


def _key_path(key: str, text: str) -> tuple[str, ...]:
    try:
        node = tomllib.loads(f"{key} = 0")
    except tomllib.TOMLDecodeError:
        node = None
    path = []
    while isinstance(node, dict) and len(node) == 1:
        (part, node), = node.items()  # fmt: skip
        path.append(part)
    if not key or node != 0:
        raise ScenarioError(
            f"--set {text!r}: {key!r} is not a key; a key names a scenario table's entry with "
            'dots (plant.payload_kg; a part with dots quoted: controllers."pkg.mod:Class".kp)'
        )
    return tuple(path)


def parse_value(text: str) -> Any:
    """``text`` as a TOML value, or as the string it spells where it is not one."""
    if text and not any(c in text for c in "\n\r"):
        try:
            data = tomllib.loads(f"v = {text}")
        except tomllib.TOMLDecodeError:
            pass
        except RecursionError:
            raise ScenarioError(
                f"--set value {text[:40]!r}...: tables or arrays nested too deeply to read"
            ) from None
        else:
            if list(data) == ["v"]:
                return data["v"]
    return text


def parse_override(text: str) -> Override:
    """``KEY=VALUE`` as an :class:`Override` (a bad key: a :class:`ScenarioError`)."""
    key, value = _split(text)
    return Override(_key_path(key, text), parse_value(value), value)


def check_overrides(overrides: Sequence[Override]) -> None:
    """No key set twice."""
    seen: set[tuple[str, ...]] = set()
    for o in overrides:
        if o.path in seen:
            raise ScenarioError(f"--set {o.key} is given more than once; give it once")
        seen.add(o.path)


def apply_overrides(data: dict[str, Any], overrides: Iterable[Override]) -> dict[str, Any]:
    """A copy of the raw scenario mapping ``data`` with each override set at its key, in order
    (tables on the way made where missing)."""
    out = copy.deepcopy(data)
    for o in overrides:
        node = out
        for i, part in enumerate(o.path[:-1]):
            child = node.setdefault(part, {})
            if not isinstance(child, dict):
                above = Override(o.path[: i + 1], None, "").key
                raise ScenarioError(
                    f"--set {o.key}: {above} is a value ({child!r}), not a table with keys"
                )
            node = child
        node[o.path[-1]] = copy.deepcopy(o.value)
    return out


def _word(text: str, message: str) -> bool:
    return re.search(rf"(?<![\w.]){re.escape(text)}(?![\w])", message) is not None


def _mentions(message: str, o: Override) -> bool:
    # "plant.payload_kg must be ...", "controllers.pid: kp must be ...", "[plant]: ... seed"
    for k in range(len(o.path), 0, -1):
        if _word(".".join(o.path[:k]), message) and all(_word(p, message) for p in o.path[k:]):
            return True
    if "unknown key" not in message:
        return False
    # check_keys: "unknown key(s) 'x' in [plant]" / "in controllers.pid;" / "in scenario"
    for depth in range(1, len(o.path) + 1):
        head, part = ".".join(o.path[: depth - 1]), o.path[depth - 1]
        if repr(part) in message and (depth == 1 or _word(head, message)):
            return True
    return False


def blamed(message: str, overrides: Sequence[Override]) -> list[Override]:
    """The overrides whose key ``message`` (a schema's or a builder's error) is about."""
    return [o for o in overrides if _mentions(message, o)]
