"""``run_arm.py``: simulate a joint-module robot under several controllers and compare them.

Parse, load, build, run, write: the work is done by the library; this module only wires it.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
import time
from contextlib import ExitStack
from dataclasses import replace
from pathlib import Path
from typing import NamedTuple

from cobot_uk.analysis.metrics import (
    joint_limit_margin,
    json_default,
    metrics_document,
    metrics_unit,
    tracking_metrics,
)
from cobot_uk.cli.common import (
    EXIT_OK,
    EXIT_STATUS_HELP,
    RunFailedError,
    deferred_interrupt,
    guarded,
    seed_int,
)
from cobot_uk.cli.progress import ProgressBar
from cobot_uk.controllers import CONTROLLERS, controller_class
from cobot_uk.errors import (
    CobotUKError,
    ControllerError,
    ScenarioError,
    SimulationDivergedError,
    UnknownNameError,
)
from cobot_uk.kernel_cache import compile_note
from cobot_uk.outputs import INCOMPLETE_FILE, OutputFolder
from cobot_uk.robots import ROBOTS
from cobot_uk.scenario import Scenario, build_simulation, scenario_from_mapping
from cobot_uk.scenario.build import module_data, resolve_robot
from cobot_uk.scenario.defaults import default_path, urdf_data, urdf_path
from cobot_uk.scenario.overrides import apply_overrides, blamed, check_overrides, parse_override
from cobot_uk.scenario.recorded import format_report
from cobot_uk.scenario.schema import FILE_TASK_KINDS, QUAT_ORDERS, TASK_KINDS, scenario_data
from cobot_uk.simulation.result import LOG_FORMATS, require_pyarrow
from cobot_uk.simulation.runner import SimulationInterruptedError
from cobot_uk.trajectories.reference_file import ReferenceFileError
from cobot_uk.trajectories.samples import ANGLE_UNITS

DEFAULT_CONTROLLERS = "uk-arc,uk-arc-bl,pid,smc,asmc,ctc"
DEFAULT_ROBOT = "panda"


def _finite(flag: str, *, nonnegative: bool = False, positive: bool = False):
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{flag} must be a number, got {text!r}") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"{flag} must be finite, got {text!r}")
        if nonnegative and value < 0:
            raise argparse.ArgumentTypeError(f"{flag} must be >= 0, got {text!r}")
        if positive and value <= 0:
            raise argparse.ArgumentTypeError(f"{flag} must be > 0, got {text!r}")
        return value

    return parse


def _vector3(flag: str):
    def parse(text: str) -> tuple[float, float, float]:
        parts = text.split(",")
        if len(parts) != 3:
            raise argparse.ArgumentTypeError(f"{flag} must be three numbers X,Y,Z, got {text!r}")
        return tuple(_finite(flag)(x) for x in parts)

    return parse


def _plane(text: str):
    if text in ("xy", "yz", "xz"):
        return text
    try:
        return _vector3("--plane")(text)
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(
            f"--plane must be xy, yz, xz or a normal NX,NY,NZ, got {text!r}"
        ) from None


def _angle_unit(text: str) -> str:
    if text in ANGLE_UNITS:
        return text
    raise argparse.ArgumentTypeError(
        f"--angle-unit must be {' or '.join(ANGLE_UNITS)} (the joint file's angles), got {text!r}"
    )


def _quat_order(text: str) -> str:
    if text in QUAT_ORDERS:
        return text
    raise argparse.ArgumentTypeError(
        f"--quat-order must be {' or '.join(QUAT_ORDERS)} (the order of an end-effector file's "
        f"quaternion components: w first, or last as scipy and ROS write them), got {text!r}"
    )


def _override(text: str):
    try:
        return parse_override(text)
    except ScenarioError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _constraint(text: str) -> str:
    if ":" in text and all(text.partition(":")[::2]):
        return text
    raise argparse.ArgumentTypeError(
        f"--constraint must be an import path package.module:factory, got {text!r}"
    )


def is_urdf(text: str) -> bool:
    return text.endswith(".urdf") or text.startswith("package://")


def _robot(text: str) -> str:
    if text in ROBOTS or is_urdf(text):
        return text
    raise argparse.ArgumentTypeError(
        f"--robot must be one of {', '.join(sorted(ROBOTS))} or a URDF file (*.urdf), got {text!r}"
    )


def _modules(text: str):
    parts = [p.strip() for p in text.split(",")]
    if not all(parts):
        raise argparse.ArgumentTypeError(f"--modules has an empty entry: {text!r}")
    if any("=" in p for p in parts):
        if not all(p.count("=") == 1 for p in parts):
            raise argparse.ArgumentTypeError(
                f"--modules JOINT=MODULE,...: every entry needs one '=', got {text!r}"
            )
        return dict(p.split("=") for p in parts)
    return parts[0] if len(parts) == 1 else tuple(parts)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        description="Simulate a joint-module robot in MuJoCo under the UK adaptive robust "
        "controller and baselines; print and write metrics, logs and plots.",
        epilog=EXIT_STATUS_HELP,
    )
    p.add_argument(
        "--robot",
        type=_robot,
        metavar="NAME|PATH.urdf",
        help=f"robot: {', '.join(sorted(ROBOTS))} (default {DEFAULT_ROBOT}), or a "
        "URDF file of your own arm (or package://example-robot-data/robots/...)",
    )
    p.add_argument(
        "--modules",
        type=_modules,
        metavar="auto|NAME|N1,N2,...|JOINT=NAME,...",
        help="with a URDF robot: the joint module of every joint (default auto: the "
        "smallest module that delivers each joint's URDF effort limit)",
    )
    p.add_argument("--task", choices=TASK_KINDS,
                   help="joint task (sine, step, p2p), end-effector task (circle, line, eight, "
                   "plane, pose), or one recorded in a file (file: joints, ee_file: the end "
                   "effector's pose; with --reference); default sine")  # fmt: skip
    p.add_argument(
        "--reference",
        metavar="PATH",
        help="--task file / ee_file: the recorded samples (CSV, .npz, or Parquet with pyarrow): "
        "a time column [s] and the joints' names (<joint>_vel, <joint>_acc optional), or x, y, "
        "z [m] with an optional quaternion: qw, qx, qy, qz by name, or q0, q1, q2, q3 in the "
        "order of --quat-order (default w, x, y, z)",
    )
    p.add_argument(
        "--time-scale",
        type=_finite("--time-scale", positive=True),
        metavar="S",
        help="recorded task: play the file S times slower (2: half the speed; 0.5: twice as "
        "fast); default 1",
    )
    p.add_argument(
        "--cutoff",
        type=_finite("--cutoff", nonnegative=True),
        metavar="HZ",
        help="recorded task: the fit's smoothing, a sine of HZ kept at about half its "
        "amplitude (45 %%; 62 %% where the file gives velocities) (default 4; 0: the spline "
        "passes through every sample)",
    )
    p.add_argument(
        "--angle-unit",
        type=_angle_unit,
        metavar="rad|deg",
        help="--task file only: the unit of the joint file's positions, velocities and "
        "accelerations (default rad; deg: a file in degrees, task.angle_unit in a scenario)",
    )
    p.add_argument(
        "--hold-last",
        action="store_true",
        help="recorded task: a --duration beyond the file's end holds its last sample at rest "
        "(task.hold_last; without it a run longer than the file is refused)",
    )
    p.add_argument(
        "--quat-order",
        type=_quat_order,
        metavar="wxyz|xyzw",
        help="--task ee_file: the order of a quaternion whose columns do not name their "
        "components (q0..q3, or an .npz array quat (N, 4)): wxyz (the default) or xyzw (scipy's "
        "as_quat(), ROS); columns qw, qx, qy, qz are read by name (task.quat_order)",
    )
    p.add_argument(
        "--constraint",
        type=_constraint,
        metavar="PKG.MOD:FACTORY",
        help="--task custom: a constraint of your own, factory(robot, **options) by import path "
        "(options: --set task.constraint_options.NAME=VALUE); run with the arm's circle "
        "scenario's plant, model and task-space controllers",
    )
    p.add_argument("--scenario", type=Path, help="scenario TOML file (see scenarios/)")
    p.add_argument(
        "--set",
        type=_override,
        action="append",
        metavar="KEY=VALUE",
        help="set a scenario key, as in the TOML file (repeatable): --set plant.payload_kg=1.5 "
        '--set controllers.pid.kp=300; VALUE is a TOML value (1.5, [1, 2], true, "text"; a '
        "bare word is a string), checked as the file's would be; a path is relative to the "
        "current folder",
    )
    p.add_argument(
        "--controller",
        help="comma-separated controllers (default: those with a [controllers.NAME] table in "
        f"the scenario, else {DEFAULT_CONTROLLERS}; and any whose gains a --set sets); "
        f"available: {', '.join(CONTROLLERS)}, or a class of your own by import path "
        "package.module:Class",
    )
    # the spelling of campaign.py's flag, accepted so that one name works in every command
    p.add_argument("--controllers", dest="controllers_alias", help=argparse.SUPPRESS)
    p.add_argument(
        "--payload",
        type=_finite("--payload", nonnegative=True),
        metavar="KG",
        help="true payload at the flange / link tip, unknown to the controllers",
    )
    p.add_argument(
        "--amplitude",
        type=_finite("--amplitude"),
        metavar="DEG",
        help="sine amplitude (every joint)",
    )
    p.add_argument(
        "--period", type=_finite("--period", positive=True), metavar="S", help="sine period"
    )
    p.add_argument(
        "--initial-offset",
        type=_finite("--initial-offset"),
        metavar="DEG",
        help="initial incompatibility q(0) - q_d(0) (every joint)",
    )
    p.add_argument("--duration", type=_finite("--duration", positive=True), metavar="S")
    p.add_argument(
        "--size",
        type=_finite("--size", positive=True),
        metavar="M",
        help="end-effector task: circle radius, line length, eight half-width [m]",
    )
    p.add_argument(
        "--centre",
        type=_vector3("--centre"),
        metavar="X,Y,Z",
        help="end-effector task: path centre relative to the home position [m]",
    )
    p.add_argument(
        "--plane",
        type=_plane,
        metavar="xy|yz|xz|NX,NY,NZ",
        help="end-effector task: the path's plane (name or normal vector)",
    )
    p.add_argument(
        "--speed",
        type=_finite("--speed", positive=True),
        metavar="M/S",
        help="end-effector task: speed along the path (sets the period)",
    )
    p.add_argument("--seed", type=seed_int("--seed"), metavar="N",
                   help="seed of the true link-mass deviations (plant.mass_spread)")  # fmt: skip
    p.add_argument(
        "--out",
        type=str,
        metavar="DIR",
        help="output folder (default: a fresh folder under runs/)",
    )
    p.add_argument("--overwrite", action="store_true",
                   help="replace a non-empty --out folder whole (else it is refused)")  # fmt: skip
    p.add_argument(
        "--log-format",
        choices=LOG_FORMATS,
        default="csv",
        help="the logs/NAME.* files: csv (the default) or parquet (needs pyarrow); either way "
        "each column's name carries its unit, time[s], q[JOINT][rad], ...",
    )
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument(
        "--no-animation",
        action="store_true",
        help="skip the HTML animation (animation.html, of the first controller)",
    )
    p.add_argument(
        "--viz",
        action="store_true",
        help="stream each run to a live meshcat viewer at real time (prints its URL)",
    )
    return p  # fmt: skip


# the scenario key each flag sets: a --set of the same key (or a table holding it) is refused
FLAG_KEYS = (
    ("robot", "--robot", ("robot", "name")),
    ("robot", "--robot", ("robot", "urdf")),
    ("modules", "--modules", ("robot", "modules")),
    ("task", "--task", ("task", "kind")),
    ("constraint", "--constraint", ("task", "constraint")),
    ("reference", "--reference", ("task", "reference")),
    ("time_scale", "--time-scale", ("task", "time_scale")),
    ("cutoff", "--cutoff", ("task", "cutoff_hz")),
    ("angle_unit", "--angle-unit", ("task", "angle_unit")),
    ("quat_order", "--quat-order", ("task", "quat_order")),
    ("hold_last", "--hold-last", ("task", "hold_last")),
    ("amplitude", "--amplitude", ("task", "amplitude_deg")),
    ("period", "--period", ("task", "period_s")),
    ("initial_offset", "--initial-offset", ("task", "initial_offset_deg")),
    ("duration", "--duration", ("task", "duration_s")),
    ("size", "--size", ("task", "size_m")),
    ("centre", "--centre", ("task", "centre_m")),
    ("plane", "--plane", ("task", "plane")),
    ("speed", "--speed", ("task", "speed_m_s")),
    ("payload", "--payload", ("plant", "payload_kg")),
    ("seed", "--seed", ("plant", "seed")),
)
# the shipped scenario whose plant, model and gains a task without a file of its own runs
BASE_TASK = {"file": "sine", "ee_file": "circle", "custom": "circle"}


class Resolved(NamedTuple):
    """The scenario the flags ask for, and the controllers it runs without --controller."""

    scenario: Scenario
    controllers: tuple[str, ...]


def resolve_scenario(args: argparse.Namespace) -> Scenario:
    return resolve(args).scenario


def resolve(args: argparse.Namespace) -> Resolved:
    """The scenario: its file (--scenario, or the shipped one of --robot and --task), the
    --set keys set into it before the schema reads it, then the other flags."""
    overrides = list(getattr(args, "set", None) or [])
    check_overrides(overrides)
    for attr, flag, key in FLAG_KEYS:
        if getattr(args, attr, None) in (None, False):
            continue
        for o in overrides:
            if o.within(key):
                raise ScenarioError(
                    f"{flag} and --set {o.key} both set {'.'.join(key)}; give one of them"
                )
    data, where = _raw_scenario(args)
    tables = data.get("controllers")
    file_has_controllers = isinstance(tables, dict) and bool(tables)
    data = apply_overrides(data, overrides)
    data = _raw_recorded_flags(args, data)
    scenario = _parse(data, where, overrides, args)
    if args.scenario is not None:
        if args.robot is not None and args.robot != scenario.robot.name:
            raise ScenarioError(
                f"--robot {args.robot} contradicts the scenario's robot "
                f"{scenario.robot.name!r}; drop one of them"
            )
        if args.task is not None and args.task != scenario.task.kind:
            raise ScenarioError(
                f"--task {args.task} contradicts the scenario's task {scenario.task.kind!r}; "
                "drop one of them"
            )
        if args.constraint is not None:
            if scenario.task.kind != "custom":
                raise ScenarioError(
                    f"--constraint applies to a custom task (task.kind = 'custom'), not to "
                    f"{scenario.task.kind!r}"
                )
            scenario = replace(scenario, task=replace(scenario.task, constraint=args.constraint))
    task_table = data.get("task")
    sets_duration = isinstance(task_table, dict) and "duration_s" in task_table
    scenario = _flags(args, _recorded_flags(args, scenario, sets_duration))
    if file_has_controllers:
        default = tuple(scenario.controllers)
    else:  # the six defaults, and any controller a --set gives gains to
        default = tuple(dict.fromkeys([*DEFAULT_CONTROLLERS.split(","), *scenario.controllers]))
    return Resolved(scenario, default)


def _raw_scenario(args: argparse.Namespace) -> tuple[dict, str]:
    """The scenario's raw mapping before --set (paths in it absolute, or relative to the
    current folder where given on the command line) and the file it comes from."""
    urdf = args.robot is not None and is_urdf(args.robot)
    if args.modules is not None and not urdf:
        raise ScenarioError("--modules goes with --robot PATH.urdf (a user's arm)")
    if args.constraint is not None and args.scenario is None and args.task != "custom":
        raise ScenarioError(
            "--constraint goes with --task custom (a constraint of one's own), or with a "
            "--scenario file of task kind 'custom'"
        )
    kind = args.task or "sine"
    if urdf:
        if args.scenario is not None:
            raise ScenarioError(
                "--robot PATH.urdf and --scenario: give the URDF in the scenario's [robot] "
                "table (robot.urdf) instead"
            )
        path = args.robot
        if not path.startswith("package://"):
            if not Path(path).is_file():
                raise ScenarioError(f"--robot {path}: no such URDF file")
            path = str(Path(path).resolve())
        base = BASE_TASK.get(kind, kind)
        data, where = urdf_data(base), str(urdf_path(base))
        data["robot"] = {"urdf": path, "modules": args.modules or "auto"}
    elif args.scenario is not None:
        return scenario_data(args.scenario), str(args.scenario)
    else:
        robot = args.robot or DEFAULT_ROBOT
        try:
            file = default_path(robot, BASE_TASK.get(kind, kind))
        except UnknownNameError:
            if kind != "custom":
                raise
            file = default_path(robot, "sine")  # an arm without end-effector tasks
        data, where = scenario_data(file), str(file)
    if kind in FILE_TASK_KINDS:
        data = _as_recorded(data, where, kind, args)
    elif kind == "custom":
        data = _as_custom(data, where, args)
    return data, where


def _as_recorded(data: dict, where: str, kind: str, args: argparse.Namespace) -> dict:
    """``data`` (the arm's sine or circle scenario: its plant, model and gains) with the
    recorded task of ``--reference`` in place of its own."""
    if args.reference is None:
        raise ScenarioError(
            f"--task {kind} needs --reference PATH (a CSV, .npz or Parquet file of recorded "
            "samples)"
        )
    base = scenario_from_mapping(data, where)
    task = {"kind": kind, "reference": args.reference, "kappa": base.task.kappa}
    if kind == "ee_file":  # the posture of a redundant arm's remaining freedom
        task.update(posture_kp=base.task.posture_kp, posture_kd=base.task.posture_kd)
    robot = base.robot.name
    return {**data, "name": f"{robot}_{kind}", "task": task,
            "description": f"{robot} following {args.reference} (the plant, model and gains "
            f"of {base.name})"}  # fmt: skip


def _as_custom(data: dict, where: str, args: argparse.Namespace) -> dict:
    """``data`` (the arm's circle scenario, or its sine one where it has no circle: its plant,
    model and gains) with the constraint of ``--constraint`` as its task, run by the
    controllers that follow task rows."""
    if args.constraint is None:
        raise ScenarioError(
            "--task custom needs --constraint package.module:factory (a constraint of one's "
            "own, called as factory(robot, **task.constraint_options)), or a --scenario file "
            "whose task names one"
        )
    base = scenario_from_mapping(data, where)
    task = {"kind": "custom", "constraint": args.constraint, "duration_s": base.task.duration_s}
    controllers = {k: g for k, g in data.get("controllers", {}).items()
                   if controller_class(k).task_space}  # fmt: skip
    robot = base.robot.name
    return {**data, "name": f"{robot}_custom", "task": task, "controllers": controllers,
            "description": f"{robot} following the constraint {args.constraint} (the plant, "
            f"model and gains of {base.name})"}  # fmt: skip


def _raw_recorded_flags(args: argparse.Namespace, data: dict) -> dict:
    """--hold-last and --quat-order, set before the schema reads the scenario (a file's
    duration beyond its reference is checked there)."""
    task = data.get("task")
    kind = task.get("kind", "sine") if isinstance(task, dict) else None
    changes = {}
    if args.hold_last:
        if kind not in FILE_TASK_KINDS:
            raise ScenarioError(
                f"--hold-last applies to recorded tasks (--task file or ee_file), not to {kind!r}"
            )
        changes["hold_last"] = True
    if args.quat_order is not None:
        if kind != "ee_file":
            raise ScenarioError(
                "--quat-order applies to an end-effector file (--task ee_file), not to "
                f"{kind!r}" + ("; a joint file has no quaternion" if kind == "file" else "")
            )
        changes["quat_order"] = args.quat_order
    return {**data, "task": {**task, **changes}} if changes else data


def _parse(data: dict, where: str, overrides: list, args: argparse.Namespace) -> Scenario:
    """The schema's reading of ``data``; an error a --set caused names the --set."""
    try:
        return scenario_from_mapping(data, where)
    except ScenarioError as exc:
        cause = exc.__cause__
        given = {args.reference, *(o.value for o in overrides if o.path == ("task", "reference"))}
        if isinstance(cause, ReferenceFileError) and cause.path in given:
            raise cause from None  # a file named on the command line names itself
        message = str(exc).removeprefix(f"{where}: ")
        raise set_error(message, overrides) or exc from exc


def set_error(message: str, overrides: list) -> ScenarioError | None:
    """``message`` naming the --set keys it is about (all of them where it names none of
    them), or None without --set."""
    if not overrides:
        return None
    who = blamed(message, overrides) or overrides
    return ScenarioError(f"{', '.join(f'--set {o.key}' for o in who)}: {message}")


def _flags(args: argparse.Namespace, scenario: Scenario) -> Scenario:
    """The task's and the plant's own flags on ``scenario``."""
    task, plant = scenario.task, scenario.plant
    if args.amplitude is not None and task.kind != "sine":
        raise ScenarioError(f"--amplitude applies to the sine task, not to {task.kind!r}")
    if args.period is not None and task.kind in ("step", "p2p", "custom", *FILE_TASK_KINDS):
        raise ScenarioError(f"--period applies to sine and end-effector tasks, not {task.kind!r}")
    if args.amplitude is not None:
        task = replace(task, amplitude_deg=args.amplitude)
    if args.period is not None:
        task = replace(task, period_s=args.period)
    if args.initial_offset is not None:
        task = replace(task, initial_offset_deg=args.initial_offset)
    if args.duration is not None:
        task = replace(task, duration_s=args.duration)
    flags = (("--size", "size_m", args.size), ("--centre", "centre_m", args.centre),
             ("--plane", "plane", args.plane), ("--speed", "speed_m_s", args.speed))  # fmt: skip
    for flag, field, value in flags:
        if value is None:
            continue
        if not task.task_space:
            raise ScenarioError(f"{flag} applies to end-effector tasks, not to {task.kind!r}")
        if task.recorded:
            raise ScenarioError(f"{flag} applies to the generated end-effector tasks; a "
                                "recorded path ('ee_file') is the file's")  # fmt: skip
        task = replace(task, **{field: value})
    if args.payload is not None:
        plant = replace(plant, payload_kg=args.payload)
    if args.seed is not None:
        plant = replace(plant, seed=args.seed)
    return replace(scenario, task=task, plant=plant)


def _recorded_flags(args: argparse.Namespace, scenario: Scenario, sets_duration: bool
                    ) -> Scenario:  # fmt: skip
    """--reference, --time-scale and --cutoff on a recorded task, --angle-unit on a joint file
    (else an error). A new file or time scale also sets a new duration (the file's span),
    unless the scenario file or a --set gives one (``sets_duration``)."""
    task = scenario.task
    if args.angle_unit is not None and task.kind != "file":
        raise ScenarioError(
            f"--angle-unit applies to a joint file (--task file), not to {task.kind!r}"
            + ("; an end-effector path's positions are in metres" if task.kind == "ee_file" else "")
        )
    flags = (("--reference", "reference", args.reference),
             ("--time-scale", "time_scale", args.time_scale),
             ("--cutoff", "cutoff_hz", args.cutoff),
             ("--angle-unit", "angle_unit", args.angle_unit))  # fmt: skip
    changes = {}
    for flag, field, value in flags:
        if value is None:
            continue
        if not task.recorded:
            raise ScenarioError(f"{flag} applies to recorded tasks (--task file or ee_file), "
                                f"not to {task.kind!r}")  # fmt: skip
        changes[field] = value
    if not changes or changes == {"reference": task.reference}:
        return scenario
    if ("reference" in changes or "time_scale" in changes) and not sets_duration:
        changes["duration_s"] = None
    return replace(scenario, task=replace(task, **changes))


def recorded_report(scenario: Scenario, robot):
    """What a recorded task's reference asks of the arm (an ``ee_file`` task: its inverse
    kinematics' joint motion)."""
    from cobot_uk.scenario.recorded import reference_report
    from cobot_uk.scenario.tasks import task_ik

    joint_traj = None
    if scenario.task.kind == "ee_file":
        ik = task_ik(scenario.task, robot, robot.ee_frame, scenario.simulation.dt)
        joint_traj = ik.trajectory
    return reference_report(scenario, robot, joint_traj)


def report_document(report) -> dict:
    doc = report._asdict()
    doc["joints"] = {d.joint: d._asdict() for d in report.joints}
    return doc


def safe_name(name: str) -> str:
    """A controller name as a file name (an import path's ':' and '.' become '_')."""
    return re.sub(r"[^A-Za-z0-9_-]", "_", name)


def log_path(folder: Path, name: str, fmt: str) -> Path:
    """A controller's log in a run's folder: ``logs/NAME.csv`` or ``logs/NAME.parquet``."""
    return folder / "logs" / f"{safe_name(name)}.{fmt}"


def fresh_folder(base: Path, stem: str) -> Path:
    path = base / f"{stem}-{time.strftime('%Y%m%d-%H%M%S')}"
    k = 1
    while path.exists():
        k += 1
        path = base / f"{stem}-{time.strftime('%Y%m%d-%H%M%S')}-{k}"
    return path


def print_table(doc: dict, stream=None) -> None:
    stream = stream or sys.stdout
    unit = doc["unit"]
    if isinstance(unit, dict) and "position" not in unit:  # a constraint's residual alone
        cols = [("rms_error", "rms residual"), ("max_error", "max residual"),
                ("steady_error", "steady resid."), ("sigma_min", "sigma_min")]  # fmt: skip
    elif isinstance(unit, dict):  # an end-effector task
        cols = [("rms_error", "rms pos [mm]"), ("max_error", "max pos [mm]"),
                ("steady_error", "steady [mm]")]  # fmt: skip
        if any("orientation_max_deg" in m for m in doc["controllers"].values()):
            cols.append(("orientation_max_deg", "max rot [deg]"))
        cols += [("sigma_min", "sigma_min")]
    else:
        cols = [("rms_error", f"rms err [{unit}]"), ("max_error", f"max err [{unit}]"),
                ("steady_error", f"steady [{unit}]")]  # fmt: skip
    cols += [("rms_current_A", "rms i_q [A]"), ("current_tv_A_per_s", "TV i_q [A/s]")]
    width = max([10, *map(len, doc["controllers"])])
    head = f"{'controller':{width}s} " + " ".join(f"{label:>14s}" for _, label in cols)
    print(f"\n{doc['robot']} / {doc['task']}  ({doc['scenario']})", file=stream)
    print(head, file=stream)
    print("-" * len(head), file=stream)
    for name, m in doc["controllers"].items():
        vals = " ".join(f"{m.get(key, float('nan')):14.4g}" for key, _ in cols)
        flag = "" if m["completed"] else f"  STOPPED after {m.get('steps', '?')} steps"
        print(f"{name:{width}s} {vals}{flag}", file=stream)


def _json(doc) -> str:
    """JSON text in which a missing number is ``null``, never ``NaN`` or a stand-in zero."""

    def clean(x):
        if isinstance(x, dict):
            return {k: clean(v) for k, v in x.items()}
        if isinstance(x, (list, tuple)):
            return [clean(v) for v in x]
        if isinstance(x, float) and not math.isfinite(x):
            return None
        return x

    return json.dumps(clean(json.loads(json.dumps(doc, default=json_default))), indent=2,
                      allow_nan=False)  # fmt: skip


def controller_names(
    args: argparse.Namespace, scenario: Scenario, default: tuple[str, ...] | None = None
) -> list[str]:
    """--controller's names, or ``default`` (the scenario's [controllers.NAME] tables, else
    the six defaults); a --set of the gains of a controller not run is refused."""
    chosen, flag = args.controller, "--controller"
    alias = getattr(args, "controllers_alias", None)
    if alias is not None:
        if chosen is not None:
            raise ScenarioError(
                "--controller and --controllers are one flag (two spellings); give it once"
            )
        chosen, flag = alias, "--controllers"
    if chosen is None:
        chosen = ",".join(default or scenario.controllers) or DEFAULT_CONTROLLERS
    names = [c.strip() for c in chosen.split(",") if c.strip()]
    if not names:
        raise ScenarioError(f"{flag} needs at least one controller name")
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise ScenarioError(f"{flag} names {', '.join(repeated)} more than once")
    for name in names:
        controller_class(name)
    for o in getattr(args, "set", None) or []:
        if o.path[0] != "controllers":
            continue
        given = o.path[1:2] or (list(o.value) if isinstance(o.value, dict) else [])
        for name in given:
            if name not in names:
                raise ScenarioError(
                    f"--set {o.key} sets the gains of {name}, which {flag} does not run "
                    f"({', '.join(names)}); add it to {flag} or drop the --set"
                )
    return names


def write_results(out: Path, scenario: Scenario, robot, runs: list, gains: dict,
                  not_run: list[str], missing: list[str] = ()) -> dict:  # fmt: skip
    """metrics.json and scenario.json of the runs so far (``runs``: (name, sim, result));
    ``not_run`` the controllers not run, ``missing`` the outputs not written (plots, the
    animation): either makes the status "incomplete"."""
    metrics = {}
    for name, sim, result in runs:
        step = None
        if scenario.task.kind in ("step", "p2p") and result.steps:
            step = (sim.q0, sim.task.trajectory.evaluate(scenario.task.duration_s).q.copy())
        m = tracking_metrics(result, step=step)
        joint, margin = joint_limit_margin(result, robot.lower, robot.upper)
        m.extra.update(closest_joint_limit_deg=margin, closest_joint=joint)
        metrics[name] = m
    doc = metrics_document(
        scenario.robot.name,
        scenario.task.kind,
        metrics,
        unit=metrics_unit(runs[0][2]) if runs else "deg",
        scenario=scenario.name,
        duration_s=scenario.task.duration_s,
        dt=scenario.simulation.dt,
    )
    whole = not not_run and not missing and all(r.completed for _, _, r in runs)
    doc["status"] = "complete" if whole else "incomplete"
    doc["not_run"] = list(not_run)
    doc["missing"] = list(missing)
    for name, _, result in runs:
        entry = doc["controllers"][name]
        entry["gains"] = gains[name]
        entry["steps"] = result.steps
        if not result.completed:
            entry["message"] = result.message
    (out / "metrics.json").write_text(_json(doc))
    (out / "scenario.json").write_text(_json(scenario.to_dict()))
    return doc


def output_files(args: argparse.Namespace) -> tuple[str, ...]:
    """The files a run writes after its logs and metrics: the plots and the animation, as
    the flags ask (their writers are imported here: before the runs, not while the files
    are written)."""
    files: tuple[str, ...] = ()
    if not args.no_plots:
        from cobot_uk.analysis.plots import PLOT_FILES

        files += PLOT_FILES
    if not args.no_animation:
        import cobot_uk.viewer  # noqa: F401 - imported now (a second or two)

        files += ("animation.html",)
    return files


def write_outputs(args: argparse.Namespace, folder: OutputFolder, files: tuple[str, ...],
                  scenario: Scenario, robot, runs: list, gains: dict, failures: list
                  ) -> dict:  # fmt: skip
    """Once the runs are done: metrics.json, the plots and the animation (of the first
    controller that got past its first step), and the folder marked done, or INCOMPLETE
    where a run stopped, a file could not be written, or a Ctrl-C (or an error) came while
    they were written; metrics.json's ``missing`` and INCOMPLETE then name the same files.
    Returns the metrics document."""
    tmp, reasons = folder.tmp, []

    def mark(reason: str) -> None:
        if reason not in reasons:
            reasons.append(reason)
            folder.incomplete(reason)

    skipped = {}
    if "animation.html" in files and not any(r.steps for _, _, r in runs):
        skipped["animation.html"] = "no run got past its first step"
    try:
        doc = write_results(tmp, scenario, robot, runs, gains, [], list(skipped))
        for name, exc in failures:
            mark(f"{name} {_stopped(exc)}: {doc['controllers'][name]['message']}")
        for file, why in skipped.items():
            mark(f"{file} not written: {why}")
        results = [r for _, _, r in runs]
        if not args.no_plots:
            from cobot_uk.analysis.plots import plot_all

            plot_all(results, tmp)
        if "animation.html" in files and "animation.html" not in skipped:
            from cobot_uk.viewer import save_animation

            name, shown = next((n, r) for n, _, r in runs if r.steps)
            if shown is not results[0]:
                print(f"animation.html shows {name} ({runs[0][0]} stopped at its first step)",
                      file=sys.stderr)  # fmt: skip
            save_animation(robot, shown, tmp / "animation.html")
    except BaseException as exc:  # Ctrl-C (or an error) while the outputs are written
        missing = [f for f in files if not (tmp / f).exists()]
        with deferred_interrupt():  # metrics.json whole, saying what INCOMPLETE says
            doc = write_results(tmp, scenario, robot, runs, gains, [], missing)
        for name, exc_ in failures:
            mark(f"{name} {_stopped(exc_)}: {doc['controllers'][name]['message']}")
        why = ("interrupted (Ctrl-C)" if isinstance(exc, KeyboardInterrupt)
               else f"stopped by {type(exc).__name__}: {exc}")  # fmt: skip
        unwritten = [f for f in missing if f not in skipped]
        for file, why_not in skipped.items():
            mark(f"{file} not written: {why_not}")
        if unwritten:
            mark(f"{why} while the plots and the animation were written; not written: "
                 f"{', '.join(unwritten)}")  # fmt: skip
        elif not isinstance(exc, KeyboardInterrupt):
            mark(why)
        elif doc["status"] == "complete":
            folder.done()  # all written: a Ctrl-C now leaves it whole
        raise
    folder.done()
    return doc


def _stopped(exc: Exception) -> str:
    """'failed' for a controller's own error, 'diverged' for a divergence."""
    return "failed" if isinstance(exc, ControllerError) else "diverged"


def failure_error(failures: list, placed: Path) -> RunFailedError:
    """The one line of a run in which controllers diverged or failed: each failure's message
    (its time and its exception), where the logs are."""
    diverged = [n for n, e in failures if _stopped(e) == "diverged"]
    failed = [(n, e) for n, e in failures if _stopped(e) == "failed"]
    parts = []
    if diverged:
        parts.append(f"{len(diverged)} run(s) diverged ({', '.join(diverged)})")
    if failed:
        parts.append(f"{len(failed)} run(s) failed: "
                     + "; ".join(f"{n}: {e}" for n, e in failed))  # fmt: skip
    where = f"their logs are kept and {placed}/{INCOMPLETE_FILE} says so"
    traces = [str(traceback_path(placed, n)) for n, e in failed if e.traceback]
    if traces:
        where += f" (the traceback{'s' * (len(traces) > 1)}: {', '.join(traces)})"
    return RunFailedError(f"{'; '.join(parts)}; {where}")


def traceback_path(folder: Path, name: str) -> Path:
    """Where a failed controller's traceback is kept: ``logs/NAME.traceback.txt``."""
    return folder / "logs" / f"{safe_name(name)}.traceback.txt"


@guarded
def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    # everything is checked before any folder is made or any viewer started
    if args.log_format == "parquet":
        try:
            require_pyarrow()
        except ImportError as exc:
            raise ScenarioError(f"--log-format parquet: {exc}; or give --log-format csv") from None
    resolved = resolve(args)
    scenario = resolved.scenario
    names = controller_names(args, scenario, resolved.controllers)
    source = str(args.scenario) if args.scenario is not None else f"scenario {scenario.name!r}"
    try:  # errors found only now still name the file they come from
        robot = resolve_robot(scenario)
        module_data(scenario, robot)  # module overrides checked against the joints now
        sims = {}
        with compile_note():  # the first run after an install or an edit: one line, compiling
            for name in names:
                sims[name] = build_simulation(scenario, name, robot=robot)
                sims[name].check_memory(scenario.task.duration_s)
            for sim in sims.values():
                sim.compile_kernels()
        report = recorded_report(scenario, robot) if scenario.task.recorded else None
    except CobotUKError as exc:
        # a reference file given with --reference names itself, as when it is read earlier
        # (resolve_scenario); one named by a scenario file is prefixed by that file's path
        if str(exc).startswith(source) or (
            isinstance(exc, ReferenceFileError) and args.reference is not None
        ):
            raise
        overrides = args.set or []
        if blamed(str(exc), overrides):  # a value of a --set: the error names it
            raise set_error(str(exc), overrides) from exc
        raise ScenarioError(f"{source}: {exc}") from exc
    if report is not None:
        print(format_report(report), flush=True)
    if args.out is not None and not args.out.strip():
        raise ScenarioError("--out: the folder name is empty")
    out = Path(args.out) if args.out is not None else fresh_folder(
        Path("runs"), f"{safe_name(scenario.robot.name)}-{scenario.task.kind}")  # fmt: skip
    folder = OutputFolder(out, overwrite=args.overwrite)
    files = output_files(args)  # (and their writers imported now, before the folder is made)
    try:
        with ExitStack() as stack:
            live = None
            if args.viz:
                from cobot_uk.viewer.live import live_viewer
                from cobot_uk.viewer.scene import RobotScene

                vis = stack.enter_context(live_viewer())
                live = (vis, RobotScene(robot))
                live[1].draw(vis)
                live[1].set_camera(vis)
                print("meshcat viewer (open it now to watch the runs):", vis.url(), flush=True)
            tmp = stack.enter_context(folder)
            runs, gains, failures = [], {}, []
            try:
                (tmp / "logs").mkdir()
                if report is not None:
                    (tmp / "reference.json").write_text(_json(report_document(report)))
                for name in names:
                    sim = sims[name]
                    gains[name] = sim.effective_gains()
                    trace = ""
                    try:
                        result = sim.run(scenario.task.duration_s, progress=ProgressBar(name))
                    except (SimulationDivergedError, ControllerError) as exc:
                        result, trace = exc.result, getattr(exc, "traceback", "")
                        failures.append((name, exc))
                        print(f"\n{name}: {exc}", file=sys.stderr)
                    except SimulationInterruptedError as exc:
                        with deferred_interrupt():
                            exc.result.save(log_path(tmp, name, args.log_format),
                                            args.log_format)  # fmt: skip
                            runs.append((name, sim, exc.result))
                        folder.incomplete(f"{name} interrupted after {exc.result.steps} steps")
                        raise KeyboardInterrupt from None
                    with deferred_interrupt():  # a finished run is kept whole
                        result.save(log_path(tmp, name, args.log_format), args.log_format)
                        runs.append((name, sim, result))
                        if trace:  # a controller's own error: where it was raised
                            traceback_path(tmp, name).write_text(trace)
                    if live is not None:
                        from cobot_uk.viewer.live import stream

                        print(f"streaming {name} to the viewer at real time ...", flush=True)
                        stream(live[0], live[1], result)
            except BaseException as exc:  # Ctrl-C, or an error of cobot_uk itself
                done = {n for n, _, _ in runs}
                not_run = [n for n in names if n not in done]
                with deferred_interrupt():  # what finished is kept, with its metrics
                    write_results(tmp, scenario, robot, runs, gains, not_run)
                if not isinstance(exc, KeyboardInterrupt):
                    folder.incomplete(
                        f"stopped by {type(exc).__name__}: {exc}"
                        + f"; not run: {', '.join(not_run)}" * bool(not_run)
                    )
                elif not_run:
                    folder.incomplete(f"interrupted (Ctrl-C); not run: {', '.join(not_run)}")
                raise
            doc = write_outputs(args, folder, files, scenario, robot, runs, gains, failures)
    except KeyboardInterrupt:
        if folder.tmp is not None:  # the folder was made: what finished is kept there
            marked = (folder.placed / INCOMPLETE_FILE).exists()
            print(f"\ninterrupted: what finished is in {folder.placed}/"
                  + (f" (marked {INCOMPLETE_FILE})" if marked else " (whole: it had all been "
                     "written)"), file=sys.stderr)  # fmt: skip
        raise
    print_table(doc)
    print(f"\nresults written to {folder.placed}/")
    if failures:
        raise failure_error(failures, folder.placed)
    return EXIT_OK


if __name__ == "__main__":
    raise SystemExit(main())
