"""A user's own arm from a URDF file, with a joint module in every joint.

``urdf_robot(path, modules=...)`` is all an arm needs: the movable joints are taken in the
URDF's order (or named), each gets a joint module (one name for all, a list, or a table from
joint to module name, from ``models/joint_modules.toml`` or a file of one's own), its current
limit set from the URDF's effort limit, and the end-effector frame is the last movable joint's
child link unless named. ``package://NAME/...`` mesh paths resolve against the URDF's own
package (the folder above its ``urdf/`` folder, the ROS layout), against ``package_dirs``, or,
for example-robot-data's robots, against its installed folder. Continuous joints become
revolute joints of +-2 pi (Pinocchio gives a continuous joint two coordinates).
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from cobot_uk.actuators.params import load_modules
from cobot_uk.errors import ModelError, ScenarioError, UnknownNameError
from cobot_uk.robots import urdf as urdf_tools
from cobot_uk.robots.arms import module_for_limit, robots_dir
from cobot_uk.robots.description import RobotDescription

ModuleChoice = str | Sequence[str] | Mapping[str, str]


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


def urdf_robot(
    path: str | Path,
    *,
    modules: ModuleChoice = "tbm6025_csf17",
    joints: Sequence[str] | None = None,
    fixed_joints: Sequence[str] = (),
    home: Sequence[float] | None = None,
    flange: str | None = None,
    torque_limit_from_urdf: bool = True,
    modules_file: str | Path | None = None,
    package_dirs: Sequence[str | Path] = (),
    name: str | None = None,
) -> RobotDescription:
    """The arm of the URDF at ``path`` with one joint module per movable joint."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ScenarioError(f"cannot read the URDF {path}: {exc.strerror or exc}") from exc
    text = _resolve_packages(text, path, package_dirs)
    if fixed_joints:
        text = urdf_tools.fix_joints(text, fixed_joints)
    text = urdf_tools.continuous_to_revolute(text)
    movable = urdf_tools.movable_joints(text)
    joints = tuple(movable if joints is None else joints)
    unknown = [j for j in joints if j not in movable]
    if unknown:
        raise UnknownNameError("movable joint", unknown[0], movable)
    if not joints:
        raise ModelError(f"{path}: the URDF has no movable joint")
    names = _module_names(modules, joints)
    library = load_modules() if modules_file is None else load_modules(modules_file)
    for m in names:
        if m not in library:
            raise UnknownNameError("joint module", m, list(library))
    mods = [library[m] for m in names]
    if torque_limit_from_urdf:
        efforts = urdf_tools.joint_efforts(text, joints)
        mods = [module_for_limit(m, e, j) for m, e, j in zip(mods, efforts, joints, strict=True)]
    lower, upper = urdf_tools.joint_limits(text, joints)
    if home is None:  # zero where the limits allow, else the middle of the range
        home = np.where((lower <= 0.0) & (upper >= 0.0), 0.0, 0.5 * (lower + upper))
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
    )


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
