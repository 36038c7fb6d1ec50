"""Arms from example-robot-data (Franka Panda, UR5) with a joint module in every joint.

example-robot-data 6 ships its robots under the cmeel prefix
(``site-packages/cmeel.prefix/share/example-robot-data/robots``) without a Python loader; the
URDF's ``package://`` mesh paths are resolved against that folder, so MuJoCo loads the collision
STL files and meshcat the visual meshes. Which module sits in which joint, the joints' torque
limits and the home postures are data: ``models/arms.toml``.
"""

from __future__ import annotations

import functools
import sys
import sysconfig
import tomllib
from dataclasses import replace
from pathlib import Path

from cobot_uk import validation as v
from cobot_uk.actuators.params import MODELS_DIR, JointModuleParams, module_library
from cobot_uk.errors import ModelError, UnknownNameError
from cobot_uk.robots import urdf as urdf_tools
from cobot_uk.robots.description import RobotDescription

ARMS_FILE = MODELS_DIR / "arms.toml"
PACKAGE_PREFIX = "package://example-robot-data/robots/"
_KEYS = ("urdf", "joints", "fixed_joints", "modules", "torque_limit_from_urdf", "home", "flange",
         "payload_offset", "rated_payload_kg")  # fmt: skip


@functools.cache
def robots_dir() -> Path:
    """The example-robot-data ``robots`` folder of the installed package."""
    roots = [sysconfig.get_paths()["purelib"], *sys.path]
    for root in roots:
        candidate = Path(root) / "cmeel.prefix" / "share" / "example-robot-data" / "robots"
        if candidate.is_dir():
            return candidate
    raise ModelError(
        "example-robot-data's robots were not found under any cmeel.prefix; "
        "install it with: pip install example-robot-data"
    )


@functools.cache
def _arms() -> dict:
    with ARMS_FILE.open("rb") as fh:
        return tomllib.load(fh)


def arm_names() -> list[str]:
    return sorted(_arms())


def module_for_limit(
    module: JointModuleParams, torque_limit: float, joint: str
) -> JointModuleParams:
    """The module with its current limit set so that ``eta N k_t i_max`` = ``torque_limit``."""
    torque_limit = v.positive(f"torque limit of {joint}", torque_limit)
    i_max = torque_limit / module.joint_torque_constant
    if i_max > module.motor.i_max * (1 + 1e-12) or torque_limit > module.reducer.peak_torque:
        raise ModelError(
            f"joint {joint}: module {module.name!r} cannot deliver {torque_limit:g} N m "
            f"(at most {min(module.torque_limit, module.reducer.peak_torque):g} N m)"
        )
    return replace(module, motor=replace(module.motor, i_max=i_max))


def arm_robot(
    name: str, modules_file: str | Path | None = None, modules: list[str] | None = None
) -> RobotDescription:
    """The arm ``name`` of ``models/arms.toml``; ``modules`` (one module name per joint) replace
    its module choice, from the shipped modules and ``modules_file``'s (a joint-module data file
    of one's own, whose modules replace shipped ones of the same name)."""
    arms = _arms()
    if name not in arms:
        raise UnknownNameError("robot", name, arm_names())
    cfg = dict(arms[name])
    if modules is not None:
        if not isinstance(modules, (list, tuple)) or not all(isinstance(m, str) for m in modules):
            raise ModelError(
                f"robot.options.modules of {name!r} must be a list of module names (one per "
                f"joint), got {modules!r}"
            )
        cfg["modules"] = list(modules)
    if modules_file is not None and not isinstance(modules_file, (str, Path)):
        raise ModelError(
            f"robot.options.modules_file of {name!r} must be a file path, got {modules_file!r}"
        )
    v.check_keys(f"{ARMS_FILE.name} [{name}]", cfg, _KEYS)
    root = robots_dir()
    path = root / cfg["urdf"]
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ModelError(f"cannot read the URDF of {name!r}: {path}") from exc
    text = urdf_tools.decode_xml(raw, path)  # as a user's URDF is read
    text = text.replace(PACKAGE_PREFIX, f"{root.as_posix()}/")
    if cfg["fixed_joints"]:
        text = urdf_tools.fix_joints(text, cfg["fixed_joints"])
    library, notes = module_library(modules_file)
    joints = tuple(cfg["joints"])
    if len(cfg["modules"]) != len(joints):
        raise ModelError(
            f"{name}: {len(joints)} joints ({', '.join(joints)}) but {len(cfg['modules'])} modules"
        )
    unknown = [m for m in cfg["modules"] if m not in library]
    if unknown:
        raise UnknownNameError("joint module", unknown[0], list(library))
    modules = [library[m] for m in cfg["modules"]]
    if cfg["torque_limit_from_urdf"]:
        efforts = urdf_tools.joint_efforts(text, joints)
        modules = [
            module_for_limit(m, e, j) for m, e, j in zip(modules, efforts, joints, strict=True)
        ]
    return RobotDescription(
        name=name,
        urdf=text,
        joint_names=joints,
        modules=tuple(modules),
        home=cfg["home"],
        flange_link=cfg["flange"],
        payload_offset=tuple(cfg["payload_offset"]),
        mesh_dirs=(str(root),),
        rated_payload_kg=cfg.get("rated_payload_kg"),
        fixed_joints=tuple(cfg["fixed_joints"]),
        notes=notes,
    )


def panda(
    modules: list[str] | None = None, modules_file: str | Path | None = None
) -> RobotDescription:
    """Franka Emika Panda, 7 joints, gripper fixed closed."""
    return arm_robot("panda", modules_file, modules)


def ur5(
    modules: list[str] | None = None, modules_file: str | Path | None = None
) -> RobotDescription:
    """Universal Robots UR5, 6 joints."""
    return arm_robot("ur5", modules_file, modules)
