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
import sys
import tomllib
import traceback
from dataclasses import MISSING, fields
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, reject, settings
from hypothesis import strategies as st

from cobot_uk.actuators.params import MODULE_FIELDS
from cobot_uk.cli.run_arm import main
from cobot_uk.controllers import CONTROLLERS
from cobot_uk.errors import (
    ControllerError,
    InvalidParameterError,
    ScenarioError,
    SimulationDivergedError,
)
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
from cobot_uk.simulation.runner import command_problem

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
        # at most 1000 (a huge integer is refused; below that a run takes long: few drawn)
        return st.integers(-2, 4) | st.integers(1001, 2**80) | floats | strings | st.booleans()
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


# ---- random bad reference files (issue 19, items 5 to 7) -----------------------------------
# A good recorded reference (the shipped logs' first samples) changed by up to three mutations
# of its table, written as CSV, .npz or Parquet, and maybe damaged as bytes; run as --task file
# or ee_file, now and then with a random --cutoff or --time-scale.

ROOT = Path(__file__).resolve().parents[1]


def _base(name: str, rows: int = 60) -> tuple[list[str], list[list[str]]]:
    lines = (ROOT / "scenarios" / "recorded" / name).read_text().splitlines()
    return lines[0].split(","), [line.split(",") for line in lines[1 : rows + 1]]


BASES = {"file": _base("panda_logged.csv"), "ee_file": _base("panda_tcp.csv")}
CELLS = st.one_of(
    number_texts,
    text,
    st.sampled_from(["", " ", "nan", "-inf", "9" * 400, "1e999", "-0", "0x10", "1_000", "١",
                     "\x00", "1e-320", "2.5e308", "\u00e9", '"', "#"]),
)  # fmt: skip
NAMES = st.one_of(
    text,
    st.sampled_from(["", "time", "x", "q", "qw", "q0", "joints", "panda_joint1", "time[s]",
                     "panda_joint1_vel", "position", "quat", "time ", "\ufefftime"]),
)  # fmt: skip
TABLE_MUTATIONS = ["cell", "cell", "drop-field", "extra-field", "rename", "duplicate-column",
                   "drop-column", "many-columns", "swap-rows", "scale-time",
                   "few-rows"]  # fmt: skip
BYTE_MUTATIONS = ["none", "none", "none", "truncate", "overwrite", "empty", "npy-magic",
                  "latin-1", "bom"]  # fmt: skip


def _mutate_table(draw, header: list[str], rows: list[list[str]]) -> None:
    kind = draw(st.sampled_from(TABLE_MUTATIONS))
    width = len(header)
    j = draw(st.integers(0, width - 1))
    if kind == "cell" and rows:
        row = draw(st.integers(0, len(rows) - 1))
        if j < len(rows[row]):
            rows[row][j] = draw(CELLS)
    elif kind == "drop-field" and rows:
        rows[draw(st.integers(0, len(rows) - 1))][-1:] = []
    elif kind == "extra-field" and rows:
        rows[draw(st.integers(0, len(rows) - 1))].append(draw(CELLS))
    elif kind == "rename":
        header[j] = draw(NAMES | st.sampled_from(header))
    elif kind == "duplicate-column":
        header.append(header[j])
        for r in rows:
            r.append(r[j] if j < len(r) else "0")
    elif kind == "drop-column" and width > 1:
        del header[j]
        for r in rows:
            del r[j : j + 1]
    elif kind == "many-columns":
        extra = draw(st.integers(1, 3000))
        header.extend(f"c{k}" for k in range(extra))
        for r in rows:
            r.extend(["0"] * extra)
    elif kind == "swap-rows" and len(rows) > 2:
        a, b = draw(st.integers(0, len(rows) - 1)), draw(st.integers(0, len(rows) - 1))
        rows[a], rows[b] = rows[b], rows[a]
    elif kind == "scale-time":
        factor = draw(st.sampled_from([1e3, 1e6, 1e9, 1e-9, -1.0, 0.0]))
        for r in rows:
            with contextlib.suppress(ValueError, IndexError):
                r[0] = repr(float(r[0]) * factor)
    elif kind == "few-rows":
        del rows[draw(st.integers(0, 7)) :]


def _csv_bytes(draw, header, rows) -> bytes:
    lines = [",".join(header)] + [",".join(r) for r in rows]
    if draw(st.booleans()):  # comments and blank lines here and there
        for _ in range(draw(st.integers(0, 3))):
            lines.insert(draw(st.integers(0, len(lines))), draw(st.sampled_from(["", "# note"])))
    return ("\n".join(lines) + "\n").encode("utf-8", "surrogatepass")


def _arrays(draw, header, rows) -> dict:
    """The table's columns as arrays: numbers where every cell reads as one, else strings."""
    out = {}
    for j, name in enumerate(header):
        cells = [r[j] if j < len(r) else "" for r in rows]
        try:
            col = np.array([float(c) for c in cells])
        except ValueError:
            col = np.array(cells)
        out[name] = col
    if out and draw(st.booleans()):  # the .npz's own faults
        name = draw(st.sampled_from(sorted(out)))
        fault = draw(st.sampled_from(["length", "object", "complex", "2-D", "scalar", "matrix"]))
        col = out[name]
        if fault == "length":
            out[name] = col[: draw(st.integers(0, max(len(col) - 1, 0)))]
        elif fault == "object":
            out[name] = np.array([{"v": c} for c in col] or [None], dtype=object)
        elif fault == "complex":
            out[name] = col.astype(complex) if col.dtype.kind == "f" else col
        elif fault == "2-D":
            out[name] = col.reshape(-1, 1)
        elif fault == "scalar":
            out[name] = (col[:1] if len(col) else np.zeros(1)).reshape(())  # a table of no row too
        else:  # the joints as a matrix q, maybe named
            joints = [h for h in out if h.startswith("panda_joint") and not h.endswith("_vel")]
            if joints and all(out[h].dtype.kind == "f" for h in joints):
                q = [out.pop(h) for h in joints]
                with contextlib.suppress(ValueError):
                    out["q"] = np.column_stack(q)
                    if draw(st.booleans()):
                        out["joints"] = np.array(joints[: draw(st.integers(0, len(joints)))])
    return out


def _npz_bytes(draw, header, rows) -> bytes:
    buffer = io.BytesIO()
    arrays = {k: v for k, v in _arrays(draw, header, rows).items() if k and k.isprintable()}
    np.savez(buffer, **arrays)  # an object array is pickled: the reader must never unpickle
    return buffer.getvalue()


def _parquet_bytes(draw, header, rows) -> bytes | None:
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return None
    arrays = {}
    for j, name in enumerate(header):
        cells = [r[j] if j < len(r) else "" for r in rows]
        try:
            arrays[name] = pa.array([float(c) for c in cells])
        except ValueError:
            arrays[name] = pa.array(cells)
    buffer = io.BytesIO()
    pq.write_table(pa.Table.from_arrays(list(arrays.values()), names=list(arrays)), buffer)
    return buffer.getvalue()


def _damage(draw, data: bytes) -> bytes:
    kind = draw(st.sampled_from(BYTE_MUTATIONS))
    if kind == "truncate" and data:
        return data[: draw(st.integers(0, len(data) - 1))]
    if kind == "overwrite" and data:
        at = draw(st.integers(0, len(data) - 1))
        return data[:at] + draw(st.binary(min_size=1, max_size=64)) + data[at + 64 :]
    if kind == "empty":
        return b""
    if kind == "npy-magic":
        return b"\x93NUMPY" + data[6:]
    if kind == "latin-1" and data:
        at = draw(st.integers(0, len(data) - 1))
        return data[:at] + b"\xe9" + data[at:]
    if kind == "bom":
        return b"\xef\xbb\xbf" + data
    return data


@st.composite
def reference_files(draw) -> tuple[str, str, bytes, list[str]]:
    """(task kind, suffix, the file's bytes, extra flags)."""
    kind = draw(st.sampled_from(sorted(BASES)))
    header, rows = list(BASES[kind][0]), [list(r) for r in BASES[kind][1]]
    for _ in range(draw(st.integers(0, 3))):
        _mutate_table(draw, header, rows)
    suffix = draw(st.sampled_from([".csv", ".csv", ".npz", ".npz", ".parquet"]))
    data = {".csv": _csv_bytes, ".npz": _npz_bytes, ".parquet": _parquet_bytes}[suffix](
        draw, header, rows
    )
    if data is None:  # no pyarrow: a CSV
        suffix, data = ".csv", _csv_bytes(draw, header, rows)
    flags = []
    if draw(st.booleans()):
        flags += [f"--cutoff={draw(number_texts)}"]
    if draw(st.integers(0, 4)) == 0:
        flags += [f"--time-scale={draw(number_texts)}"]
    return kind, suffix, _damage(draw, data), flags


@pytest.mark.filterwarnings("ignore")
@settings(max_examples=150, **SETTINGS)
@given(case=reference_files())
def test_random_bad_reference_files_exit_0_1_or_2_without_a_traceback(case, tmp_path_factory,
                                                                      in_tmp):  # fmt: skip
    kind, suffix, data, flags = case
    folder = tmp_path_factory.mktemp("ref")
    path = folder / f"reference{suffix}"
    path.write_bytes(data)
    out = folder / "out"
    code, err = _run(["--robot", "panda", "--task", kind, "--reference", str(path), *flags,
                      *TAIL, "--out", str(out), "--duration", "0.05"])  # fmt: skip
    _check(code, err, out)
    if code == 2:  # the error names the file it is about (a flag's own error: the flag)
        line = next(ln for ln in err.splitlines() if "error:" in ln)
        assert str(path) in line or "--" in line, line


# ---- random failing user modules (issue 19, item 4) ----------------------------------------
# A user's controller and constraint module with one fault put in where it is imported or
# built (module level, the gains' check, __init__, the factory, evaluate at the first state),
# or its source cut short; named by --controller or --constraint.

USER_MODULE = """\
import sys
from dataclasses import dataclass

import numpy as np

from cobot_uk.constraints.base import Constraint, ConstraintTerms
from cobot_uk.controllers import Controller, Gains
from cobot_uk.errors import InvalidParameterError, ScenarioError
#@module


@dataclass(frozen=True)
class G(Gains):
    kp: float = 1.0

    def __post_init__(self):
        pass
        #@gains


class C(Controller):
    name = "fuzzed"
    Gains = G

    def __init__(self, context, gains=None):
        super().__init__(context, gains)
        #@init

    def compute(self, state, t, task):
        return state.G


class Hold(Constraint):
    def __init__(self, robot):
        self.m, self.n = robot.n, robot.n
        #@constraint

    def evaluate(self, state, t):
        #@evaluate
        return ConstraintTerms(np.eye(self.n), np.zeros(self.n), np.zeros(self.n))

    def joint_reference(self, t):
        return None


def factory(robot):
    #@factory
    return Hold(robot)
"""
PLACES = ["module", "gains", "init", "constraint", "evaluate", "factory"]
FAULTS = st.one_of(
    st.sampled_from(["ValueError", "TypeError", "KeyError", "RuntimeError", "ZeroDivisionError",
                     "AttributeError", "ImportError", "ModuleNotFoundError", "NotImplementedError",
                     "RecursionError", "MemoryError", "OSError", "AssertionError", "Exception",
                     "StopIteration", "GeneratorExit", "InvalidParameterError", "ScenarioError",
                     "SystemExit"]).map(lambda e: f"raise {e}('fuzzed')"),
    st.sampled_from(["1 / 0", "{}['k']", "import fuzz_not_installed_anywhere", "sys.exit(3)",
                     "sys.exit()", "np.zeros(3)[7]", "None.x", "int('x')", "def f(:",
                     "return 42", "return None", "del self.m", "self.n = 2.5", "x = (",
                     "raise", "assert False, 'fuzzed'", "class E(BaseException): pass\n"
                     "        raise E()"]),
)  # fmt: skip
_MODULE_COUNT = iter(range(10**9))


@st.composite
def user_modules(draw) -> tuple[str, str]:
    """(the module's source, the place of its fault)."""
    place = draw(st.sampled_from(PLACES))
    fault = draw(FAULTS)
    indent = "" if place == "module" else "        "
    source = USER_MODULE.replace(f"#@{place}", fault.replace("\n        ", "\n" + indent))
    if draw(st.integers(0, 5)) == 0:  # cut short anywhere
        source = source[: draw(st.integers(0, len(source)))]
    return source, place


@pytest.mark.filterwarnings("ignore")
@settings(max_examples=80, **SETTINGS)
@given(module=user_modules())
def test_random_failing_user_modules_exit_0_1_or_2_without_a_traceback(module, tmp_path_factory,
                                                                       in_tmp):  # fmt: skip
    source, place = module
    folder = tmp_path_factory.mktemp("mods")
    name = f"fuzzed_user_{next(_MODULE_COUNT)}"  # a module once imported stays imported
    (folder / f"{name}.py").write_text(source)
    controller = ["--controller", f"{name}:C"]
    if place in ("constraint", "evaluate", "factory"):
        controller = ["--task", "custom", "--constraint", f"{name}:factory", "--controller",
                      "uk-arc"]  # fmt: skip
    out = folder / "out"
    sys.path.insert(0, str(folder))
    try:
        code, err = _run(["--robot", "joint_module", *TAIL, *controller, "--out", str(out),
                          "--duration", "0.05"])  # fmt: skip
    finally:
        sys.path.remove(str(folder))
    _check(code, err, out)
    if code == 2:
        line = next(ln for ln in err.splitlines() if "error:" in ln)
        assert name in line, line  # the error names the user's module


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
        self._t = 0.0
        what, when, value = BEHAVIOUR
        if what == "reset":
            raise value

    def compute(self, state, t, task):
        self._t = t
        tau = super().compute(state, t, task)
        what, when, value = BEHAVIOUR
        if t + 1e-9 < when:
            return tau
        if what == "raise":
            raise value
        return value if what == "return" else tau

    def diagnostics(self):
        what, when, value = BEHAVIOUR
        if what.startswith("diagnostics") and self._t + 1e-9 >= when:
            if what == "diagnostics-raise":
                raise value
            return value
        return {}
"""


class NoStrError(Exception):
    """A user's exception whose message cannot be made."""

    def __str__(self):
        return 1 / 0


errors = st.sampled_from([
    ValueError("bad"), RuntimeError("x\ny"), ZeroDivisionError(), MemoryError("Unable"),
    IndexError(3), KeyError("k"), AssertionError(), StopIteration(), RecursionError(),
    SystemExit(0), SystemExit(3), SystemExit(None), GeneratorExit(), NotImplementedError(),
    TypeError("t"), OSError(28, "No space left on device"), ImportError("late import"),
    # the package's own error classes, raised by the user's code: its failure all the same
    ScenarioError("mine"), InvalidParameterError("mine"), ControllerError("mine"),
    SimulationDivergedError("mine"), NoStrError(),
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
@settings(max_examples=30, **SETTINGS)  # each example is a run of two controllers (~1 s)
@given(
    behaviour=st.one_of(
        st.tuples(st.just("raise"), st.sampled_from([0.0, 0.02]), errors),
        st.tuples(st.just("reset"), st.just(0.0), errors),
        st.tuples(st.just("return"), st.sampled_from([0.0, 0.02]), returned),
        st.tuples(st.just("diagnostics-raise"), st.sampled_from([0.0, 0.02]), errors),
        st.tuples(st.just("diagnostics"), st.sampled_from([0.0, 0.02]), returned),
    ),
    compiled=st.booleans(),
)
# the refuzz's: the package's own errors raised by the user's code were taken as bad input
# (exit 2), an exception whose __str__ raises as a bug, a diagnostics() of text passed
@example(behaviour=("raise", 0.02, ScenarioError("mine")), compiled=False)
@example(behaviour=("reset", 0.0, InvalidParameterError("mine")), compiled=True)
@example(behaviour=("raise", 0.02, NoStrError()), compiled=False)
@example(behaviour=("diagnostics", 0.02, "nope"), compiled=False)
def test_a_controller_of_ones_own_that_misbehaves_is_a_failed_run_with_its_results(
    behaviour, compiled, tmp_path_factory, in_tmp, monkeypatch
):
    folder = tmp_path_factory.mktemp("own")
    (folder / "drawn_controller.py").write_text(COMMANDS)
    monkeypatch.syspath_prepend(str(folder))
    monkeypatch.setenv("COBOT_UK_COMPILED", "1" if compiled else "0")
    from cobot_uk.imports import load_object

    # imported as the command imports it (a module imported before it is imported afresh)
    drawn = load_object("drawn_controller:Drawn", "--controller")
    monkeypatch.setattr(sys.modules[drawn.__module__], "BEHAVIOUR", behaviour)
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
    what, _, value = behaviour
    # a failed run, but where its compute returns a finite torque command of the arm's 1 joint,
    # or its diagnostics {} (it declares none: {} is all it may give)
    valid = (what == "return" and command_problem(value, 1) is None
             and np.isfinite(value).all()) or (
        what == "diagnostics" and isinstance(value, dict) and not value)  # fmt: skip
    assert code == (0 if valid else 1), err  # never bad input: the input was good
    doc = json.loads((out / "metrics.json").read_text())
    assert list(doc["controllers"]) == ["pid", "drawn_controller:Drawn"]  # both kept
    assert doc["controllers"]["pid"]["completed"] and doc["controllers"]["pid"]["steps"] == 50
    drawn = doc["controllers"]["drawn_controller:Drawn"]
    if not valid:
        (line,) = [x for x in err.splitlines() if x.startswith("error:")]
        assert "drawn_controller:Drawn" in line
        assert drawn["completed"] is False and drawn["steps"] in (0, 20)
        if what in ("raise", "reset", "diagnostics-raise"):
            method = {"raise": "compute", "diagnostics-raise": "diagnostics"}.get(what, what)
            assert "failed at t = " in line and (
                f"its {method} raised {type(behaviour[2]).__name__}: ") in line  # fmt: skip
        elif what == "diagnostics":  # what was expected said
            assert "failed at t = " in line and "its diagnostics returned" in line
            assert "diagnostics() returns a dict of the names" in line
        else:  # not a torque vector (what was expected said), or a non-finite one
            assert ("failed at t = " in line and "its compute returned" in line
                    and "shape (1,)" in line) or "diverged" in line  # fmt: skip
    else:
        assert drawn["completed"] and doc["status"] == "complete"


# ---- a user's gains, module fields and URDF inertials: refused by their own checks ----------


@settings(max_examples=200, deadline=None)
@given(kp=anything, kd=anything)
def test_a_users_gains_are_finite_numbers_of_their_annotation_or_refused_naming_the_field(kp, kd):
    """Gains.from_mapping checks a user's gains as the library's are checked: a ``float`` field
    holds one finite number, a ``Gain`` field a finite number or a list of them."""
    from dataclasses import dataclass

    from cobot_uk.controllers import Gains
    from cobot_uk.controllers.base import Gain
    from cobot_uk.errors import CobotUKError

    @dataclass(frozen=True)
    class UserGains(Gains):
        kp: float = 1.0
        kd: Gain = 0.1

    UserGains.__module__ = "users_own_controller"  # a user's class, not the library's
    try:
        gains = UserGains.from_mapping({"kp": kp, "kd": kd}, where="controllers.mine:PD")
    except CobotUKError as exc:
        message = str(exc)
        assert message.startswith("controllers.mine:PD: "), message
        assert "kp" in message or "kd" in message, message
        return
    assert isinstance(gains.kp, (int, float)) and not isinstance(gains.kp, bool)
    assert math.isfinite(gains.kp)
    kd = gains.kd if isinstance(gains.kd, tuple) else (gains.kd,)
    assert all(isinstance(x, (int, float)) and math.isfinite(x) for x in kd), gains.kd


@settings(max_examples=200, deadline=None)
@given(key=st.sampled_from(sorted(MODULE_FIELDS)), value=floats | ints)
@example(key="ratio", value=1e308)  # the fuzz's: N^2 J overflowed (OverflowError)
@example(key="k_t", value=1e308)
def test_a_module_field_is_refused_naming_it_or_gives_finite_derived_quantities(key, value):
    """Every [plant.modules] field is bounded by its physical range: a value either is refused
    naming the field, or the module's reflected inertia and damping, joint torque constant and
    torque limit are finite (1e308 once overflowed in N^2 J)."""
    from cobot_uk.actuators.params import apply_module_overrides, load_module
    from cobot_uk.errors import CobotUKError

    module = load_module("tbm6025_csf17")
    try:
        (out,) = apply_module_overrides([module], {key: value}, "plant.modules", ("j1",))
    except CobotUKError as exc:
        part, attr = MODULE_FIELDS[key]
        assert f"{part}.{attr}" in str(exc) and "plant.modules" in str(exc), str(exc)
        return
    derived = (out.reflected_inertia, out.reflected_damping, out.joint_torque_constant,
               out.torque_limit)  # fmt: skip
    assert all(math.isfinite(x) for x in derived), (key, value, derived)


@settings(max_examples=200, deadline=None)
@given(mass=floats, moments=st.lists(floats, min_size=6, max_size=6))
@example(mass=0.0, moments=[0.0, 0.0, 0.0, 0.0, 1.1110354586872596e308, 1.1110354586872598e308])
def test_a_urdf_inertial_is_a_rigid_bodys_or_refused_naming_the_link(mass, moments):
    """check_values accepts a link's mass and inertia only where a rigid body has them: a
    finite mass in [0, 1e4] kg, a finite, positive semi-definite inertia whose principal
    moments keep the triangle inequality; else its error names the link and the element."""
    from cobot_uk.errors import ModelError
    from cobot_uk.robots.urdf import check_values

    ixx, ixy, ixz, iyy, iyz, izz = moments
    urdf = (
        '<robot name="r"><link name="base"/><link name="l2"><inertial>'
        f'<mass value="{mass!r}"/><inertia ixx="{ixx!r}" ixy="{ixy!r}" ixz="{ixz!r}" '
        f'iyy="{iyy!r}" iyz="{iyz!r}" izz="{izz!r}"/></inertial></link>'
        '<joint name="j" type="revolute"><parent link="base"/><child link="l2"/>'
        '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>'
    )
    try:
        check_values(urdf)
    except ModelError as exc:
        assert "link 'l2' <inertial>" in str(exc), str(exc)
        return
    assert math.isfinite(mass) and 0.0 <= mass <= 1e4
    matrix = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    assert np.all(np.isfinite(matrix)) and np.all(np.abs(matrix) <= 1e4)  # (1e308 overflowed)
    low, mid, high = np.linalg.eigvalsh(matrix)
    scale = max(abs(high), abs(low), 1e-300)
    assert low >= -1e-8 * scale and low + mid >= high - 1e-5 * scale
