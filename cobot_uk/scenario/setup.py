"""What a run is about to simulate, said before it starts: each joint's module and limits, the
joints frozen, the frame the task tracks and its start pose, and the notes of the robot's build.

``run_setup(robot, sim)`` returns a :class:`RunSetup`; ``lines()`` is what ``run_arm.py`` prints
once before the runs, ``document()`` what it keeps in ``metrics.json`` (key ``setup``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

import numpy as np

from cobot_uk.dynamics.model import KinematicModel
from cobot_uk.robots.description import RobotDescription

# how the start orientation is stated, in the printed lines and in metrics.json
QUATERNION_ORDER = "w, x, y, z"
RPY_CONVENTION = "roll, pitch, yaw about the fixed x, y, z axes: R = Rz(yaw) Ry(pitch) Rx(roll)"


@dataclass(frozen=True)
class JointSetup:
    """One joint's module: its name and limits as chosen for the arm [N m], [A]."""

    joint: str
    module: str
    torque_limit_Nm: float
    current_limit_A: float


@dataclass(frozen=True)
class FrameSetup:
    """The frame a task tracks (or, for a joint task, the end effector's) at the start."""

    name: str
    tracked: bool  # the task's rows follow this frame (False: a joint task)
    position_m: tuple[float, float, float]  # in the world [m]
    quaternion_wxyz: tuple[float, float, float, float]  # frame to world, w >= 0
    rpy_deg: tuple[float, float, float]  # the same rotation, see RPY_CONVENTION


@dataclass(frozen=True)
class RunSetup:
    robot: str
    joints: tuple[JointSetup, ...]
    fixed_joints: tuple[str, ...]
    frame: FrameSetup
    notes: tuple[str, ...]

    def lines(self) -> list[str]:
        """The set-up as text, one line each: the joints, the frame, the notes."""
        width = max(len(j.joint) for j in self.joints)
        out = [f"{self.robot}: {len(self.joints)} joint(s), module (torque limit, current limit)"]
        out += [
            f"  {j.joint:{width}s} -> {j.module} ({j.torque_limit_Nm:.4g} N m, "
            f"{j.current_limit_A:.4g} A)"
            for j in self.joints
        ]
        if self.fixed_joints:
            out.append(f"  frozen at zero, no module: {', '.join(self.fixed_joints)}")
        f = self.frame
        what = "tracked frame" if f.tracked else "end-effector frame (the task tracks joints)"
        pos, quat, rpy = _numbers(f.position_m, 4), _numbers(f.quaternion_wxyz, 4), _numbers(
            f.rpy_deg, 2)  # fmt: skip
        out.append(f"  {what} {f.name!r} at the start: position ({pos}) m, quaternion "
                   f"({QUATERNION_ORDER}) ({quat}), roll-pitch-yaw ({rpy}) deg")  # fmt: skip
        out += [f"note: {note}" for note in self.notes]
        return out

    def document(self) -> dict:
        """The set-up as JSON-ready data (``metrics.json``'s ``setup``)."""
        f = self.frame
        return {
            "joints": [asdict(j) for j in self.joints],
            "fixed_joints": list(self.fixed_joints),
            "frame": {
                "name": f.name,
                "tracked": f.tracked,
                "start_position_m": list(f.position_m),
                "start_quaternion": list(f.quaternion_wxyz),
                "quaternion_order": QUATERNION_ORDER,
                "start_rpy_deg": list(f.rpy_deg),
                "rpy_convention": RPY_CONVENTION,
            },
            "notes": list(self.notes),
        }


def _numbers(values, digits: int) -> str:
    """``values`` to ``digits`` decimals, comma-separated, without a sign on a zero."""
    return ", ".join(f"{x:.{digits}f}".replace(f"-{0:.{digits}f}", f"{0:.{digits}f}")
                     for x in values)  # fmt: skip


def frame_pose(robot: RobotDescription, frame: str, q: np.ndarray) -> FrameSetup:
    """``frame``'s pose at the posture ``q`` (``tracked`` left False)."""
    import pinocchio as pin

    kin = KinematicModel(robot.urdf, robot.joint_names, (frame,))
    f = kin.update(np.asarray(q, dtype=float), np.zeros(robot.n), 0.0).frame(frame)
    x, y, z, w = pin.Quaternion(f.R.copy()).coeffs()
    quat = np.array([w, x, y, z]) * (1.0 if w >= 0 else -1.0)
    return FrameSetup(
        name=frame,
        tracked=False,
        position_m=tuple(float(c) for c in f.p),
        quaternion_wxyz=tuple(float(c) for c in quat),
        rpy_deg=tuple(float(c) for c in np.rad2deg(pin.rpy.matrixToRpy(f.R.copy()))),
    )


def run_setup(robot: RobotDescription, sim) -> RunSetup:
    """The set-up of ``sim`` (a built :class:`~cobot_uk.simulation.runner.Simulation` of
    ``robot``): the robot's modules, its frozen joints and notes, and the frame its task
    measures (else the end-effector frame) at the start posture ``sim.q0``."""
    measurement = sim.measurement
    frame = measurement.frame if measurement is not None else robot.ee_frame
    pose = frame_pose(robot, frame, sim.q0)
    joints = tuple(
        JointSetup(j, m.name, float(m.torque_limit), float(m.motor.i_max))
        for j, m in zip(robot.joint_names, robot.modules, strict=True)
    )
    return RunSetup(
        robot=robot.name,
        joints=joints,
        fixed_joints=robot.fixed_joints,
        frame=replace(pose, tracked=measurement is not None),
        notes=robot.notes,
    )
