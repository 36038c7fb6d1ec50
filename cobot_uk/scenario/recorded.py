"""Recorded tasks of a scenario (``file``, ``ee_file``): the reference read from
``task.reference`` and checked against the arm, and what it asks of the arm.

:func:`joint_reference` reads a joint trajectory, fits it and checks, before any run: the
samples and the fitted reference within the joint limits, and its speeds and accelerations
(after ``task.time_scale``) within the arm's (:func:`motion_limits`). :func:`ee_reference` reads
an end-effector path. :func:`reference_report` gives each joint's peak speed, acceleration and
torque (the nominal inverse dynamics, Pinocchio's RNEA with the rotors' reflected inertia, plus
the nominal friction) against the limits. Every error names the file, the column and the first
offending row.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from cobot_uk.actuators.friction import make_friction
from cobot_uk.actuators.params import MODELS_DIR
from cobot_uk.dynamics.model import build_pinocchio, velocity_indices
from cobot_uk.errors import InvalidParameterError
from cobot_uk.kinematics import InverseKinematics
from cobot_uk.kinematics.ik import TOLERANCE
from cobot_uk.paths.orientation import OrientationTarget
from cobot_uk.paths.recorded import recorded_pose
from cobot_uk.robots import RobotDescription
from cobot_uk.scenario.schema import Scenario, TaskSpec
from cobot_uk.trajectories.recorded import (
    MIN_SAMPLES,
    RecordedTrajectory,
    check_smoothing,
    evaluate_piecewise,
    fit_spline,
)
from cobot_uk.trajectories.reference_file import TIME, Table, read_table
from cobot_uk.trajectories.samples import QUAT_ORDERS, Samples, joint_samples, pose_samples

MOTION_LIMITS_FILE = MODELS_DIR / "motion_limits.toml"
CHECK_STEP_S = 2e-3  # the fitted reference is checked every 2 ms and at every sample
MOVING_RAD_S = 0.02  # a reference that starts or ends faster than this is reported as moving
# the fit's smoothing as a recorded task names it: a flag and its scenario key
SMOOTHING_FLAGS = ("the cutoff (--cutoff, task.cutoff_hz)", "task.resample_hz")


class MotionLimits(NamedTuple):
    """Joint speed limits [rad/s] (the URDF's) and acceleration limits [rad/s^2] (the maker's,
    from ``models/motion_limits.toml``; None where none is published), each (n,)."""

    speed: np.ndarray
    acceleration: np.ndarray | None


def motion_limits(robot: RobotDescription) -> MotionLimits:
    model = pin.buildModelFromXML(robot.urdf)
    speed = np.asarray(model.velocityLimit)[velocity_indices(model, robot.joint_names)]
    with MOTION_LIMITS_FILE.open("rb") as fh:
        entry = tomllib.load(fh).get(robot.name, {})
    acc = entry.get("acceleration")
    acc = np.array(acc, dtype=float) if acc is not None and len(acc) == robot.n else None
    return MotionLimits(speed.copy(), acc)


def _key(task: TaskSpec, *extra) -> tuple:
    stat = Path(task.reference).stat()
    return (
        str(task.reference),
        stat.st_mtime_ns,
        stat.st_size,
        task.time_scale,
        task.cutoff_hz,
        task.resample_hz,
        task.angle_unit,
        task.quat_order,
        *extra,
    )


def _row_at(samples: Samples, t_ref: float) -> int:
    """Index of the sample at or before the reference's time ``t_ref`` [s, file time]."""
    return max(int(np.searchsorted(samples.time, t_ref + 1e-12, side="right")) - 1, 0)


def _check_samples_within_limits(table: Table, samples: Samples, robot: RobotDescription):
    q = samples.values
    bad = (q < robot.lower) | (q > robot.upper)
    if bad.any():
        k, j = (int(x) for x in np.argwhere(bad)[0])
        raise table.error(
            f"{q[k, j]:.6g} rad is beyond the joint's limits [{robot.lower[j]:.5g}, "
            f"{robot.upper[j]:.5g}] rad",
            samples.columns[j],
            k,
        )


def _slower(task: TaskSpec, ratio: float) -> str:
    need = math.ceil(task.time_scale * ratio * 100.0) / 100.0
    advice = f"play it slower: --time-scale {need:g} or more (task.time_scale)"
    if task.cutoff_hz == 0.0:  # exact interpolation passes the samples' noise on, amplified
        advice += (
            "; or, if the samples are noisy, smooth them: --cutoff 4 (task.cutoff_hz; 0 "
            "interpolates every sample exactly, noise included)"
        )
    return advice


def check_joint_motion(
    table: Table,
    samples: Samples,
    task: TaskSpec,
    robot: RobotDescription,
    limits: MotionLimits,
    t,
    q,
    qd,
    qdd,
    what: str,
) -> None:
    """Refuse a joint motion ``q, qd, qdd`` (each (len(t), n), at run times ``t``) that leaves
    the joint limits or exceeds the speed or acceleration limits, naming the first sample row
    at or before it. ``what`` says whose joint columns they are (None: the joints are not
    columns of the file)."""
    scale = task.time_scale

    def fail(k: int, j: int, value: str, rest: str):
        row = _row_at(samples, t[k] / scale)
        column = robot.joint_names[j] if what == "joints" else None
        joint = "" if column else f"following it needs {robot.joint_names[j]} at "
        raise table.error(f"{joint}{value} at t = {t[k]:.4g} s of the run, {rest}", column, row)

    bad = (q < robot.lower - 1e-9) | (q > robot.upper + 1e-9)
    if bad.any():
        k, j = (int(x) for x in np.argwhere(bad)[0])
        fail(k, j, f"the fitted reference's position {q[k, j]:.5g} rad",
             f"beyond the joint's limits [{robot.lower[j]:.5g}, {robot.upper[j]:.5g}] rad "
             "(smooth less, task.cutoff_hz, or keep the samples off the limits)")  # fmt: skip
    ratio = np.abs(qd) / limits.speed
    acc_ratio = None if limits.acceleration is None else np.abs(qdd) / limits.acceleration
    worst = max(ratio.max(), 0.0 if acc_ratio is None else math.sqrt(acc_ratio.max()))
    if ratio.max() > 1.0:
        k, j = (int(x) for x in np.argwhere(ratio > 1.0)[0])
        fail(k, j, f"a speed of {abs(qd[k, j]):.4g} rad/s (time scale {scale:g})",
             f"beyond the joint's limit {limits.speed[j]:.4g} rad/s; "
             f"{_slower(task, worst)}")  # fmt: skip
    if acc_ratio is not None and acc_ratio.max() > 1.0:
        k, j = (int(x) for x in np.argwhere(acc_ratio > 1.0)[0])
        fail(k, j, f"an acceleration of {abs(qdd[k, j]):.4g} rad/s^2 (time scale {scale:g})",
             f"beyond the joint's limit {limits.acceleration[j]:.4g} rad/s^2; "
             f"{_slower(task, worst)}")  # fmt: skip


def check_times(samples: Samples, span: float) -> np.ndarray:
    """The file times [s] at which a fitted reference is checked: every sample and every
    ``CHECK_STEP_S`` between them."""
    grid = np.linspace(0.0, span, max(2, math.ceil(span / CHECK_STEP_S) + 1))
    return np.union1d(samples.time, grid)


_JOINT_CACHE: dict[tuple, RecordedTrajectory] = {}


def joint_reference(task: TaskSpec, robot: RobotDescription) -> RecordedTrajectory:
    """The checked joint reference of a ``file`` task (cached while the file is unchanged)."""
    limits = motion_limits(robot)
    key = _key(
        task,
        robot.name,
        robot.joint_names,
        tuple(robot.lower),
        tuple(robot.upper),
        tuple(limits.speed),
        None if limits.acceleration is None else tuple(limits.acceleration),
    )
    if key not in _JOINT_CACHE:
        table = read_table(task.reference)
        samples = joint_samples(table, robot.joint_names, repr(robot.name), task.angle_unit)
        _check_samples_within_limits(table, samples, robot)
        _check_length(table, samples, task)
        fit = fit_spline(
            samples.time,
            samples.values,
            samples.qdot,
            samples.qddot,
            cutoff_hz=task.cutoff_hz,
            resample_hz=task.resample_hz,
        )
        traj = RecordedTrajectory(fit, task.time_scale)
        t = check_times(samples, traj.span) * task.time_scale
        q, qd, qdd = evaluate_piecewise(fit, t, task.time_scale)
        check_joint_motion(table, samples, task, robot, limits, t, q, qd, qdd, "joints")
        if len(_JOINT_CACHE) > 16:
            _JOINT_CACHE.clear()
        _JOINT_CACHE[key] = traj
    return _JOINT_CACHE[key]


def _check_length(table: Table, samples: Samples, task: TaskSpec) -> None:
    """Enough samples for the spline, and a smoothing they carry (the cutoff at most their
    Nyquist frequency: :func:`~cobot_uk.trajectories.recorded.check_smoothing`)."""
    if len(samples.time) < MIN_SAMPLES:
        raise table.error(
            f"{len(samples.time)} sample(s) are too few to interpolate: the quintic spline "
            f"needs at least {MIN_SAMPLES}",
            TIME,
        )
    try:
        check_smoothing(samples.time, task.cutoff_hz, task.resample_hz, SMOOTHING_FLAGS)
    except InvalidParameterError as exc:
        raise table.error(str(exc)) from None


_EE_CACHE: dict[tuple, tuple] = {}


def ee_reference(task: TaskSpec) -> tuple[RecordedTrajectory, OrientationTarget | None]:
    """The position path and (where the file has quaternions) the orientation of an
    ``ee_file`` task (cached while the file is unchanged)."""
    key = _key(task)
    if key not in _EE_CACHE:
        table = read_table(task.reference)
        samples = pose_samples(table, task.quat_order)
        _check_length(table, samples, task)
        if len(_EE_CACHE) > 16:
            _EE_CACHE.clear()
        _EE_CACHE[key] = recorded_pose(
            samples,
            cutoff_hz=task.cutoff_hz,
            resample_hz=task.resample_hz,
            time_scale=task.time_scale,
        )
    return _EE_CACHE[key]


def check_ee_motion(task: TaskSpec, robot: RobotDescription, trajectory, dt: float) -> None:
    """Refuse an end-effector path whose joint motion (the inverse kinematics', sampled every
    ``dt``) exceeds the arm's speed or acceleration limits, naming the file's row."""
    table = read_table(task.reference)
    samples = pose_samples(table, task.quat_order)
    t = np.arange(trajectory.samples[0].shape[0]) * dt
    q, qd, qdd = trajectory.samples
    check_joint_motion(table, samples, task, robot, motion_limits(robot), t, q, qd, qdd, "path")


def file_advice(samples: Samples, quat_order: str = "wxyz") -> str:
    """What to check in an end-effector file that the arm cannot follow."""
    advice = "check the file: positions in metres, in the arm's base (world) frame"
    if len(samples.columns) > 3 and samples.columns[3] == "qw":
        advice += (
            "; the quaternion, read by its columns' names qw, qx, qy, qz with qw the scalar "
            "part (values written x, y, z, w under those names give another orientation)"
        )
    elif len(samples.columns) > 3:
        other = QUAT_ORDERS[1 - QUAT_ORDERS.index(quat_order)]
        advice += (
            f"; the quaternion, read from q0, q1, q2, q3 in the order {', '.join(quat_order)} "
            f"(one written {', '.join(other)} needs --quat-order {other}, task.quat_order "
            f"{other!r})"
        )
    return advice


class FileIK(InverseKinematics):
    """The inverse kinematics of an ``ee_file`` path, keeping what :func:`ee_ik_error` needs
    to name the first offending sample: each step's error norms and the joint motion."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.errors: list[tuple[float, dict[str, float]]] = []
        self.Q: np.ndarray | None = None
        self.started = False

    def _rows(self, q, t):
        A, e, rate = super()._rows(q, t)
        units = np.array(self.constraint.units, dtype=object)
        self.errors.append(
            (t, {u: float(np.linalg.norm(e[units == u])) for u in dict.fromkeys(units)})
        )
        return A, e, rate

    def start(self, q_guess, t: float = 0.0, iterations: int = 200):
        q = super().start(q_guess, t, iterations)
        self.errors.clear()  # follow()'s steps only, from here
        self.started = True
        return q

    def _check(self, Q, err_max, dt):
        self.Q = Q
        super()._check(Q, err_max, dt)


def ee_ik_error(task: TaskSpec, robot: RobotDescription, ik: FileIK, dt: float, exc: Exception):
    """``exc`` (the inverse kinematics failing on an ``ee_file`` path) as an error naming the
    file and the first sample row where the path cannot be followed, with advice for a file."""
    table = read_table(task.reference)
    samples = pose_samples(table, task.quat_order)
    scale = task.time_scale
    advice = file_advice(samples, task.quat_order)
    if not ik.started:  # start(): the first sample
        return table.error(
            f"the path's first sample cannot be reached from the arm's home posture ({exc}); "
            f"{advice}",
            None,
            0,
        )
    if ik.Q is not None:
        Q = ik.Q
        bad = (robot.lower > Q) | (robot.upper < Q)
        if bad.any():
            k, j = (int(x) for x in np.argwhere(bad)[0])
            lim = robot.lower[j] if ik.Q[k, j] < robot.lower[j] else robot.upper[j]
            return table.error(
                f"following the path needs {robot.joint_names[j]} = {ik.Q[k, j]:.4g} rad at "
                f"t = {k * dt:.3f} s of the run, beyond its limit {lim:.4g} rad; {advice}",
                None,
                _row_at(samples, k * dt / scale),
            )
    for t, norms in ik.errors:
        for unit, norm in norms.items():
            if norm > TOLERANCE[unit]:
                shown = f"{norm * 1e3:.3g} mm" if unit == "m" else f"{np.rad2deg(norm):.3g} deg"
                return table.error(
                    f"the path leaves the arm's reach at t = {t:.3f} s of the run: the inverse "
                    f"kinematics cannot follow it closer than {shown} (out of the workspace or "
                    f"through a singularity); {advice}",
                    None,
                    _row_at(samples, t / scale),
                )
    return table.error(f"{exc}; {advice}")


class JointDemand(NamedTuple):
    """What the reference asks of one joint: peaks and limits (NaN: no published limit)."""

    joint: str
    speed: float  # [rad/s]
    speed_limit: float
    acceleration: float  # [rad/s^2]
    acceleration_limit: float
    torque: float  # [N m], nominal inverse dynamics
    torque_limit: float


class ReferenceReport(NamedTuple):
    reference: str
    samples: int
    interval_s: tuple[float, float, float]  # the samples' spacing: min, median, max [s]
    time_scale: float
    duration_s: float  # the reference's, after the time scale
    cutoff_hz: float
    start_speed: float  # largest joint speed at the first and at the last sample [rad/s]
    end_speed: float
    joints: tuple[JointDemand, ...]


def reference_report(
    scenario: Scenario, robot: RobotDescription, joint_traj=None, dt: float | None = None
) -> ReferenceReport:
    """Peak speed, acceleration and torque of the scenario's recorded reference against the
    arm's limits. ``joint_traj``: the joint reference (default: the file task's; an
    ``ee_file`` task passes its inverse kinematics')."""
    from cobot_uk.scenario.build import module_data, nominal_urdf

    task = scenario.task
    traj = joint_traj if joint_traj is not None else joint_reference(task, robot)
    t_file = read_table(task.reference).columns[TIME]
    duration = (
        traj.duration
        if isinstance(traj, RecordedTrajectory)
        else ((traj.samples[0].shape[0] - 1) * traj.dt)
    )
    if isinstance(traj, RecordedTrajectory):  # every CHECK_STEP_S of the file's own time,
        span = traj.span  # whatever the time scale (1e9 would be 10^12 points of the run's)
        times = np.linspace(0.0, span, max(2, math.ceil(span / CHECK_STEP_S) + 1)) * traj.time_scale
        q, qd, qdd = evaluate_piecewise(traj.spline, times, traj.time_scale)
    else:  # the inverse kinematics' samples: as many as the run's steps
        times = np.linspace(0.0, duration, max(2, math.ceil(duration / CHECK_STEP_S) + 1))
        q, qd, qdd = traj.sample(times)
    _, model_modules = module_data(scenario, robot)
    armature = np.array([m.reflected_inertia for m in model_modules])
    damping = np.array([m.reflected_damping for m in model_modules])
    model = build_pinocchio(nominal_urdf(scenario, robot), robot.joint_names, armature)
    data, idx = model.createData(), velocity_indices(model, robot.joint_names)
    friction = make_friction(scenario.nominal.friction, [m.friction for m in model_modules])
    pq, pv, pa = pin.neutral(model), np.zeros(model.nv), np.zeros(model.nv)
    tau = np.zeros_like(q)
    for k in range(len(times)):
        pq[idx], pv[idx], pa[idx] = q[k], qd[k], qdd[k]  # revolute joints: nq = nv
        tau[k] = pin.rnea(model, data, pq, pv, pa)[idx] + damping * qd[k] + friction.torque(qd[k])
    limits = motion_limits(robot)
    acc_limit = limits.acceleration if limits.acceleration is not None else np.full(robot.n, np.nan)
    torque_limit = np.array([m.torque_limit for m in model_modules])
    joints = tuple(
        JointDemand(name, *(float(x) for x in vals))
        for name, *vals in zip(
            robot.joint_names,
            np.abs(qd).max(axis=0),
            limits.speed,
            np.abs(qdd).max(axis=0),
            acc_limit,
            np.abs(tau).max(axis=0),
            torque_limit,
            strict=True,
        )
    )
    gaps = np.diff(t_file)
    return ReferenceReport(
        str(task.reference),
        len(t_file),
        (float(gaps.min()), float(np.median(gaps)), float(gaps.max())),
        task.time_scale,
        float(duration),
        task.cutoff_hz,
        float(np.abs(qd[0]).max()),
        float(np.abs(qd[-1]).max()),
        joints,
    )


def format_report(report: ReferenceReport) -> str:
    """The report as a table, with a line for each limit the reference exceeds."""
    ms = [x * 1e3 for x in report.interval_s]
    fit = (
        f"smoothed, cutoff {report.cutoff_hz:g} Hz"
        if report.cutoff_hz > 0
        else "interpolated exactly"
    )
    lines = [
        f"reference {report.reference}: {report.samples} samples every {ms[0]:.3g}-{ms[2]:.3g} "
        f"ms (median {ms[1]:.3g}), {fit}; time scale {report.time_scale:g}: "
        f"{report.duration_s:.4g} s",
        f"{'joint':16s} {'speed [rad/s]':>18s} {'accel. [rad/s^2]':>18s} {'torque [N m]':>18s}",
    ]
    warnings = []
    for d in report.joints:
        acc_limit = "  -" if math.isnan(d.acceleration_limit) else f"{d.acceleration_limit:.4g}"
        lines.append(
            f"{d.joint:16s} {d.speed:8.3g} / {d.speed_limit:<7.4g} "
            f"{d.acceleration:8.3g} / {acc_limit:<7s} "
            f"{d.torque:8.3g} / {d.torque_limit:<7.4g}"
        )
        if d.torque > d.torque_limit:
            warnings.append(
                f"{d.joint} needs {d.torque:.3g} N m, beyond its {d.torque_limit:.4g}"
                " N m: the drive will saturate"
            )
    lines[1] += "   (peak / limit)"
    if report.start_speed > MOVING_RAD_S:
        warnings.append(
            f"the reference starts moving ({report.start_speed:.3g} rad/s): the arm "
            "starts at rest, a velocity offset the controllers must remove"
        )
    if report.end_speed > MOVING_RAD_S:
        warnings.append(
            f"the reference ends moving ({report.end_speed:.3g} rad/s): after it the"
            " reference holds its last sample at rest (a velocity step, if the run lasts longer"
            " with --hold-last)"
        )
    return "\n".join(lines + [f"warning: {w}" for w in warnings])
