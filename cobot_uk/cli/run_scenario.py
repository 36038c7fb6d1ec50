"""The scenario a run command line asks for: its file, the ``--set`` keys, then the flags.

:func:`resolve` reads the scenario's file (``--scenario``, the shipped one of ``--robot`` and
``--task``, or a URDF arm's task of ``scenarios/urdf/``), sets the ``--set`` keys into its raw
mapping before the schema reads it (so that every value is the schema's to type and check, and
an error names the ``--set``), and applies the other flags to the scenario; a flag and a
``--set`` of one key are refused (:data:`FLAG_KEYS`). :func:`controller_names` is the
controllers it runs. Nothing is built or run here: :mod:`cobot_uk.cli.run_arm` does that.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path
from typing import NamedTuple

from cobot_uk.cli.common import name_list
from cobot_uk.controllers import controller_class
from cobot_uk.errors import ScenarioError, UnknownNameError
from cobot_uk.scenario import Scenario, scenario_from_mapping
from cobot_uk.scenario.build import with_fixed_joints
from cobot_uk.scenario.defaults import default_path, urdf_data, urdf_path
from cobot_uk.scenario.overrides import apply_overrides, blamed, check_overrides
from cobot_uk.scenario.schema import FILE_TASK_KINDS, scenario_data
from cobot_uk.trajectories.reference_file import ReferenceFileError

DEFAULT_CONTROLLERS = "uk-arc,uk-arc-bl,pid,smc,asmc,ctc"
DEFAULT_ROBOT = "panda"


def is_urdf(text: str) -> bool:
    return text.endswith(".urdf") or text.startswith("package://")


# the scenario key each flag sets: a --set of the same key (or a table holding it) is refused
FLAG_KEYS = (
    ("robot", "--robot", ("robot", "name")),
    ("robot", "--robot", ("robot", "urdf")),
    ("modules", "--modules", ("robot", "modules")),
    ("fixed_joints", "--fixed-joints", ("robot", "fixed_joints")),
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
    robot_before = data.get("robot")
    data = apply_overrides(data, overrides)
    _refuse_urdf_on_a_registered_robot(robot_before, data.get("robot"), overrides, where)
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


def _refuse_urdf_on_a_registered_robot(before, after, overrides: list, where: str) -> None:
    """A --set of robot.urdf on a registered robot's scenario would run that URDF under the
    registered robot's name, with its gains and task: refused, naming the way that fits."""
    had = isinstance(before, dict) and "urdf" in before
    if had or not (isinstance(after, dict) and "urdf" in after):
        return
    name = before.get("name", "joint_module") if isinstance(before, dict) else "joint_module"
    key = next(o.key for o in overrides if o.within(("robot", "urdf")))
    raise ScenarioError(
        f"--set {key}: {where} is the scenario of the registered robot {name!r}, whose name, "
        "gains and task a URDF set into it would run under; run an arm of your own with "
        "--robot PATH.urdf (the tasks of scenarios/urdf/), or with a --scenario file whose "
        "[robot] table gives urdf"
    )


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
    scenario = with_fixed_joints(scenario, args.fixed_joints)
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
    if not chosen.replace(",", "").strip():
        raise ScenarioError(f"{flag} needs at least one controller name")
    names = list(name_list(flag, chosen, "controller name"))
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
