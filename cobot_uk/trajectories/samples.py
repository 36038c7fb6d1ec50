"""A file's columns as the samples of a joint trajectory or of an end-effector path.

Joint trajectories name each joint's position [rad] by the joint's name, and optionally its
velocity ``<joint>_vel`` [rad/s] and acceleration ``<joint>_acc`` [rad/s^2], every joint or
none (``angle_unit = "deg"``: all three in degrees). End-effector paths name the position
``x, y, z`` [m, world frame] and optionally the orientation as a unit quaternion (frame to
world), in one of two ways:

- columns ``qw, qx, qy, qz``, named by component (``qw`` the scalar part), in any order;
- columns ``q0, q1, q2, q3`` (an .npz array ``quat`` (N, 4) gives them), whose order is
  ``quat_order``: ``"wxyz"`` (the default: ``q0`` is the scalar part) or ``"xyzw"`` (``q3`` is,
  as scipy's ``Rotation.as_quat()``, ROS's ``geometry_msgs/Quaternion`` and Eigen's
  ``coeffs()`` give it).

Either way the samples hold it in the order w, x, y, z.
"""

from __future__ import annotations

import math
import re
from typing import NamedTuple

import numpy as np

from cobot_uk.trajectories.reference_file import (
    TIME,
    Table,
    check_finite,
    first_beyond,
    looks_like_degrees,
)

VELOCITY, ACCELERATION = "_vel", "_acc"
POSITION = ("x", "y", "z")
QUATERNION = ("qw", "qx", "qy", "qz")  # named components: w, x, y, z whatever their order
UNNAMED_QUATERNION = ("q0", "q1", "q2", "q3")  # components in the file's quat_order
QUAT_ORDERS = ("wxyz", "xyzw")  # the default first: the scalar part first, or last
ANGLE_UNITS = ("rad", "deg")
MAX_REACH_M = 3.0  # a position beyond it is millimetres, not metres
_NPZ_COLUMN = re.compile(r"q\[(\d+)\](_vel|_acc|)")  # the columns of an .npz 'q' (N, n)


class Samples(NamedTuple):
    """Samples at ``time`` (N,) [s, from the first sample]: ``values`` (N, n) and their
    derivatives where recorded (else None)."""

    time: np.ndarray
    values: np.ndarray
    qdot: np.ndarray | None
    qddot: np.ndarray | None
    columns: tuple[str, ...]  # the column of each of the n values


def _allowed(table: Table, allowed: list[str], what: str) -> None:
    known = set(allowed)  # a file of many columns is checked in linear time
    unknown = next((c for c in table.columns if c not in known), None)
    if unknown is not None:
        extra = sum(c not in known for c in table.columns) - 1
        more = f" ({extra} more unknown column{'s' * (extra > 1)} after it)" if extra else ""
        raise table.error(
            f"unknown column for {what}{more}; the columns may be: {', '.join(allowed)}",
            unknown,
        )


def _block(table: Table, names: list[str], what: str, each: str = "joint") -> np.ndarray | None:
    """The columns ``names`` as (N, k), all of them or none (else the first one missing);
    ``each`` says what one column is (a joint, a component)."""
    present = [c in table.columns for c in names]
    if not any(present):
        return None
    if not all(present):
        missing = names[present.index(False)]
        raise table.error(f"missing; {what} are given for every {each} or for none", missing)
    return np.column_stack([table.columns[c] for c in names])


def joint_samples(
    table: Table, joints: tuple[str, ...], robot: str = "the arm", angle_unit: str = "rad"
) -> Samples:
    """The positions (and velocities, accelerations) of ``joints`` from ``table``, checked:
    no unknown or missing column, every value finite, no angle that looks like degrees."""
    unnamed = [m for c in table.columns if (m := _NPZ_COLUMN.fullmatch(c))]
    if unnamed:  # an .npz 'q' without 'joints': columns q[0], q[0]_vel, ...
        width = sum(1 for m in unnamed if not m.group(2))
        if width != len(joints):
            raise table.error(
                f"has {width} columns; {robot} has {len(joints)} joints ({', '.join(joints)})", "q"
            )
        renamed = {}
        for name, col in table.columns.items():
            if m := _NPZ_COLUMN.fullmatch(name):
                name = joints[int(m.group(1))] + m.group(2)
            renamed[name] = col
        table = Table(table.path, renamed, table.lines)
    if any(c in table.columns for c in POSITION) and not any(j in table.columns for j in joints):
        raise table.error(
            "x, y, z are an end-effector path; run it as task kind 'ee_file' (--task ee_file)", "x"
        )
    allowed = [TIME, *joints, *(j + VELOCITY for j in joints), *(j + ACCELERATION for j in joints)]
    _allowed(table, allowed, f"the joints of {robot}")
    missing = [j for j in joints if j not in table.columns]
    if missing:
        raise table.error(f"missing: the joints of {robot} are {', '.join(joints)}", missing[0])
    q = _block(table, list(joints), "positions")
    qdot = _block(table, [j + VELOCITY for j in joints], "velocities")
    qddot = _block(table, [j + ACCELERATION for j in joints], "accelerations")
    if qddot is not None and qdot is None:  # a fit takes qddot only beside qdot
        raise table.error(
            "accelerations need the velocities beside them: give "
            f"{', '.join(j + VELOCITY for j in joints)} too, or leave out the accelerations "
            "(both are then derived from the positions)",
            joints[0] + ACCELERATION,
        )
    check_finite(table, [c for c in allowed if c in table.columns])
    if angle_unit not in ANGLE_UNITS:
        raise ValueError(f"angle_unit must be one of {ANGLE_UNITS}, got {angle_unit!r}")
    if angle_unit == "rad":
        k = looks_like_degrees(q)
        if k is not None:
            j = int(np.argmax(np.abs(q[k]) > 2 * math.pi + 1.0))
            raise table.error(
                f"{q[k, j]:.6g} rad is far outside +-2 pi: the file looks like degrees; "
                "convert it to radians, or give --angle-unit deg (in a scenario file: "
                "task.angle_unit = 'deg')",
                joints[j],
                k,
            )
    else:
        q, qdot, qddot = (None if a is None else np.deg2rad(a) for a in (q, qdot, qddot))
    t = table.columns[TIME]
    return Samples(t - t[0], q, qdot, qddot, tuple(joints))


def quaternion_columns(order: str) -> str:
    """How a path's quaternion columns are read, for messages and docs."""
    w = "q0" if order == "wxyz" else "q3"
    return (f"qw, qx, qy, qz by name (qw the scalar part), or q0, q1, q2, q3 in the order "
            f"{', '.join(order)} (task.quat_order {order!r}: {w} the scalar part)")  # fmt: skip


def pose_samples(table: Table, quat_order: str = "wxyz") -> Samples:
    """The positions ``x, y, z`` and, where given, the unit quaternions (``values`` (N, 3) or
    (N, 7), the quaternion as w, x, y, z): columns ``qw, qx, qy, qz`` by name, or ``q0 .. q3``
    in ``quat_order`` ("wxyz" or "xyzw"); each quaternion's sign is chosen nearest the previous
    one, so the orientation is continuous."""
    if quat_order not in QUAT_ORDERS:
        raise ValueError(f"quat_order must be one of {QUAT_ORDERS}, got {quat_order!r}")
    if not any(c in table.columns for c in POSITION):
        others = [c for c in table.columns if c != TIME]
        raise table.error(
            "an end-effector path needs the columns x, y, z [m] (and optionally a quaternion: "
            f"{quaternion_columns(quat_order)})"
            + (
                f"; {others[0]!r} looks like a joint trajectory: run it as task kind 'file'"
                if others
                else ""
            ),
            "x",
        )
    allowed = [TIME, *POSITION, *QUATERNION, *UNNAMED_QUATERNION]
    _allowed(table, allowed, "an end-effector path")
    for c in POSITION:
        if c not in table.columns:
            raise table.error("missing; the position needs x, y and z [m]", c)
    p = _block(table, list(POSITION), "positions")
    named = _block(table, list(QUATERNION), "the quaternion's components qw, qx, qy, qz",
                   "component")  # fmt: skip
    unnamed = _block(table, list(UNNAMED_QUATERNION), "the quaternion's components q0, q1, q2, "
                     f"q3 (in the order {', '.join(quat_order)})", "component")  # fmt: skip
    if named is not None and unnamed is not None:
        raise table.error(
            "the quaternion is given twice, as qw, qx, qy, qz and as q0, q1, q2, q3; give one",
            "q0",
        )
    check_finite(table, [c for c in allowed if c in table.columns])
    k = first_beyond(p, MAX_REACH_M)
    if k is not None:
        j = int(np.argmax(np.abs(p[k]) > MAX_REACH_M))
        raise table.error(
            f"{p[k, j]:.6g} m is beyond any cobot's reach ({MAX_REACH_M:g} m): the file "
            "looks like millimetres; positions are in metres",
            POSITION[j],
            k,
        )
    values, columns = p, POSITION
    if named is not None or unnamed is not None:
        if named is not None:
            quat, names, read = named, QUATERNION, "qw, qx, qy, qz"
        else:  # to w, x, y, z
            order = [quat_order.index(c) for c in "wxyz"]
            quat = unnamed[:, order]
            names = tuple(UNNAMED_QUATERNION[i] for i in order)
            read = f"q0, q1, q2, q3 read as {', '.join(quat_order)}"
        norm = np.linalg.norm(quat, axis=1)
        bad = np.flatnonzero(np.abs(norm - 1.0) > 1e-2)
        if bad.size:
            raise table.error(
                f"the quaternion's norm is {norm[bad[0]]:.4g}, not 1 ({read} must be a unit "
                "quaternion)",
                names[0],
                int(bad[0]),
            )
        quat = quat / norm[:, None]
        flips = np.cumprod(np.where(np.sum(quat[1:] * quat[:-1], axis=1) < 0.0, -1.0, 1.0))
        quat[1:] *= flips[:, None]
        values, columns = np.column_stack([p, quat]), POSITION + names
    t = table.columns[TIME]
    return Samples(t - t[0], values, None, None, columns)
