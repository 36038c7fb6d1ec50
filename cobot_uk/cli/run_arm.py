"""``run_arm.py``: simulate a joint-module robot under several controllers and compare them.

Parse, load, build, run, write: the work is done by the library; this module only wires it.
Its flags are parsed here; :mod:`cobot_uk.cli.run_scenario` makes them the scenario they ask
for, and :mod:`cobot_uk.cli.run_results` prints and writes what the runs give.
"""

from __future__ import annotations

import argparse
import math
import sys
from contextlib import ExitStack
from pathlib import Path

from cobot_uk.cli.common import (
    EXIT_OK,
    EXIT_STATUS_HELP,
    InterruptSaid,
    deferred_interrupt,
    guarded,
    name_list,
    seed_int,
)
from cobot_uk.cli.progress import ProgressBar
from cobot_uk.cli.run_results import (
    failure_error,
    fresh_folder,
    json_text,
    log_path,
    output_files,
    print_table,
    recorded_report,
    report_document,
    safe_name,
    traceback_path,
    write_outputs,
    write_results,
)
from cobot_uk.cli.run_scenario import (
    DEFAULT_CONTROLLERS,
    DEFAULT_ROBOT,
    controller_names,
    is_urdf,
    resolve,
    set_error,
)
from cobot_uk.controllers import CONTROLLERS
from cobot_uk.errors import (
    CobotUKError,
    ControllerError,
    ScenarioError,
    SimulationDivergedError,
)
from cobot_uk.kernel_cache import compile_note
from cobot_uk.outputs import INCOMPLETE_FILE, OutputFolder, why_stopped
from cobot_uk.robots import ROBOTS
from cobot_uk.scenario import build_simulation
from cobot_uk.scenario.build import module_data, resolve_robot
from cobot_uk.scenario.overrides import blamed, parse_override
from cobot_uk.scenario.recorded import format_report
from cobot_uk.scenario.schema import QUAT_ORDERS, TASK_KINDS
from cobot_uk.scenario.setup import run_setup
from cobot_uk.simulation.result import LOG_FORMATS, require_pyarrow
from cobot_uk.simulation.runner import SimulationInterruptedError
from cobot_uk.trajectories.reference_file import ReferenceFileError
from cobot_uk.trajectories.samples import ANGLE_UNITS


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


def _fixed_joints(text: str) -> tuple[str, ...]:
    if text.strip() == "none":
        return ()
    if not all(p.strip() for p in text.split(",")):
        raise argparse.ArgumentTypeError(
            f"--fixed-joints takes joint names J1,J2,... or none, got {text!r}"
        )
    try:
        return name_list("--fixed-joints", text, "joint name")
    except ScenarioError as exc:  # a joint named twice
        raise argparse.ArgumentTypeError(str(exc)) from None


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
    p.add_argument(
        "--fixed-joints",
        type=_fixed_joints,
        metavar="J1,J2,...|none",
        help="with a URDF arm: the joints to freeze at zero, without a module (default: a "
        "gripper's fingers, the prismatic joints named like finger/gripper/jaw/claw; none: "
        "freeze none)",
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
        help="skip the HTML animation (animation.html, of the first controller, or of the "
        "first that got past its first step)",
    )
    p.add_argument(
        "--viz",
        action="store_true",
        help="stream each run to a live meshcat viewer at real time (prints its URL)",
    )
    return p  # fmt: skip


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
    # --out is checked (not made) now, before the builds and the set-up printed: an empty name,
    # a file, a folder not empty without --overwrite (checked again when it is made)
    target = args.out if args.out is not None else fresh_folder(
        Path("runs"), f"{safe_name(scenario.robot.name)}-{scenario.task.kind}")  # fmt: skip
    folder = OutputFolder(target, overwrite=args.overwrite)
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
        setup = run_setup(robot, sims[names[0]])
    except CobotUKError as exc:
        # a reference file given with --reference names itself, as when it is read earlier
        # (run_scenario.resolve); one named by a scenario file is prefixed by that file's path
        if str(exc).startswith(source) or (
            isinstance(exc, ReferenceFileError) and args.reference is not None
        ):
            raise
        overrides = args.set or []
        if blamed(str(exc), overrides):  # a value of a --set: the error names it
            raise set_error(str(exc), overrides) from exc
        raise ScenarioError(f"{source}: {exc}") from exc
    print("\n".join(setup.lines()), flush=True)
    if report is not None:
        print(format_report(report), flush=True)
    files = output_files(args.no_plots, args.no_animation)  # their writers imported now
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
                    (tmp / "reference.json").write_text(json_text(report_document(report)))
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
                    write_results(tmp, scenario, robot, runs, gains, not_run, setup)
                if not isinstance(exc, KeyboardInterrupt) or not_run:
                    folder.incomplete(
                        why_stopped(exc) + f"; not run: {', '.join(not_run)}" * bool(not_run)
                    )
                raise
            doc = write_outputs(folder, files, scenario, robot, runs, gains, failures, setup)
    except KeyboardInterrupt:
        if folder.tmp is not None:  # the folder was made: what finished is kept there
            marked = (folder.placed / INCOMPLETE_FILE).exists()
            print(f"\ninterrupted: what finished is in {folder.placed}/"
                  + (f" (marked {INCOMPLETE_FILE})" if marked else " (whole: it had all been "
                     "written)"), file=sys.stderr)  # fmt: skip
            raise InterruptSaid from None  # one line
        raise
    print_table(doc)
    print(f"\nresults written to {folder.placed}/")
    if failures:
        raise failure_error(failures, folder.placed)
    return EXIT_OK


if __name__ == "__main__":
    raise SystemExit(main())
