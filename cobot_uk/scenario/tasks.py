"""End-effector tasks of a scenario: the constraint rows, and their inverse kinematics.

``make_task_constraint`` turns a task-space :class:`~cobot_uk.scenario.schema.TaskSpec` into
its rows (``circle`` / ``line`` / ``eight``: 3 position rows; ``plane``: the plane, and a circle
in it on the two in-plane axes; ``pose``: the circle and 3 orientation rows), with the posture
where the rows leave freedom. ``task_ik`` runs the inverse kinematics once per robot and task
(cached: every controller of a run shares it) for the start posture, the checks done before a
run, and the joint reference of the joint-space controllers.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from cobot_uk.constraints import (
    OrientationConstraint,
    PlaneConstraint,
    PositionConstraint,
    Posture,
    Stack,
)
from cobot_uk.constraints.base import TaskSpaceConstraint
from cobot_uk.dynamics.model import KinematicModel
from cobot_uk.errors import InvalidParameterError
from cobot_uk.kinematics import IKResult, InverseKinematics
from cobot_uk.paths import AxisOscillation, CirclePath, FigureEightPath, FixedOrientation, LinePath
from cobot_uk.robots import RobotDescription
from cobot_uk.scenario.schema import TaskSpec

SHAPES = {"circle": CirclePath, "line": LinePath, "eight": FigureEightPath}


def home_pose(robot: RobotDescription, frame: str) -> tuple[np.ndarray, np.ndarray]:
    """Position [m] and rotation of ``frame`` at the robot's home posture (copies)."""
    kin = KinematicModel(robot.urdf, robot.joint_names, [frame])
    f = kin.update(robot.home, np.zeros(robot.n)).frame(frame)
    return f.p.copy(), f.R.copy()


def _path(task: TaskSpec, centre: np.ndarray, kind: str):
    shape = SHAPES[kind]
    period = float(task.period_s)
    path = shape(centre, task.size_m, task.plane, period)
    if task.speed_m_s is not None:  # one loop at the given path speed
        period = path.length() / task.speed_m_s
        path = shape(centre, task.size_m, task.plane, period)
    return path


def make_task_constraint(
    task: TaskSpec, robot: RobotDescription, frame: str, kappa: float | None = None
) -> TaskSpaceConstraint:
    """The rows of an end-effector task on ``frame`` (``kappa`` overrides ``task.kappa``)."""
    if not task.task_space:
        raise InvalidParameterError(f"task {task.kind!r} is a joint task, not an end-effector one")
    k = task.kappa if kappa is None else kappa
    n = robot.n
    if task.kind == "ee_file":
        return _recorded_rows(task, robot, frame, k)
    p0, R0 = home_pose(robot, frame)
    centre = p0 + np.asarray(task.centre_m)
    kind = "circle" if task.kind in ("plane", "pose") else task.kind
    path = _path(task, centre, kind)
    if task.kind == "plane":
        normal = path.normal
        axes = np.column_stack([path.u, path.w])
        parts = [PlaneConstraint(frame, normal, float(normal @ centre), n, k),
                 PositionConstraint(frame, path, n, k, axes=axes)]  # fmt: skip
    elif task.kind == "pose":
        amp = math.radians(task.orientation_amplitude_deg)
        if amp == 0.0:
            target = FixedOrientation(R0)
        else:
            target = AxisOscillation(R0, task.orientation_axis, amp, float(task.period_s))
        parts = [PositionConstraint(frame, path, n, k), OrientationConstraint(frame, target, n, k)]
    else:
        parts = [PositionConstraint(frame, path, n, k)]
    m = sum(p.m for p in parts)
    posture = None
    if task.posture and m < n:
        posture = Posture(tuple(robot.home), task.posture_kp, task.posture_kd)
    return Stack(*parts, posture=posture)


def _recorded_rows(task: TaskSpec, robot: RobotDescription, frame: str, k: float) -> Stack:
    """A recorded path's rows: its position, and its orientation where the file has one."""
    from cobot_uk.scenario.recorded import ee_reference

    path, orientation = ee_reference(task)
    parts = [PositionConstraint(frame, path, robot.n, k)]
    if orientation is not None:
        parts.append(OrientationConstraint(frame, orientation, robot.n, k))
    m = sum(p.m for p in parts)
    posture = None
    if task.posture and m < robot.n:
        posture = Posture(tuple(robot.home), task.posture_kp, task.posture_kd)
    return Stack(*parts, posture=posture)


_IK_CACHE: dict[str, IKResult] = {}


def task_ik(task: TaskSpec, robot: RobotDescription, frame: str, dt: float) -> IKResult:
    """The inverse kinematics of the task over its duration (cached per robot and task)."""
    key = repr((robot.name, hash(robot.urdf), tuple(robot.home), frame, task, dt))
    if task.recorded:  # the file's content too
        stat = Path(task.reference).stat()
        key += repr((stat.st_mtime_ns, stat.st_size))
    if key not in _IK_CACHE:
        constraint = make_task_constraint(task, robot, frame)
        kin = KinematicModel(robot.urdf, robot.joint_names, constraint.frames)
        ik_class = InverseKinematics
        if task.kind == "ee_file":
            from cobot_uk.scenario.recorded import FileIK as ik_class  # noqa: N813
        ik = ik_class(kin, constraint, robot.lower, robot.upper, robot.joint_names,
                      q_rest=robot.home)  # fmt: skip
        try:
            q0 = ik.start(robot.home)
            result = ik.follow(q0, task.duration_s, dt)
        except InvalidParameterError as exc:
            if task.kind != "ee_file":
                raise
            from cobot_uk.scenario.recorded import ee_ik_error

            raise ee_ik_error(task, robot, ik, dt, exc) from exc
        if len(_IK_CACHE) > 32:
            _IK_CACHE.clear()
        if task.kind == "ee_file":
            from cobot_uk.scenario.recorded import check_ee_motion

            check_ee_motion(task, robot, result.trajectory, dt)
        _IK_CACHE[key] = result
    return _IK_CACHE[key]
