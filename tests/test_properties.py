"""Property-based tests (hypothesis): whatever a scenario file or a flag holds, run_arm.py
ends with exit status 0, 1 or 2, never a traceback; with 2 it has written nothing.

Random scenario documents mix the schema's real keys (from the dataclasses themselves) with
junk keys, and every kind of value: numbers (NaN, infinities, huge, negative, subnormal),
strings, lists, tables, booleans; they are written as TOML by the small emitter below. Every
run is kept tiny: ``--duration 0.05`` comes last (later flags override earlier ones).
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import tomllib
import traceback
from dataclasses import MISSING, fields
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, reject, settings
from hypothesis import strategies as st

from cobot_uk.actuators.params import MODULE_FIELDS
from cobot_uk.cli.run_arm import main
from cobot_uk.controllers import CONTROLLERS
from cobot_uk.robots import ROBOTS
from cobot_uk.scenario.schema import (
    NOMINAL_FRICTION_KINDS,
    TASK_KEY_KINDS,
    TASK_KINDS,
    NominalSpec,
    PlantSpec,
    RobotSpec,
    SimulationSpec,
    TaskSpec,
)
from cobot_uk.simulation.disturbance import Disturbance

SETTINGS = dict(
    deadline=None,
    database=None,  # nothing written into the repository (.hypothesis/)
    suppress_health_check=[
        HealthCheck.function_scoped_fixture,
        HealthCheck.too_slow,
        HealthCheck.data_too_large,
        HealthCheck.filter_too_much,
    ],
)
TAIL = ["--controller", "pid", "--no-plots", "--no-animation"]

# ---- a tiny TOML emitter (inline tables: any nesting on one line) --------------------------


def toml_string(text: str) -> str:
    out = ['"']
    for ch in text:
        code = ord(ch)
        if ch == '"':
            out.append('\\"')
        elif ch == "\\":
            out.append("\\\\")
        elif code < 0x20 or code == 0x7F:
            out.append(f"\\u{code:04X}")
        else:
            out.append(ch)
    out.append('"')
    return "".join(out)


def toml_value(x) -> str:
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, int):
        return str(x)
    if isinstance(x, float):
        if math.isnan(x):
            return "nan"
        if math.isinf(x):
            return "inf" if x > 0 else "-inf"
        text = repr(x)
        return text if any(c in text for c in ".en") else f"{text}.0"
    if isinstance(x, str):
        return toml_string(x)
    if isinstance(x, list):
        return "[" + ", ".join(toml_value(v) for v in x) + "]"
    if isinstance(x, dict):
        return "{" + ", ".join(f"{toml_string(k)} = {toml_value(v)}" for k, v in x.items()) + "}"
    raise TypeError(type(x))


def toml_document(doc: dict) -> str:
    return "".join(f"{toml_string(k)} = {toml_value(v)}\n" for k, v in doc.items())


def test_the_emitter_writes_toml_that_reads_back():
    doc = {
        "a": 1,
        "b": -0.0,
        "c": [1.5, 'x\n"y\\', True, {"d": 1e300}],
        "e": {"f": {"g": []}},
        "": "\x00\x7f",
        "h": 5e-324,
        "i": 2**63 - 1,
    }
    assert tomllib.loads(toml_document(doc)) == doc
    parsed = tomllib.loads(toml_document({"n": math.nan, "p": math.inf, "m": -math.inf}))
    assert math.isnan(parsed["n"]) and parsed["p"] == math.inf and parsed["m"] == -math.inf


@pytest.fixture
def in_tmp(tmp_path, monkeypatch):
    """Run in a folder of one's own: MuJoCo writes MUJOCO_LOG.TXT into the current folder when
    a random plant goes unstable; relative paths in random documents resolve there too."""
    monkeypatch.chdir(tmp_path)
    return tmp_path


# ---- random scenario documents -------------------------------------------------------------


def _defaults(cls) -> dict:
    out = {}
    for f in fields(cls):
        if f.default is not MISSING:
            value = f.default
        elif f.default_factory is not MISSING:
            value = f.default_factory()
        else:
            continue
        if isinstance(value, tuple):
            value = list(value)
        if value is None or isinstance(value, (bool, int, float, str, list, dict)):
            out[f.name] = value
    return out


SECTIONS = {
    "robot": _defaults(RobotSpec),
    "task": _defaults(TaskSpec),
    "plant": {k: v for k, v in _defaults(PlantSpec).items() if k != "modules"},
    "nominal": {k: v for k, v in _defaults(NominalSpec).items() if k != "modules"},
    "simulation": _defaults(SimulationSpec),
}
for _section in SECTIONS.values():  # TOML has no None: a key left out is the default
    for _key in [k for k, v in _section.items() if v is None]:
        _section[_key] = 0.0
DISTURBANCE = _defaults(Disturbance)
MODULE_KEYS = sorted(MODULE_FIELDS)
ROBOT_OPTIONS = ["link_length", "link_mass", "module", "modules", "modules_file"]
GAIN_KEYS = sorted({f.name for c in CONTROLLERS.values() for f in fields(c.Gains)} | {"kappa"})
JUNK_KEYS = ["", "x", "Name", "kind ", "dt", "payload", "perod_s", "é", "0"]

# meaningful strings next to random ones (no ':' ever: no import path is tried)
WORDS = [
    *ROBOTS,
    *TASK_KINDS,
    *NOMINAL_FRICTION_KINDS,
    "none", "constant", "sine", "step", "random", "auto", "large", "small", "tbm6025_csf17",
    "xy", "yz", "xz", "", " ", "nan", "1.0", "true",
]  # fmt: skip
text = st.text(max_size=12).map(lambda s: s.replace(":", "_"))
strings = st.sampled_from(WORDS) | text
special_floats = st.sampled_from(
    [0.0, -0.0, 1.0, -1.0, 1e-3, 2e-3, 5e-4, 0.05, 0.3, 5.0, 60.0, 1e6, 1e9, 1e300, -1e300,
     5e-324, 1e-300, math.nan, math.inf, -math.inf]
)  # fmt: skip
floats = special_floats | st.floats(allow_nan=True, allow_infinity=True, width=64)
ints = st.integers(-5, 10) | st.sampled_from([2**31, 2**62, -(2**63), 2**63 - 1])
scalars = floats | ints | st.booleans() | strings
numbers_list = st.lists(floats | ints, max_size=8)
leaves = scalars | numbers_list | st.lists(scalars, max_size=4)
anything = st.recursive(
    leaves,
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(strings, inner, max_size=3),
    max_leaves=8,
)


def value_for(section: str, key: str):
    """A value for ``section.key``: often its default or a near one, else anything."""
    if key == "plant_substeps":
        # a huge integer is a valid number of substeps that would take hours to simulate
        return st.integers(-2, 4) | floats | strings | st.booleans()
    default = SECTIONS.get(section, {}).get(key)
    options = [anything, scalars]
    if default is not None:
        options.insert(0, st.just(default))
        if isinstance(default, float) and not isinstance(default, bool):
            options.insert(0, st.sampled_from([default * 0.5, default * 2, -default, 0.0]))
    return st.one_of(*options)


# what a mutation may set: (table, key) of the real schema, the robot's options, module
# fields, controllers' gains, the top level
TARGETS = [(section, key) for section, keys in SECTIONS.items() for key in keys]
TARGETS += [("plant.disturbance", key) for key in DISTURBANCE]
TARGETS += [(table, key) for table in ("plant.modules", "nominal.modules") for key in MODULE_KEYS]
TARGETS += [("robot.options", key) for key in ROBOT_OPTIONS]
TARGETS += [
    (f"controllers.{name}", key)
    for name in ("pid", "ctc", "smc", "asmc", "uk-arc", "uk-arc-bl", "osc")
    for key in [f.name for f in fields(CONTROLLERS[name].Gains)] + ["kappa"]
]
TARGETS += [("", key) for key in ("name", "description", "gains_note", "tuning")]
TABLES = sorted({table for table, _ in TARGETS} | {"controllers"})


def _table(doc: dict, path: str) -> dict | None:
    """The nested table at ``path`` ('' the document), made where missing; None where a
    mutation before replaced a part of it by something else."""
    node = doc
    for part in [p for p in path.split(".") if p]:
        node = node.setdefault(part, {})
        if not isinstance(node, dict):
            return None
    return node


def mutate(draw, doc: dict) -> None:
    """One change to ``doc``: mostly one real key set to a random value; now and then a junk
    key, a table replaced by a value of another kind, or [robot] / [task] dropped."""
    kind = draw(st.sampled_from(["key"] * 10 + ["junk", "not-a-table", "drop"]))
    if kind == "key":
        path, key = draw(st.sampled_from(TARGETS))
        table = _table(doc, path)
        if table is not None:
            table[key] = draw(value_for(path, key))
    elif kind == "junk":
        table = _table(doc, draw(st.sampled_from(["", *TABLES])))
        if table is not None:
            table[draw(st.sampled_from(JUNK_KEYS) | text)] = draw(anything)
    elif kind == "not-a-table":
        path = draw(st.sampled_from(TABLES))
        head, _, last = path.rpartition(".")
        table = _table(doc, head)
        if table is not None:
            table[last] = draw(scalars | numbers_list)
    else:
        doc.pop(draw(st.sampled_from(["robot", "task"])), None)


@st.composite
def documents(draw) -> dict:
    """A valid scenario (a robot, a task that suits it) changed by up to three mutations."""
    robot = draw(st.sampled_from(["joint_module", "panda", "ur5"]))
    kinds = ["sine", "step", "p2p"]
    if robot != "joint_module":
        kinds += ["circle", "line", "eight", "plane", "pose"]
    doc = {"robot": {"name": robot}, "task": {"kind": draw(st.sampled_from(kinds))}}
    for _ in range(draw(st.integers(0, 3))):
        mutate(draw, doc)
    return doc


# Library bugs this test has found, each kept as a strict xfail elsewhere; an input that meets
# one is rejected here (hypothesis draws another) so that this test keeps looking for new ones.
# Remove an entry once its xfail passes.
# (exception, text in its message, file of the innermost frame); none known now
KNOWN_BUGS: list[tuple[type, str, str]] = []


def _known(exc: BaseException) -> bool:
    frames = traceback.extract_tb(exc.__traceback__)
    where = Path(frames[-1].filename).name if frames else ""
    return any(
        isinstance(exc, kind) and text in str(exc) and where == file
        for kind, text, file in KNOWN_BUGS
    )


def _run(argv: list[str]) -> tuple[int, str]:
    """main(argv) with its output captured: (exit status, stderr). A traceback escaping main
    is an exception here: hypothesis reports it with the input (known ones are rejected)."""
    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        try:
            code = main(argv)
        except SystemExit as exc:  # argparse
            code = exc.code
        except Exception as exc:
            if _known(exc):
                reject()
            raise
    return code, err.getvalue()


def _check(code, err: str, out: Path) -> None:
    assert code in (0, 1, 2), (code, err)
    assert "Traceback" not in err, err
    beside = [p.name for p in out.parent.iterdir() if p.name.startswith(f".{out.name}.")]
    assert beside == [], beside  # no lock, no temporary folder left
    if code == 2:
        assert not out.exists(), err
        assert sum(line.startswith("error:") or ": error:" in line
                   for line in err.splitlines()) == 1, err  # fmt: skip
    else:
        assert (out / "metrics.json").is_file(), err


@pytest.mark.filterwarnings("ignore")
@settings(max_examples=300, **SETTINGS)
@given(doc=documents())
def test_random_scenario_documents_exit_0_1_or_2_without_a_traceback(doc, tmp_path_factory, in_tmp):
    folder = tmp_path_factory.mktemp("doc")
    path = folder / "scenario.toml"
    path.write_text(toml_document(doc))
    out = folder / "out"
    code, err = _run(["--scenario", str(path), *TAIL, "--out", str(out), "--duration", "0.05"])
    _check(code, err, out)


# ---- random flag values --------------------------------------------------------------------

NUMERIC_FLAGS = ["--payload", "--amplitude", "--period", "--initial-offset", "--duration",
                 "--size", "--speed", "--seed", "--centre", "--plane"]  # fmt: skip
number_texts = st.one_of(
    st.floats().map(repr),
    st.floats().map(str),
    st.floats(-1e3, 1e3).map(lambda x: f"{x:g}"),
    st.integers().map(str),
    special_floats.map(repr),
    st.sampled_from(["1e999", "-1e999", "NaN", "+inf", "0x10", "1_000", " 1", "1,2", "١"]),
)
flag_values = st.one_of(
    st.text(),
    number_texts,
    st.lists(number_texts, min_size=1, max_size=4).map(",".join),
    st.sampled_from(["xy", "yz", "xz", "", "-", "--", "-1"]),
)


@st.composite
def flag_lines(draw) -> list[str]:
    argv = ["--robot", draw(st.sampled_from(sorted(ROBOTS)))]
    argv += ["--task", draw(st.sampled_from(["sine", "step", "p2p", "circle", "line", "pose"]))]
    for flag in draw(st.lists(st.sampled_from(NUMERIC_FLAGS), min_size=1, max_size=4)):
        value = draw(flag_values)
        argv += [f"{flag}={value}"] if draw(st.booleans()) else [flag, value]
    return argv


@pytest.mark.filterwarnings("ignore")
@settings(max_examples=300, **SETTINGS)
@given(flags=flag_lines())
def test_random_flag_values_exit_0_1_or_2_without_a_traceback(flags, tmp_path_factory, in_tmp):
    folder = tmp_path_factory.mktemp("flags")
    out = folder / "out"
    code, err = _run([*flags, *TAIL, "--out", str(out), "--duration", "0.05"])
    _check(code, err, out)


# ---- random --set lines --------------------------------------------------------------------


def _dotted(parts: list[str]) -> str:
    """A TOML dotted key (parts that are not bare keys quoted)."""
    bare = lambda p: p and all(c.isascii() and (c.isalnum() or c in "-_") for c in p)  # noqa: E731
    return ".".join(p if bare(p) else toml_string(p) for p in parts)


@st.composite
def set_lines(draw) -> list[str]:
    """A shipped scenario with up to three --set KEY=VALUE: real keys (any value, as TOML or
    as random text), junk keys, keys below a value, and now and then a flag of the same key."""
    argv = ["--robot", draw(st.sampled_from(sorted(ROBOTS)))]
    argv += ["--task", draw(st.sampled_from(["sine", "step", "p2p", "circle", "line", "pose"]))]
    for _ in range(draw(st.integers(1, 3))):
        path, key = draw(st.sampled_from([t for t in TARGETS if t != ("task", "duration_s")]))
        parts = [p for p in path.split(".") if p] + [key]
        kind = draw(st.sampled_from(["key"] * 6 + ["junk", "below", "table"]))
        if kind == "junk":
            parts[-1] = draw(st.sampled_from(JUNK_KEYS) | text)
        elif kind == "below":
            parts.append(draw(st.sampled_from(JUNK_KEYS)))
        elif kind == "table":
            parts = parts[:-1] or parts
        value = toml_value(draw(value_for(path, key))) if draw(st.booleans()) else draw(text)
        argv += ["--set", f"{_dotted(parts)}={value}"]
    if draw(st.booleans()):
        argv += [draw(st.sampled_from(["--payload", "--seed", "--initial-offset"])), "1"]
    return argv


@pytest.mark.filterwarnings("ignore")
@settings(max_examples=150, **SETTINGS)
@given(argv=set_lines())
def test_random_set_lines_exit_0_1_or_2_without_a_traceback(argv, tmp_path_factory, in_tmp):
    folder = tmp_path_factory.mktemp("set")
    out = folder / "out"
    code, err = _run([*argv, *TAIL, "--out", str(out), "--duration", "0.05"])
    _check(code, err, out)


# ---- issue 19: durations, seeds, task keys and a user's controllers, at random --------------

huge_durations = st.one_of(
    st.sampled_from([1e5, 1e6, 1e12, 1e15, 1e300, 1e308, 1.7976931348623157e308]),
    st.floats(1e5, 1.7976931348623157e308),
)


@pytest.mark.filterwarnings("ignore")
@settings(max_examples=40, **SETTINGS)
@given(
    robot=st.sampled_from(["joint_module", "panda", "ur5"]),
    task=st.sampled_from(["sine", "step", "p2p", "circle", "line", "eight", "plane", "pose"]),
    duration=huge_durations,
)
def test_a_duration_no_log_can_hold_is_refused_for_every_task(
    robot, task, duration, tmp_path_factory, in_tmp
):
    if robot == "joint_module" and task not in ("sine", "step", "p2p"):
        reject()  # the joint module has no end-effector task
    out = tmp_path_factory.mktemp("long") / "out"
    code, err = _run(["--robot", robot, "--task", task, *TAIL, "--duration", repr(duration),
                      "--out", str(out)])  # fmt: skip
    _check(code, err, out)
    assert code == 2, err  # refused at once, before any allocation (4 GB: about 1e4 s)
    assert "GB" in err or "whole number of control periods" in err or "more than any run" in err


@pytest.mark.filterwarnings("ignore")
@settings(max_examples=40, **SETTINGS)
@given(seed=st.integers(-(2**80), 2**80) | st.sampled_from([2**63 - 1, 2**63, -1, 0]))
def test_a_seed_outside_what_a_scenario_file_holds_is_refused_naming_the_range(
    seed, tmp_path_factory, in_tmp
):
    out = tmp_path_factory.mktemp("seed") / "out"
    inside = 0 <= seed <= 2**63 - 1
    if inside and seed % 7:
        reject()  # a few runs inside the range are enough
    code, err = _run(["--robot", "joint_module", *TAIL, "--seed", str(seed), "--duration",
                      "0.05", "--out", str(out)])  # fmt: skip
    _check(code, err, out)
    assert (code == 0) == inside, err
    if not inside:
        assert "--seed must be in [0, 2**63 - 1]" in err


_KEYED = sorted(TASK_KEY_KINDS)


@pytest.mark.filterwarnings("ignore")
@settings(max_examples=60, **SETTINGS)
@given(data=st.data())
def test_a_task_key_given_for_a_kind_it_does_not_apply_to_is_refused(data, tmp_path_factory,
                                                                     in_tmp):  # fmt: skip
    key = data.draw(st.sampled_from(_KEYED))
    others = [k for k in ("sine", "step", "p2p", "circle", "line", "pose")
              if k not in TASK_KEY_KINDS[key]]  # fmt: skip
    if not others:
        reject()
    kind = data.draw(st.sampled_from(others))
    value = data.draw(value_for("task", key))
    folder = tmp_path_factory.mktemp("key")
    path, out = folder / "scenario.toml", folder / "out"
    doc = {"robot": {"name": "panda"}, "task": {"kind": kind, key: value}}
    path.write_text(toml_document(doc))
    code, err = _run(["--scenario", str(path), *TAIL, "--out", str(out), "--duration", "0.05"])
    _check(code, err, out)
    assert code == 2, err
    # its own value check may come first; else the key and the kinds it applies to are named
    assert f"task.{key}" in err, err


COMMANDS = """
from cobot_uk.controllers.computed_torque import ComputedTorqueController

BEHAVIOUR = None  # (what, when [s], value): set by the test


class Drawn(ComputedTorqueController):
    name = "drawn"

    def reset(self):
        super().reset()
        what, when, value = BEHAVIOUR
        if what == "reset":
            raise value

    def compute(self, state, t, task):
        tau = super().compute(state, t, task)
        what, when, value = BEHAVIOUR
        if t + 1e-9 < when:
            return tau
        if what == "raise":
            raise value
        return value if what == "return" else tau
"""

errors = st.sampled_from([
    ValueError("bad"), RuntimeError("x\ny"), ZeroDivisionError(), MemoryError("Unable"),
    IndexError(3), KeyError("k"), AssertionError(), StopIteration(), RecursionError(),
    SystemExit(0), SystemExit(3), SystemExit(None), GeneratorExit(), NotImplementedError(),
    TypeError("t"), OSError(28, "No space left on device"), ImportError("late import"),
])  # fmt: skip
returned = st.one_of(
    st.none(), floats, ints, st.booleans(), strings, st.lists(floats, max_size=3),
    st.tuples(floats), st.dictionaries(strings, floats, max_size=2),
    st.sampled_from([np.zeros(2), np.zeros((1, 1)), np.zeros(0), np.array([1 + 2j]),
                     np.array(["a"]), np.array([True]), np.zeros(1, dtype=object),
                     np.zeros(1, dtype=np.float32), np.array([np.nan]), np.array([np.inf]),
                     np.zeros((1,), dtype=np.int8)]),
)  # fmt: skip


@pytest.mark.filterwarnings("ignore")
@settings(max_examples=60, **SETTINGS)
@given(
    behaviour=st.one_of(
        st.tuples(st.just("raise"), st.sampled_from([0.0, 0.02]), errors),
        st.tuples(st.just("reset"), st.just(0.0), errors),
        st.tuples(st.just("return"), st.sampled_from([0.0, 0.02]), returned),
    ),
    compiled=st.booleans(),
)
def test_a_controller_of_ones_own_that_misbehaves_is_a_failed_run_with_its_results(
    behaviour, compiled, tmp_path_factory, in_tmp, monkeypatch
):
    folder = tmp_path_factory.mktemp("own")
    (folder / "drawn_controller.py").write_text(COMMANDS)
    monkeypatch.syspath_prepend(str(folder))
    monkeypatch.setenv("COBOT_UK_COMPILED", "1" if compiled else "0")
    import drawn_controller

    monkeypatch.setattr(drawn_controller, "BEHAVIOUR", behaviour)
    out = folder / "out"
    code, err = _run(
        [
            "--robot",
            "joint_module",
            "--controller",
            "pid,drawn_controller:Drawn",
            "--no-plots",
            "--no-animation",
            "--duration",
            "0.05",
            "--out",
            str(out),
        ]
    )
    _check(code, err, out)  # fmt: skip
    assert code in (0, 1), err  # never bad input: the input was good
    doc = json.loads((out / "metrics.json").read_text())
    assert list(doc["controllers"]) == ["pid", "drawn_controller:Drawn"]  # both kept
    assert doc["controllers"]["pid"]["completed"] and doc["controllers"]["pid"]["steps"] == 50
    drawn = doc["controllers"]["drawn_controller:Drawn"]
    if code == 1:
        (line,) = [x for x in err.splitlines() if x.startswith("error:")]
        assert "drawn_controller:Drawn" in line
        assert drawn["completed"] is False and drawn["steps"] in (0, 20)
        if behaviour[0] in ("raise", "reset"):
            assert "failed at t = " in line and f"raised {type(behaviour[2]).__name__}" in line
        else:  # not a torque vector (what was expected said), or a non-finite one
            assert ("failed at t = " in line and "its compute returned" in line
                    and "shape (1,)" in line) or "diverged" in line  # fmt: skip
    else:
        assert drawn["completed"] and doc["status"] == "complete"
