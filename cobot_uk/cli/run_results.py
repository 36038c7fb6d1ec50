"""What a run command prints and writes about its runs: the metrics table, ``metrics.json``
and ``scenario.json`` (JSON in which a missing number is ``null``), a recorded task's report,
and the names of the logs and of a fresh output folder.
"""

from __future__ import annotations

import json
import math
import re
import sys
import time
from pathlib import Path

from cobot_uk.analysis.metrics import (
    joint_limit_margin,
    json_default,
    metrics_document,
    metrics_unit,
    tracking_metrics,
)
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


def json_text(doc) -> str:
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


def write_results(out: Path, scenario: Scenario, robot, runs: list, gains: dict,
                  not_run: list[str], setup=None) -> dict:  # fmt: skip
    """metrics.json and scenario.json of the runs so far (``runs``: (name, sim, result)), with
    the run's set-up (a :class:`~cobot_uk.scenario.setup.RunSetup`) where given."""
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
    doc["status"] = "complete" if not not_run and all(r.completed for _, _, r in runs) else (
        "incomplete")  # fmt: skip
    doc["not_run"] = list(not_run)
    if setup is not None:
        doc["setup"] = setup.document()
    for name, _, result in runs:
        entry = doc["controllers"][name]
        entry["gains"] = gains[name]
        entry["steps"] = result.steps
        if not result.completed:
            entry["message"] = result.message
    (out / "metrics.json").write_text(json_text(doc))
    (out / "scenario.json").write_text(json_text(scenario.to_dict()))
    return doc
