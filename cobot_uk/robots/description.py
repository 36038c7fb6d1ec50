"""A robot as cobot_uk sees it: URDF text, its joints, one joint module per joint."""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from cobot_uk.actuators.params import JointModuleParams
from cobot_uk.errors import InvalidParameterError, UnknownNameError
from cobot_uk.robots import urdf as urdf_tools


@dataclass(frozen=True)
class RobotDescription:
    """Everything needed to build the Pinocchio and MuJoCo models of one robot.

    ``urdf`` is the rigid-body description *without* payload or deviations; the plant's truth
    adds those with :func:`cobot_uk.robots.urdf.add_payload` / ``scale_inertials``.
    """

    name: str
    urdf: str
    joint_names: tuple[str, ...]
    modules: tuple[JointModuleParams, ...]
    home: np.ndarray  # home posture [rad], shape (n,)
    flange_link: str  # link that carries the payload / end effector
    payload_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)  # in the flange link [m]
    mesh_dirs: tuple[str, ...] = field(default_factory=tuple)
    ee_frame: str = ""  # end-effector frame for viewing (default: the flange link)
    rated_payload_kg: float | None = None  # the maker's rated payload, where one is known
    fixed_joints: tuple[str, ...] = ()  # movable joints of the source URDF frozen (at zero)
    notes: tuple[str, ...] = ()  # what building it decided for the user (printed by a run)
    source: str = ""  # the URDF file a user's arm was read from ("": a registered robot)
    lower: np.ndarray = field(init=False)
    upper: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        n = len(self.joint_names)
        if len(self.modules) != n:
            raise InvalidParameterError(
                f"robot {self.name!r}: {n} joints but {len(self.modules)} joint modules"
            )
        movable = urdf_tools.movable_joints(self.urdf)
        missing = [j for j in self.joint_names if j not in movable]
        if missing:
            raise InvalidParameterError(f"robot {self.name!r}: joints {missing} not in the URDF")
        home = np.array(self.home, dtype=float)
        if home.shape != (n,):
            raise InvalidParameterError(f"home must have shape ({n},), got {home.shape}")
        object.__setattr__(self, "home", home)
        if not self.ee_frame:
            object.__setattr__(self, "ee_frame", self.flange_link)
        lower, upper = urdf_tools.joint_limits(self.urdf, self.joint_names)
        object.__setattr__(self, "lower", lower)
        object.__setattr__(self, "upper", upper)
        check_within_limits(self, home, "home")

    @property
    def n(self) -> int:
        return len(self.joint_names)

    @property
    def torque_limit(self) -> np.ndarray:
        return np.array([m.torque_limit for m in self.modules])

    @property
    def reflected_inertia(self) -> np.ndarray:
        return np.array([m.reflected_inertia for m in self.modules])

    @property
    def reflected_damping(self) -> np.ndarray:
        return np.array([m.reflected_damping for m in self.modules])


@functools.lru_cache(maxsize=16)
def frame_names(urdf: str) -> tuple[str, ...]:
    """The frames a task, the viewer or the nominal model can name: Pinocchio's frames of the
    URDF (every link, every joint, fixed or not)."""
    import pinocchio as pin

    return tuple(f.name for f in pin.buildModelFromXML(urdf).frames)


def check_frame(robot: RobotDescription, name: str, what: str = "frame") -> str:
    """``name`` if it is a frame of ``robot`` (:func:`frame_names`), else an error listing them."""
    names = frame_names(robot.urdf)
    if not isinstance(name, str) or name not in names:
        raise UnknownNameError(what, str(name), [n for n in names if n != "universe"])
    return name


def check_within_limits(robot: RobotDescription, q: np.ndarray, what: str) -> None:
    """Raise if a posture lies outside the joint limits, naming the joints."""
    q = np.asarray(q, dtype=float)
    bad = [
        f"{name}={qi:.4g} (allowed [{lo:.4g}, {hi:.4g}])"
        for name, qi, lo, hi in zip(robot.joint_names, q, robot.lower, robot.upper, strict=True)
        if not (lo <= qi <= hi)
    ]
    if bad:
        raise InvalidParameterError(f"{what} posture outside the joint limits: {'; '.join(bad)}")
