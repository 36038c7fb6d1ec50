"""Scenario files as data: TOML parsed into validated, frozen dataclasses.

A scenario names the robot, the task, the plant's truth (what really happens) and the
controllers' nominal model (what they are told) separately, plus the gains of each controller.
Unknown keys are rejected with the list of valid ones; every value is checked and a bad one
is reported with its field name.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from cobot_uk import validation as v
from cobot_uk.actuators.params import check_module_overrides
from cobot_uk.errors import CobotUKError, InvalidParameterError, ScenarioError
from cobot_uk.simulation.disturbance import Disturbance
from cobot_uk.trajectories.samples import QUAT_ORDERS

JOINT_TASK_KINDS = ("sine", "step", "p2p")
TASK_SPACE_KINDS = ("circle", "line", "eight", "plane", "pose")
FILE_TASK_KINDS = ("file", "ee_file")  # a recorded joint trajectory / end-effector path
TASK_KINDS = JOINT_TASK_KINDS + TASK_SPACE_KINDS + ("custom", *FILE_TASK_KINDS)
# the task keys that apply to some kinds only (the others, kind, duration_s and
# initial_offset_deg, apply to every kind): one given for another kind is refused
_RECORDED = FILE_TASK_KINDS
_SHAPED = TASK_SPACE_KINDS  # the generated end-effector paths
TASK_KEY_KINDS: dict[str, tuple[str, ...]] = {
    "amplitude_deg": ("sine",),
    "period_s": ("sine", *_SHAPED),
    "step_deg": ("step", "p2p"),
    "move_s": ("p2p",),
    "kappa": (*JOINT_TASK_KINDS, *_SHAPED, *_RECORDED),  # a custom constraint has its own
    "size_m": _SHAPED,
    "centre_m": _SHAPED,
    "plane": _SHAPED,
    "speed_m_s": _SHAPED,
    "orientation_amplitude_deg": ("pose",),
    "orientation_axis": ("pose",),
    "posture": (*_SHAPED, "ee_file"),
    "posture_kp": (*_SHAPED, "ee_file"),
    "posture_kd": (*_SHAPED, "ee_file"),
    "constraint": ("custom",),
    "constraint_options": ("custom",),
    "reference": _RECORDED,
    "time_scale": _RECORDED,
    "cutoff_hz": _RECORDED,
    "resample_hz": _RECORDED,
    "hold_last": _RECORDED,
    "angle_unit": ("file",),
    "quat_order": ("ee_file",),
}
FRICTION_KINDS = ("coulomb_viscous", "stribeck")
NOMINAL_FRICTION_KINDS = ("viscous", *FRICTION_KINDS)

Number = float | tuple[float, ...]
# the largest factor of truth over model (mass, friction, motor constant, rotor inertia): a
# deviation study's are tenths to a few; beyond 100 a value is a typo
MAX_SCALE = 100.0


def _number_or_list(name: str, value: Any, *, positive: bool = False) -> Number:
    if isinstance(value, (list, tuple)):
        if not value:
            raise InvalidParameterError(
                f"{name} must be a number or a list of one number per joint, got []"
            )
        arr = v.vector(name, list(value))
        if positive and np.any(arr <= 0):
            raise InvalidParameterError(f"{name} must be > 0, got {list(value)}")
        return tuple(float(x) for x in arr)
    return v.positive(name, value) if positive else v.real(name, value)


@dataclass(frozen=True)
class RobotSpec:
    """The robot: one registered by ``name`` (with builder ``options``), or a user's arm from
    ``urdf`` (a file path, relative to the scenario file, or
    ``package://example-robot-data/robots/...``) with a joint module in every joint:
    ``modules`` is ``"auto"`` (the smallest module that delivers each joint's URDF effort
    limit), one module name, one per joint, or a table from joint name to module name, from
    the shipped ``models/joint_modules.toml`` and ``modules_file`` (a file of one's own, whose
    module of a shipped name replaces it). ``joints`` (default: every movable joint not frozen,
    in URDF order; the others are frozen), ``fixed_joints`` (frozen, held at zero; default: a
    gripper's fingers, the prismatic joints named like finger/gripper/jaw/claw; ``[]``: none),
    ``flange`` (the payload's link; default: the last joint's child link) and ``package_dirs``
    (where the URDF's ``package://`` meshes lie) complete it."""

    name: str | None = None  # default: "joint_module", or the URDF file's stem
    options: dict[str, Any] = field(default_factory=dict)
    home: tuple[float, ...] | None = None  # overrides the robot's home posture [rad]
    frame: str | None = None  # end-effector frame drawn by the viewer (default: the flange)
    urdf: str | None = None
    modules: str | tuple[str, ...] | dict[str, str] = "auto"
    modules_file: str | None = None
    joints: tuple[str, ...] | None = None
    fixed_joints: tuple[str, ...] | None = None  # None: the gripper's fingers
    flange: str | None = None
    package_dirs: tuple[str, ...] = ()
    # the payload a scenario may put on the arm [kg]: the maker's rating (Panda 3, UR5 5) unless
    # set here (an arm of one's own, or an overload study)
    rated_payload_kg: float | None = None

    def __post_init__(self) -> None:
        if self.rated_payload_kg is not None:
            v.positive("robot.rated_payload_kg", self.rated_payload_kg)
        if self.urdf is not None and not (isinstance(self.urdf, str) and self.urdf):
            raise InvalidParameterError(f"robot.urdf must be a path, got {self.urdf!r}")
        if self.name is None:
            stem = Path(self.urdf).stem if self.urdf is not None else "joint_module"
            object.__setattr__(self, "name", stem)
        if not isinstance(self.name, str):
            raise InvalidParameterError(f"robot.name must be a string, got {self.name!r}")
        own = {
            "modules": self.modules != "auto",
            "modules_file": self.modules_file is not None,
            "joints": self.joints is not None,
            "fixed_joints": self.fixed_joints is not None,
            "flange": self.flange is not None,
            "package_dirs": bool(self.package_dirs),
        }
        if self.urdf is None and any(own.values()):
            used = [k for k, on in own.items() if on]
            raise InvalidParameterError(
                f"robot.{used[0]} goes with robot.urdf (a user's arm); a registered robot takes "
                "robot.options"
            )
        if self.urdf is not None and self.options:
            raise InvalidParameterError(
                "robot.options are for registered robots; an arm from robot.urdf takes modules, "
                "joints, fixed_joints, flange, home, frame, modules_file, package_dirs"
            )
        if not isinstance(self.modules, (str, tuple, list, dict)) or (
            not isinstance(self.modules, (str, dict))
            and not all(isinstance(m, str) for m in self.modules)
        ):
            raise InvalidParameterError(
                "robot.modules must be 'auto', a module name, a list of names (one per joint) "
                f"or a table joint = module name, got {self.modules!r}"
            )
        for key in ("joints", "fixed_joints", "package_dirs"):
            value = getattr(self, key)
            if value is not None and (
                not isinstance(value, (list, tuple)) or not all(isinstance(x, str) for x in value)
            ):
                raise InvalidParameterError(f"robot.{key} must be a list of names, got {value!r}")
            if value is not None:
                v.distinct(f"robot.{key}", value)
        for key in ("modules_file", "flange"):
            value = getattr(self, key)
            if value is not None and not isinstance(value, str):
                raise InvalidParameterError(f"robot.{key} must be a string, got {value!r}")
        if self.home is not None:
            object.__setattr__(self, "home", tuple(v.vector("robot.home", list(self.home))))
        if self.frame is not None and not isinstance(self.frame, str):
            raise InvalidParameterError(f"robot.frame must be a string, got {self.frame!r}")
        if not isinstance(self.options, dict):
            raise InvalidParameterError("robot.options must be a table")


@dataclass(frozen=True)
class TaskSpec:
    """The task. Joint tasks (sine, step, p2p): angles in degrees about the home posture.

    End-effector tasks (circle, line, eight: the frame's position on the path; plane: on a
    plane through the centre, moving on a circle within it; pose: the circle with the
    orientation held, or oscillating about ``orientation_axis``): ``size_m`` is the circle's
    radius, the line's length or the eight's half-width, ``centre_m`` the path's centre relative
    to the frame's position at the home posture [m], ``plane`` "xy", "yz", "xz" or a normal
    vector, one loop every ``period_s`` (or at ``speed_m_s`` along the path), starting at rest.
    A redundant arm's remaining freedom is held near home by a posture term (``posture``).

    ``custom``: a constraint of one's own, ``constraint = "package.module:factory"``, called as
    ``factory(robot, **constraint_options)``; the run starts at home plus the initial offset.

    ``file`` / ``ee_file``: a joint trajectory / an end-effector path recorded in the file
    ``reference`` (CSV, .npz or Parquet; its columns: :mod:`cobot_uk.trajectories.samples`),
    fitted by a quintic spline (``cutoff_hz``, ``resample_hz``:
    :mod:`cobot_uk.trajectories.recorded`) and played ``time_scale`` times slower (2: half the
    speeds, a quarter of the accelerations). The run starts at the first sample (plus the
    initial offset) and lasts the file's span times ``time_scale``; a longer ``duration_s`` is
    refused unless ``hold_last`` (then the reference holds the last sample at rest after the
    file's end). ``angle_unit = "deg"``: a joint file in degrees. ``quat_order`` ("wxyz", the
    default, or "xyzw" as scipy's ``as_quat()`` and ROS give it): the order of an ``ee_file``'s
    quaternion where its columns do not name their components (``q0 .. q3``, or an .npz array
    ``quat`` (N, 4)); columns named ``qw, qx, qy, qz`` say which is which.
    """

    kind: str = "sine"
    amplitude_deg: Number = 60.0  # sine amplitude (per joint or all)
    period_s: Number = 4.0  # sine period
    step_deg: Number = 60.0  # step size (step) / displacement (p2p)
    move_s: float = 2.0  # p2p duration of the minimum-jerk move
    initial_offset_deg: Number = 0.0  # q(0) - q_d(0): initial incompatibility
    duration_s: float | None = None  # default 10 s; a recorded task: the file's span
    kappa: float = 20.0  # constraint convergence rate in b = qdot_d - kappa (q - q_d) [1/s]
    size_m: float = 0.1
    centre_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    plane: str | tuple[float, float, float] = "yz"
    speed_m_s: float | None = None
    orientation_amplitude_deg: float = 0.0  # pose: 0 holds the home orientation
    orientation_axis: tuple[float, float, float] = (0.0, 0.0, 1.0)  # world axis of the swing
    posture: bool = True
    posture_kp: float = 25.0  # [1/s^2]
    posture_kd: float = 10.0  # [1/s]
    constraint: str | None = None  # custom: "package.module:factory"
    constraint_options: dict = field(default_factory=dict)
    reference: str | None = None  # file, ee_file: the recorded samples' file
    time_scale: float = 1.0  # file, ee_file: the file's time stretched by this factor
    cutoff_hz: float = 4.0  # the fit's smoothing (0: through every sample exactly)
    resample_hz: float = 0.0  # the fit's knots per second (0: ten times cutoff_hz)
    angle_unit: str = "rad"  # file: the file's angles in "rad" or "deg"
    hold_last: bool = False  # file, ee_file: a duration beyond the file's end holds its last sample
    quat_order: str = "wxyz"  # ee_file: the order of a quaternion of unnamed components

    @property
    def task_space(self) -> bool:
        return self.kind in TASK_SPACE_KINDS or self.kind == "ee_file"

    @property
    def recorded(self) -> bool:
        return self.kind in FILE_TASK_KINDS

    def __post_init__(self) -> None:
        if self.kind not in TASK_KINDS:
            raise InvalidParameterError(
                f"task.kind must be one of {', '.join(TASK_KINDS)}, got {self.kind!r}"
            )
        object.__setattr__(
            self, "amplitude_deg", _number_or_list("task.amplitude_deg", self.amplitude_deg)
        )
        object.__setattr__(
            self, "period_s", _number_or_list("task.period_s", self.period_s, positive=True)
        )
        object.__setattr__(self, "step_deg", _number_or_list("task.step_deg", self.step_deg))
        offset = _number_or_list("task.initial_offset_deg", self.initial_offset_deg)
        object.__setattr__(self, "initial_offset_deg", offset)
        v.positive("task.move_s", self.move_s)
        if self.duration_s is None and not self.recorded:
            object.__setattr__(self, "duration_s", 10.0)
        if self.duration_s is not None:
            v.positive("task.duration_s", self.duration_s)
        v.positive("task.kappa", self.kappa)
        v.positive("task.size_m", self.size_m)
        object.__setattr__(self, "centre_m", tuple(v.vector("task.centre_m", self.centre_m, 3)))
        if not isinstance(self.plane, str):
            object.__setattr__(self, "plane", tuple(v.vector("task.plane", self.plane, 3)))
        if self.speed_m_s is not None:
            v.positive("task.speed_m_s", self.speed_m_s)
        v.real("task.orientation_amplitude_deg", self.orientation_amplitude_deg)
        object.__setattr__(
            self,
            "orientation_axis",
            tuple(v.vector("task.orientation_axis", self.orientation_axis, 3)),
        )
        if not isinstance(self.posture, bool):
            raise InvalidParameterError(f"task.posture must be true or false, got {self.posture!r}")
        v.nonnegative("task.posture_kp", self.posture_kp)
        v.nonnegative("task.posture_kd", self.posture_kd)
        if (self.kind == "custom") != (self.constraint is not None):
            raise InvalidParameterError(
                "task.constraint ('package.module:factory') goes with task.kind = 'custom', and "
                f"kind 'custom' needs it; got kind {self.kind!r}, constraint {self.constraint!r}"
            )
        if self.constraint is not None and not (
            isinstance(self.constraint, str) and ":" in self.constraint
        ):
            raise InvalidParameterError(
                f"task.constraint must be an import path 'package.module:factory', got "
                f"{self.constraint!r}"
            )
        if not isinstance(self.constraint_options, dict):
            raise InvalidParameterError("task.constraint_options must be a table")
        if self.task_space and isinstance(self.period_s, tuple):
            raise InvalidParameterError("task.period_s must be one number for an end-effector task")
        self._check_recorded()

    def _check_recorded(self) -> None:
        if self.recorded != (self.reference is not None):
            raise InvalidParameterError(
                "task.reference (a recorded file) goes with task.kind 'file' or 'ee_file', and "
                f"those kinds need it; got kind {self.kind!r}, reference {self.reference!r}"
            )
        if self.reference is not None and not (isinstance(self.reference, str) and self.reference):
            raise InvalidParameterError(
                f"task.reference must be a file path, got {self.reference!r}"
            )
        v.positive("task.time_scale", self.time_scale)
        if self.time_scale != 1.0 and not self.recorded:
            raise InvalidParameterError(
                f"task.time_scale applies to recorded tasks (file, ee_file), not {self.kind!r}"
            )
        v.nonnegative("task.cutoff_hz", self.cutoff_hz)
        v.nonnegative("task.resample_hz", self.resample_hz)
        if self.angle_unit not in ("rad", "deg"):
            raise InvalidParameterError(
                f"task.angle_unit must be 'rad' or 'deg', got {self.angle_unit!r}"
            )
        if not isinstance(self.hold_last, bool):
            raise InvalidParameterError(
                f"task.hold_last must be true or false, got {self.hold_last!r}"
            )
        if self.hold_last and not self.recorded:
            raise InvalidParameterError(
                f"task.hold_last applies to recorded tasks (file, ee_file), not {self.kind!r}"
            )
        if self.quat_order not in QUAT_ORDERS:
            raise InvalidParameterError(
                f"task.quat_order must be {' or '.join(map(repr, QUAT_ORDERS))} (the order of "
                f"an end-effector file's quaternion components), got {self.quat_order!r}"
            )
        if self.quat_order != QUAT_ORDERS[0] and self.kind != "ee_file":
            raise InvalidParameterError(
                f"task.quat_order applies to an end-effector file (ee_file), not {self.kind!r}"
            )


@dataclass(frozen=True)
class PlantSpec:
    """The truth simulated by MuJoCo (unknown to the controllers)."""

    payload_kg: float = 0.0
    mass_scale: float = 1.0  # every link's mass and inertia times this
    mass_spread: float = 0.0  # and each link's times 1 + U(-spread, spread), drawn from seed
    seed: int = 0  # draws link deviations, encoder offsets and a random disturbance phase
    friction: str = "stribeck"
    friction_scale: float = 1.0
    velocity_reversal: bool = True  # eq. 10 term of the Stribeck model
    ideal_sensors: bool = False  # True: controllers see the exact state (no encoder model)
    encoder_quantisation: bool = True  # False: exact positions (the velocity filter stays)
    velocity_filter: bool = True  # False: the raw position difference is the velocity
    k_t_scale: float = 1.0  # true motor torque constant / nominal
    rotor_inertia_scale: float = 1.0  # true rotor inertia / nominal
    disturbance: Disturbance = field(default_factory=Disturbance)
    # module fields of the truth (ratio, R, k_t, f_c, ...: a number or one per joint), in SI
    # units, replacing the robot's module data before the scale factors above apply
    modules: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "modules", check_module_overrides("plant.modules", self.modules))
        v.nonnegative("plant.payload_kg", self.payload_kg)
        # as far below 1 as MAX_SCALE above: a link's mass and inertia scaled to nothing (1e-300)
        # is not a robot (MuJoCo refuses its inertia), refused naming the key
        v.in_range("plant.mass_scale", self.mass_scale, 1.0 / MAX_SCALE, MAX_SCALE)
        v.in_range("plant.mass_spread", self.mass_spread, 0.0, 0.9)
        v.seed("plant.seed", self.seed)
        if self.friction not in FRICTION_KINDS:
            raise InvalidParameterError(
                f"plant.friction must be one of {', '.join(FRICTION_KINDS)}, got {self.friction!r}"
            )
        v.in_range("plant.friction_scale", self.friction_scale, 0.0, MAX_SCALE, low_open=True)
        for name in ("velocity_reversal", "ideal_sensors", "encoder_quantisation",
                     "velocity_filter"):  # fmt: skip
            value = getattr(self, name)
            if not isinstance(value, bool):
                raise InvalidParameterError(f"plant.{name} must be true or false, got {value!r}")
        v.in_range("plant.k_t_scale", self.k_t_scale, 0.0, MAX_SCALE, low_open=True)
        v.in_range(
            "plant.rotor_inertia_scale", self.rotor_inertia_scale, 0.0, MAX_SCALE, low_open=True
        )


@dataclass(frozen=True)
class NominalSpec:
    """The model the controllers are given."""

    payload_kg: float = 0.0
    friction: str = "coulomb_viscous"  # "viscous": no Coulomb compensation
    friction_scale: float = 1.0
    # width of the tanh replacing sgn(qdot) in the Coulomb term [rad/s]; default: the module's
    friction_smoothing: float | None = None
    # module fields the controllers and the drive are told (as plant.modules); a field set in
    # plant.modules and not here is a mismatch between truth and model
    modules: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        modules = check_module_overrides("nominal.modules", self.modules)
        object.__setattr__(self, "modules", modules)
        v.nonnegative("nominal.payload_kg", self.payload_kg)
        if self.friction not in NOMINAL_FRICTION_KINDS:
            raise InvalidParameterError(
                f"nominal.friction must be one of {', '.join(NOMINAL_FRICTION_KINDS)}, "
                f"got {self.friction!r}"
            )
        v.in_range("nominal.friction_scale", self.friction_scale, 0.0, MAX_SCALE, low_open=True)
        if self.friction_smoothing is not None:
            v.nonnegative("nominal.friction_smoothing", self.friction_smoothing)


@dataclass(frozen=True)
class SimulationSpec:
    dt: float = 1e-3  # control period [s]
    plant_substeps: int = 1  # MuJoCo steps per control period
    max_speed: float = 50.0  # joint speed taken as divergence [rad/s]
    # the task's m, n and the shapes of A, b, c are checked before the run; true: every step
    check_task_every_step: bool = False
    # a run also diverges when a commanded torque stays beyond max_torque_ratio x the joint's
    # limit for torque_fault_s, or its tracking error exceeds max_joint_error_deg on a joint
    # (joint tasks) / max_task_error_mm of position error (end-effector tasks)
    max_torque_ratio: float = 10.0
    torque_fault_s: float = 1.0
    max_joint_error_deg: float = 90.0
    max_task_error_mm: float = 500.0
    max_log_gb: float = 4.0  # the largest log a run may allocate [GB]

    def __post_init__(self) -> None:
        v.positive("simulation.max_torque_ratio", self.max_torque_ratio)
        v.positive("simulation.torque_fault_s", self.torque_fault_s)
        v.positive("simulation.max_joint_error_deg", self.max_joint_error_deg)
        v.positive("simulation.max_task_error_mm", self.max_task_error_mm)
        v.in_range("simulation.max_log_gb", self.max_log_gb, 0.0, 1e6, low_open=True)
        if not isinstance(self.check_task_every_step, bool):
            raise InvalidParameterError(
                "simulation.check_task_every_step must be true or false, got "
                f"{self.check_task_every_step!r}"
            )
        v.in_range("simulation.dt", self.dt, 0.0, 0.01, low_open=True)
        substeps = v.positive_int("simulation.plant_substeps", self.plant_substeps)
        if substeps > MAX_PLANT_SUBSTEPS:  # each is a MuJoCo step: 2**70 would never end
            raise InvalidParameterError(
                f"simulation.plant_substeps must be at most {MAX_PLANT_SUBSTEPS} (a MuJoCo step "
                f"of dt / {MAX_PLANT_SUBSTEPS}: 1 us at dt = 1 ms; more only multiplies the "
                f"run's time), got {substeps}"
            )
        v.positive("simulation.max_speed", self.max_speed)


MAX_PLANT_SUBSTEPS = 1000  # MuJoCo steps per control period at most


@dataclass(frozen=True)
class Scenario:
    name: str = "unnamed"
    description: str = ""
    robot: RobotSpec = field(default_factory=RobotSpec)
    task: TaskSpec = field(default_factory=TaskSpec)
    plant: PlantSpec = field(default_factory=PlantSpec)
    nominal: NominalSpec = field(default_factory=NominalSpec)
    simulation: SimulationSpec = field(default_factory=SimulationSpec)
    controllers: dict[str, dict[str, Any]] = field(default_factory=dict)
    gains_note: str = ""  # how the gains were obtained (hand-written scenarios)
    tuning: dict[str, Any] = field(default_factory=dict)  # provenance written by tune_gains.py

    def __post_init__(self) -> None:
        for key in ("name", "description", "gains_note"):
            if not isinstance(getattr(self, key), str):
                raise InvalidParameterError(
                    f"{key} must be a string, got {type(getattr(self, key)).__name__}"
                )
        dt, task = self.simulation.dt, self.task
        if task.recorded:
            task = self._recorded_duration(task, dt)
            object.__setattr__(self, "task", task)
        v.control_steps(task.duration_s, dt, "task.duration_s", "simulation.dt")
        if task.kind == "sine" or task.task_space:
            shortest = float(np.min(task.period_s))
            if shortest <= 2.0 * dt:
                raise InvalidParameterError(
                    f"task.period_s = {shortest:g} s: a reference sampled every simulation.dt = "
                    f"{dt:g} s can only carry periods above 2 dt = {2 * dt:g} s (the sampling "
                    "theorem); a shorter one aliases"
                )
        if task.kind == "p2p" and task.move_s < dt:
            raise InvalidParameterError(
                f"task.move_s = {task.move_s:g} s is shorter than one control period "
                f"simulation.dt = {dt:g} s"
            )
        offset = float(np.max(np.abs(task.initial_offset_deg)))
        if offset > self.simulation.max_joint_error_deg:
            raise InvalidParameterError(
                f"task.initial_offset_deg = {offset:g} deg is beyond "
                f"simulation.max_joint_error_deg = {self.simulation.max_joint_error_deg:g}: the "
                "run would be stopped as diverged at its first step"
            )
        if task.kind == "p2p" and task.move_s > task.duration_s:
            raise InvalidParameterError(
                f"task.move_s = {task.move_s:g} s is longer than task.duration_s = "
                f"{task.duration_s:g} s: the move would not finish"
            )

    @staticmethod
    def _recorded_duration(task: TaskSpec, dt: float) -> TaskSpec:
        """A recorded task's duration: the file's span (times the time scale) in whole control
        periods where none is given; a longer one only with ``hold_last``."""
        from cobot_uk.trajectories.reference_file import ReferenceFileError, span

        played = span(task.reference) * task.time_scale
        if task.duration_s is None:
            if not played / dt <= v.MAX_CONTROL_STEPS:  # the file's span at its time scale
                raise ReferenceFileError(
                    task.reference,
                    f"played at task.time_scale {task.time_scale:g} the recorded samples span "
                    f"{played:.6g} s, {played / dt:.3g} control periods simulation.dt = {dt:g} "
                    f"s, more than any run can log (at most {v.MAX_CONTROL_STEPS:.0e}); give a "
                    "smaller time scale (--time-scale, task.time_scale)",
                )
            steps = math.floor(played / dt + 1e-9)
            if steps < 1:  # the file's fault (or its time scale's): named as its other errors are
                scaled = (
                    f"played at task.time_scale {task.time_scale:g} the recorded samples span "
                    f"{played:.3g} s, "
                    if task.time_scale != 1.0
                    else "the recorded samples span "
                )
                raise ReferenceFileError(
                    task.reference,
                    f"{scaled}less than one control period simulation.dt = {dt:g} s"
                    + (
                        "; give a larger time scale (--time-scale, task.time_scale)"
                        if task.time_scale < 1.0
                        else ""
                    ),
                )
            return replace(task, duration_s=steps * dt)
        if task.duration_s > played + 1e-9 * max(1.0, played) and not task.hold_last:
            scale = f" played at task.time_scale {task.time_scale:g}" * (task.time_scale != 1)
            raise InvalidParameterError(
                f"task.duration_s = {task.duration_s:g} s is longer than the recorded "
                f"reference: {task.reference} spans {played:.6g} s{scale}; give a duration up "
                f"to {played:.6g} s, or hold the last sample at rest after it with --hold-last "
                "(task.hold_last = true)"
            )
        return task

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _section(cls: type, data: Any, where: str) -> Any:
    return v.from_table(cls, data, f"[{where}]")


def _task(data: Any) -> TaskSpec:
    """The [task] table as a :class:`TaskSpec`: its values checked, then its keys against its
    kind (:data:`TASK_KEY_KINDS`: a key given for a kind it does not apply to is refused)."""
    task = _section(TaskSpec, data, "task")
    for key in data:
        kinds = TASK_KEY_KINDS.get(key, TASK_KINDS)
        if task.kind not in kinds:
            raise InvalidParameterError(
                f"task.{key} applies to the task kind(s) {', '.join(kinds)}, not to "
                f"{task.kind!r}; drop it (or give a task.kind it applies to)"
            )
    return task


def _relative_to(base: Path | None, robot: Any) -> Any:
    """A scenario file's relative robot paths (urdf, modules_file, package_dirs) made relative
    to the file's folder."""
    if base is None or not isinstance(robot, dict):
        return robot
    robot = dict(robot)

    def fix(p: Any) -> Any:
        if not isinstance(p, str) or p.startswith("package://") or Path(p).is_absolute():
            return p
        return str(base / p)

    for key in ("urdf", "modules_file"):
        if key in robot:
            robot[key] = fix(robot[key])
    if isinstance(robot.get("package_dirs"), list):
        robot["package_dirs"] = [fix(p) for p in robot["package_dirs"]]
    return robot


def _reference_relative_to(base: Path | None, task: Any) -> Any:
    """A scenario file's relative ``task.reference`` made relative to the file's folder."""
    if base is None or not isinstance(task, dict) or not isinstance(task.get("reference"), str):
        return task
    ref = task["reference"]
    return task if not ref or Path(ref).is_absolute() else {**task, "reference": str(base / ref)}


def scenario_from_mapping(
    data: dict[str, Any], where: str = "scenario", base: Path | None = None
) -> Scenario:
    """Build a :class:`Scenario` from parsed TOML (or any nested mapping); relative robot
    paths are taken relative to ``base`` (the scenario file's folder) where given."""
    from cobot_uk.controllers import controller_class

    top = ["name", "description", "robot", "task", "plant", "nominal", "simulation",
           "controllers", "gains_note", "tuning"]  # fmt: skip
    try:
        v.check_keys(where, data, top)
        for table in ("robot", "task", "plant", "nominal", "simulation"):
            if not isinstance(data.get(table, {}), dict):
                raise ScenarioError(f"[{table}] must be a table, got {type(data[table]).__name__}")
        plant = dict(data.get("plant", {}))
        if "disturbance" in plant:
            plant["disturbance"] = _section(Disturbance, plant["disturbance"], "plant.disturbance")
        _one_robot(data.get("robot", {}))
        controllers = data.get("controllers", {})
        if not isinstance(controllers, dict):
            raise ScenarioError("[controllers] must be a table of tables")
        for name, gains in controllers.items():
            from cobot_uk.scenario.build import split_kappa

            cls = controller_class(name)
            if not isinstance(gains, dict):
                raise ScenarioError(f"[controllers.{name}] must be a table")
            rest = dict(gains)
            split_kappa(name, rest, 1.0)
            cls.Gains.from_mapping(rest, where=f"controllers.{name}")  # validate now
        tuning = data.get("tuning", {})
        if not isinstance(tuning, dict):
            raise ScenarioError("[tuning] must be a table")
        return Scenario(
            name=data.get("name", "unnamed"),
            description=data.get("description", ""),
            robot=_section(RobotSpec, _relative_to(base, data.get("robot", {})), "robot"),
            task=_task(_reference_relative_to(base, data.get("task", {}))),
            plant=_section(PlantSpec, plant, "plant"),
            nominal=_section(NominalSpec, data.get("nominal", {}), "nominal"),
            simulation=_section(SimulationSpec, data.get("simulation", {}), "simulation"),
            controllers={k: dict(g) for k, g in controllers.items()},
            gains_note=data.get("gains_note", ""),
            tuning=dict(tuning),
        )
    except ScenarioError as exc:
        raise ScenarioError(f"{where}: {exc}") from exc
    except CobotUKError as exc:
        raise ScenarioError(f"{where}: {exc}") from exc
    except TypeError as exc:
        raise ScenarioError(f"{where}: {exc}") from exc


def _one_robot(robot: dict[str, Any]) -> None:
    """Refuse a [robot] table that gives both a registered robot's ``name`` and a ``urdf``:
    which arm runs would be ambiguous (the URDF's, labelled and tuned as the registered one).
    A URDF arm's ``name`` is its label: one of a registered robot is refused unless it is the
    URDF file's own stem (the default label, as a scenario written for it holds)."""
    from cobot_uk.robots import ROBOTS

    name, urdf = robot.get("name"), robot.get("urdf")
    if (
        isinstance(name, str)
        and isinstance(urdf, str)
        and name in ROBOTS
        and name != Path(urdf).stem
    ):
        raise ScenarioError(
            f"robot.name = {name!r} is a registered robot and robot.urdf = {urdf!r} an arm "
            "of one's own: give one of them (robot.name alone runs the registered robot; "
            "with robot.urdf, robot.name is the arm's label and must not be a registered "
            f"robot's: {', '.join(sorted(ROBOTS))})"
        )


def scenario_data(path: str | Path, required: tuple[str, ...] = ("robot", "task")) -> dict:
    """A scenario TOML file as its raw mapping, with the ``required`` tables, its relative
    paths (robot.urdf, robot.modules_file, robot.package_dirs, task.reference) made relative
    to the file's folder: what :func:`scenario_from_mapping` reads (with ``base`` None)."""
    path = Path(path)
    data = v.read_toml(path, "scenario")
    missing = [t for t in required if t not in data]
    if missing:
        raise ScenarioError(
            f"{path}: a scenario file needs the table(s) {', '.join(f'[{t}]' for t in missing)} "
            "(defaults are not guessed for a file)"
        )
    base = path.resolve().parent
    for table, fix in (("robot", _relative_to), ("task", _reference_relative_to)):
        if table in data:
            data[table] = fix(base, data[table])
    return data


def load_scenario(path: str | Path) -> Scenario:
    """Read a scenario TOML file."""
    return scenario_from_mapping(scenario_data(path), where=str(path))
