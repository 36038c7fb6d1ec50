"""A user's own arm from a URDF file, with a joint module in every joint.

``urdf_robot(path, modules=...)`` is all an arm needs: the movable joints are taken in the
URDF's order (or named), a gripper's fingers (prismatic joints whose name holds finger, gripper,
jaw or claw) are frozen at zero unless ``fixed_joints`` says otherwise, each other joint gets a
joint module (``"auto"``: the smallest module that delivers the joint's URDF effort limit; or
one name for all, a list, or a table from joint to module name, from
``models/joint_modules.toml`` and a file of one's own, whose modules replace shipped ones of the
same name), its current limit set from the URDF's effort limit, and the end-effector frame is
the last movable joint's child link unless named, and the home posture is zero where zero lies
20 degrees inside a joint's limits, else the middle of its range, unless given.
``package://NAME/...`` mesh paths resolve against the URDF's own package (the folder above its
``urdf/`` folder, the ROS layout), against ``package_dirs``, or, for example-robot-data's
robots, against its installed folder. Continuous joints become revolute joints of +-2 pi
(Pinocchio gives a continuous joint two coordinates). Its collision meshes must be STL or OBJ
(MuJoCo reads no COLLADA ``.dae``; the error says how to convert them).
"""

from __future__ import annotations

import contextlib
import re
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path

import numpy as np

from cobot_uk.actuators.params import module_library
from cobot_uk.errors import CobotUKError, ModelError, ScenarioError, UnknownNameError
from cobot_uk.robots import urdf as urdf_tools
from cobot_uk.robots.arms import module_for_limit, robots_dir
from cobot_uk.robots.description import RobotDescription

ModuleChoice = str | Sequence[str] | Mapping[str, str]
HOME_MARGIN = np.deg2rad(20.0)  # default home: zero when it lies this far inside the limits


def _resolve_packages(text: str, path: Path, package_dirs: Sequence[str | Path]) -> str:
    def where(package: str) -> Path:
        if package == "example-robot-data":
            return robots_dir().parent
        for base in [*map(Path, package_dirs), path.parent.parent.parent, path.parent.parent]:
            if (base / package).is_dir():
                return base / package
            if base.name == package:
                return base
        raise ModelError(
            f"{path}: cannot find the package {package!r} of its package:// paths; give its "
            "folder in package_dirs (scenario: robot.package_dirs)"
        )

    def sub(match: re.Match) -> str:
        return f"{where(match.group(1)).as_posix()}/"

    return re.sub(r"package://([^/]+)/", sub, text)


ERD_PREFIX = "package://example-robot-data/robots/"


def urdf_path(path: str | Path) -> Path:
    """A URDF path; ``package://example-robot-data/robots/...`` names one of the robots that
    example-robot-data installs."""
    text = str(path)
    if text.startswith(ERD_PREFIX):
        return robots_dir() / text[len(ERD_PREFIX) :]
    if text.startswith("package://"):
        raise ScenarioError(
            f"robot.urdf {text!r}: only package://example-robot-data/robots/... is known; give "
            "other URDFs as file paths"
        )
    return Path(path)


def urdf_robot(
    path: str | Path,
    *,
    modules: ModuleChoice = "auto",
    joints: Sequence[str] | None = None,
    fixed_joints: Sequence[str] | None = None,
    home: Sequence[float] | None = None,
    flange: str | None = None,
    torque_limit_from_urdf: bool = True,
    modules_file: str | Path | None = None,
    package_dirs: Sequence[str | Path] = (),
    name: str | None = None,
) -> RobotDescription:
    """The arm of the URDF at ``path`` with one joint module per movable joint.

    ``fixed_joints``: the movable joints to freeze (at zero); default (``None``) a gripper's
    fingers, :data:`~cobot_uk.robots.urdf.FINGER_RULE` (``[]``: none). Where ``joints`` is
    given, every other movable joint is frozen too. ``modules`` name modules of the shipped
    catalogue and of ``modules_file`` (whose module of a shipped name replaces it)."""
    path = urdf_path(path)
    for folder in package_dirs:
        if not Path(folder).is_dir():
            raise ScenarioError(
                f"robot.package_dirs: {folder} is not a folder (a folder that holds the packages "
                "of the URDF's package:// paths)"
            )
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ScenarioError(f"cannot read the URDF {path}: {exc.strerror or exc}") from exc
    with naming_urdf(path):
        text = urdf_tools.decode_xml(raw, path)
        urdf_tools.check_values(text)
        return _robot(path, text, modules=modules, joints=joints, fixed_joints=fixed_joints,
                      home=home, flange=flange, torque_limit_from_urdf=torque_limit_from_urdf,
                      modules_file=modules_file, package_dirs=package_dirs, name=name)  # fmt: skip


@contextlib.contextmanager
def naming_urdf(path: str | Path) -> Iterator[None]:
    """Within the block, an error of the package's that does not name the URDF file is raised
    again (the same error) with the file's path in front: every refusal of a user's URDF
    names it."""
    try:
        yield
    except CobotUKError as exc:
        if str(path) not in str(exc):
            exc.args = (f"{path}: {exc}", *exc.args[1:])
        raise


def _robot(
    path: Path,
    text: str,
    *,
    modules: ModuleChoice,
    joints: Sequence[str] | None,
    fixed_joints: Sequence[str] | None,
    home: Sequence[float] | None,
    flange: str | None,
    torque_limit_from_urdf: bool,
    modules_file: str | Path | None,
    package_dirs: Sequence[str | Path],
    name: str | None,
) -> RobotDescription:
    """:func:`urdf_robot` of the decoded, checked text of the URDF ``path``."""
    text = _resolve_packages(text, path, package_dirs)
    frozen, notes = _frozen_joints(text, joints, fixed_joints)
    if frozen:
        text = urdf_tools.fix_joints(text, frozen)
    text = urdf_tools.continuous_to_revolute(text)
    movable = urdf_tools.movable_joints(text)
    joints = tuple(movable if joints is None else joints)
    if not joints:
        raise ModelError(f"{path}: the URDF has no movable joint")
    library, library_notes = module_library(modules_file)
    if modules == "auto":
        names = _auto_modules(library, urdf_tools.joint_efforts(text, joints), joints)
    else:
        names = _module_names(modules, joints)
    for m in names:
        if m not in library:
            raise UnknownNameError("joint module", m, list(library))
    mods = [library[m] for m in names]
    if torque_limit_from_urdf:
        efforts = urdf_tools.joint_efforts(text, joints)
        mods = [module_for_limit(m, e, j) for m, e, j in zip(mods, efforts, joints, strict=True)]
    lower, upper = urdf_tools.joint_limits(text, joints)
    if home is None:  # zero where it lies HOME_MARGIN inside the limits, else mid-range
        inside = (lower + HOME_MARGIN <= 0.0) & (upper - HOME_MARGIN >= 0.0)
        home = np.where(inside, 0.0, 0.5 * (lower + upper))
    flange = flange or urdf_tools.child_link(text, joints[-1])
    if flange not in urdf_tools.link_names(text):
        raise UnknownNameError("link", flange, urdf_tools.link_names(text))
    return RobotDescription(
        name=name or path.stem,
        urdf=text,
        joint_names=joints,
        modules=tuple(mods),
        home=np.asarray(home, dtype=float),
        flange_link=flange,
        mesh_dirs=(str(path.parent),),
        source=str(path),
        fixed_joints=tuple(frozen),
        notes=(*notes, *_sliding_notes(text, joints), *library_notes),
    )


def _sliding_notes(urdf: str, joints: Sequence[str]) -> tuple[str, ...]:
    """A note where a prismatic joint is driven: a joint module is a rotary motor and gear, and
    the library's joint quantities are angles, so the joint is run as if metres were radians."""
    sliding = [j for j in urdf_tools.prismatic_joints(urdf) if j in joints]
    if not sliding:
        return ()
    return (
        f"{', '.join(sliding)}: prismatic, each driven by a rotary joint module as if its metres "
        "were radians (its force limit [N] taken as the module's torque limit [N m], its error "
        "shown in deg); a joint task moves it by task.amplitude_deg in those units, so give "
        "such a joint its own amplitude (one value per joint), or freeze it "
        "(robot.fixed_joints, --fixed-joints)",
    )


def _frozen_joints(
    urdf: str, joints: Sequence[str] | None, fixed_joints: Sequence[str] | None
) -> tuple[list[str], tuple[str, ...]]:
    """The movable joints to freeze, and a note where they were not named one by one: the
    ``fixed_joints`` given, those left out of ``joints``, and (``fixed_joints`` not given) the
    gripper's fingers."""
    movable = urdf_tools.movable_joints(urdf)
    for joint in joints or ():
        if joint not in movable:
            raise UnknownNameError("movable joint", joint, movable)
    fixed = None if fixed_joints is None else list(dict.fromkeys(fixed_joints))
    for joint in fixed or ():
        if joint not in movable:
            raise UnknownNameError("robot.fixed_joints (--fixed-joints) joint", joint, movable)
    both = [j for j in joints or () if j in (fixed or ())]
    if both:
        raise ScenarioError(
            f"robot.joints and robot.fixed_joints both name {both}: a joint gets a module "
            "(joints) or is frozen (fixed_joints), not both"
        )
    frozen, notes = list(fixed or ()), []
    if joints is not None:
        left_out = [j for j in movable if j not in joints and j not in frozen]
        if left_out:
            frozen += left_out
            notes.append(
                f"{', '.join(left_out)}: not in robot.joints, frozen at zero without a joint module"
            )
    elif fixed is None:
        fingers = urdf_tools.finger_joints(urdf)
        if fingers:
            frozen += fingers
            notes.append(
                f"{', '.join(fingers)}: a gripper's fingers ({urdf_tools.FINGER_RULE}), "
                "frozen at zero without a joint module; to drive them too: "
                "robot.fixed_joints = [] (--fixed-joints none), or name the joints to freeze"
            )
    return [j for j in movable if j in frozen], tuple(notes)


def _auto_modules(library: Mapping, efforts: Sequence[float], joints: Sequence[str]) -> list[str]:
    """For each joint the module of the library with the smallest peak torque that still
    delivers the joint's URDF effort limit."""
    ranked = sorted(library.values(), key=lambda m: m.torque_limit)
    names = []
    for joint, effort in zip(joints, efforts, strict=True):
        fit = [m for m in ranked if min(m.torque_limit, m.reducer.peak_torque) >= effort]
        if not fit:
            strongest = ranked[-1]
            raise ModelError(
                f"joint {joint!r}: no joint module delivers its URDF effort limit {effort:g} N m "
                f"(the strongest, {strongest.name!r}, gives {strongest.torque_limit:g} N m); "
                "give robot.modules and a modules_file with a module that does"
            )
        names.append(fit[0].name)
    return names


def _module_names(modules: ModuleChoice, joints: tuple[str, ...]) -> list[str]:
    if isinstance(modules, str):
        return [modules] * len(joints)
    if isinstance(modules, Mapping):
        missing = [j for j in joints if j not in modules]
        extra = [j for j in modules if j not in joints]
        if missing or extra:
            raise ScenarioError(
                f"robot.modules must name a module for every joint: missing {missing}, "
                f"not joints of the arm {extra}"
            )
        return [str(modules[j]) for j in joints]
    names = [str(m) for m in modules]
    if len(names) != len(joints):
        raise ScenarioError(
            f"robot.modules must be one module name or {len(joints)} (one per joint), got "
            f"{len(names)}"
        )
    return names
