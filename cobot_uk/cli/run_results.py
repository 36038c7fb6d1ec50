"""What a run command prints and writes about its runs: the metrics table, ``metrics.json``
and ``scenario.json`` (JSON in which a missing number is ``null``), a recorded task's report,
and the names of the logs and of a fresh output folder.
"""

from __future__ import annotations

import re
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from cobot_uk.analysis import PLOT_FILES
from cobot_uk.analysis.metrics import (
    joint_limit_margin,
    json_text,
    metrics_document,
    metrics_unit,
    tracking_metrics,
)
from cobot_uk.cli.common import RunFailedError
from cobot_uk.errors import ControllerError
from cobot_uk.outputs import INCOMPLETE_FILE, OutputFolder, write_text_atomic
from cobot_uk.outputs.folder import deferred_interrupt, why_stopped
from cobot_uk.scenario import Scenario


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


def write_results(out: Path, scenario: Scenario, robot, runs: list, gains: dict,
                  not_run: list[str], setup=None, missing: Sequence[str] = ()) -> dict:  # fmt: skip
    """metrics.json and scenario.json of the runs so far (``runs``: (name, sim, result)), with
    the run's set-up (a :class:`~cobot_uk.scenario.setup.RunSetup`) where given; ``not_run``
    the controllers not run, ``missing`` the outputs not written (plots, the animation):
    either makes the status "incomplete"."""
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
    if setup is not None:
        doc["setup"] = setup.document()
    for name, _, result in runs:
        entry = doc["controllers"][name]
        entry["gains"] = gains[name]
        entry["steps"] = result.steps
        if not result.completed:
            entry["message"] = result.message
    # each whole or absent (a full disk, a Ctrl-C): never a 0-byte or a cut file
    write_text_atomic(out / "metrics.json", json_text(doc))
    write_text_atomic(out / "scenario.json", json_text(scenario.to_dict()))
    return doc


def output_files(no_plots: bool, no_animation: bool) -> tuple[str, ...]:
    """The files a run writes after its logs and metrics: the plots and the animation, as
    the flags ask (their writers are imported here: before the runs, not while the files
    are written)."""
    files: tuple[str, ...] = ()
    if not no_plots:
        import cobot_uk.analysis.plots  # imported now (matplotlib: a second or two)

        files += PLOT_FILES
    if not no_animation:
        import cobot_uk.viewer  # noqa: F401 - imported now (a second or two)

        files += ("animation.html",)
    return files


def write_outputs(folder: OutputFolder, files: tuple[str, ...], scenario: Scenario, robot,
                  runs: list, gains: dict, failures: list, setup=None) -> dict:  # fmt: skip
    """Once the runs are done: metrics.json, the plots and the animation (``files``, of
    :func:`output_files`; the animation of the first controller that got past its first step),
    and the folder marked done, or INCOMPLETE where a run stopped, a file could not be
    written, or a Ctrl-C (or an error) came while they were written; metrics.json's
    ``missing`` and INCOMPLETE then name the same files. ``failures``: (name, the
    :class:`~cobot_uk.errors.SimulationDivergedError` or
    :class:`~cobot_uk.errors.ControllerError`). Returns the metrics document."""
    tmp, reasons = folder.tmp, []

    def mark(reason: str) -> None:
        if reason not in reasons:
            reasons.append(reason)
            folder.incomplete(reason)

    def mark_failures(doc: dict) -> None:
        for name, exc in failures:
            mark(f"{name} {stopped(exc)}: {doc['controllers'][name]['message']}")

    skipped = {}
    if "animation.html" in files and not any(r.steps for _, _, r in runs):
        skipped["animation.html"] = "no run got past its first step"
    try:
        doc = write_results(tmp, scenario, robot, runs, gains, [], setup, list(skipped))
        mark_failures(doc)
        for file, why in skipped.items():
            mark(f"{file} not written: {why}")
        results = [r for _, _, r in runs]
        if any(f in files for f in PLOT_FILES):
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
            doc = write_results(tmp, scenario, robot, runs, gains, [], setup, missing)
        mark_failures(doc)
        why = why_stopped(exc)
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


def stopped(exc: BaseException) -> str:
    """'failed' for a controller's own error, 'diverged' for a divergence."""
    return "failed" if isinstance(exc, ControllerError) else "diverged"


def failure_error(failures: list, placed: Path) -> RunFailedError:
    """The one line of a run in which controllers diverged or failed: each failure's message
    (its time and its exception), where the logs are."""
    diverged = [n for n, e in failures if stopped(e) == "diverged"]
    failed = [(n, e) for n, e in failures if stopped(e) == "failed"]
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
