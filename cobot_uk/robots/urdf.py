"""Edits of URDF text shared by every robot: payloads, inertial deviations, fixed joints.

Pinocchio and MuJoCo are both built from the text these functions return, so a change made here
reaches both models identically.
"""

from __future__ import annotations

import codecs
import re
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Mapping
from pathlib import Path

import numpy as np

from cobot_uk import validation as v
from cobot_uk.errors import ModelError, ScenarioError

# MuJoCo keeps only collision geometry (it cannot read the visual .dae meshes; meshcat shows
# those); every link stays a body so its inertia is exactly the URDF's.
MUJOCO_COMPILER = '<compiler discardvisual="true" fusestatic="false" balanceinertia="false"/>'


def _parse(urdf: str) -> ET.Element:
    try:
        return ET.fromstring(urdf)
    except ET.ParseError as exc:
        raise ModelError(f"URDF is not valid XML: {exc}") from exc


def _dump(root: ET.Element) -> str:
    return ET.tostring(root, encoding="unicode")


def link_names(urdf: str) -> list[str]:
    return [link.get("name") for link in _parse(urdf).findall("link")]


def inertial_links(urdf: str) -> list[str]:
    """Names of the links that carry an ``<inertial>``, in document order."""
    return [
        lk.get("name") for lk in _parse(urdf).findall("link") if lk.find("inertial") is not None
    ]


def movable_joints(urdf: str) -> list[str]:
    """Names of the revolute/continuous/prismatic joints, in document order."""
    kinds = {"revolute", "continuous", "prismatic"}
    return [j.get("name") for j in _parse(urdf).findall("joint") if j.get("type") in kinds]


# A gripper's finger joints, frozen by default on a user's arm (they are not arm joints, and a
# joint module in each would only add two sliding masses to the arm's task): the prismatic
# joints whose name contains one of these words, in any case.
FINGER_WORDS = ("finger", "gripper", "jaw", "claw")
FINGER_RULE = "prismatic joints whose name holds finger, gripper, jaw or claw"


def prismatic_joints(urdf: str) -> list[str]:
    """The prismatic (sliding) joints, in document order."""
    return [j.get("name") for j in _parse(urdf).findall("joint") if j.get("type") == "prismatic"]


def finger_joints(urdf: str) -> list[str]:
    """The prismatic joints whose name contains one of :data:`FINGER_WORDS` (any case), in
    document order: a gripper's fingers."""
    return [
        name
        for name in prismatic_joints(urdf)
        if any(word in (name or "").lower() for word in FINGER_WORDS)
    ]


def collision_meshes(urdf: str) -> list[str]:
    """The mesh files of every link's ``<collision>`` geometry, in document order (MuJoCo
    builds its geoms from these, the visual ones are discarded)."""
    return [
        mesh.get("filename", "")
        for link in _parse(urdf).findall("link")
        for collision in link.findall("collision")
        for mesh in collision.iter("mesh")
    ]


def check_mujoco_meshes(urdf: str) -> None:
    """Refuse a URDF with COLLADA (``.dae``) collision meshes, which MuJoCo cannot read, naming
    the first such file and how to convert it."""
    dae = list(dict.fromkeys(f for f in collision_meshes(urdf) if f.lower().endswith(".dae")))
    if dae:
        raise ModelError(
            f"MuJoCo cannot read the COLLADA collision mesh {dae[0]} ({len(dae)} .dae file(s) "
            "among its collision meshes): convert each to STL or OBJ, e.g. with assimp "
            '(`assimp export in.dae out.stl`), trimesh (`python -c "import trimesh; '
            "trimesh.load('in.dae', force='mesh').export('out.stl')\"`), MeshLab or Blender, "
            'then point the URDF\'s <collision> <mesh filename="..."> at the new files (a '
            "package://NAME/ path resolves against the URDF's own package or "
            "robot.package_dirs); the .dae visual meshes can stay, the viewer reads them"
        )


def continuous_to_revolute(urdf: str, limit: float = 2 * np.pi) -> str:
    """Continuous joints as revolute joints of ``+-limit`` [rad] (one coordinate each)."""
    root = _parse(urdf)
    changed = False
    for joint in root.findall("joint"):
        if joint.get("type") == "continuous":
            joint.set("type", "revolute")
            lim = joint.find("limit")
            if lim is None:
                lim = ET.SubElement(joint, "limit", effort="0", velocity="0")
            lim.set("lower", repr(-limit))
            lim.set("upper", repr(limit))
            changed = True
    return _dump(root) if changed else urdf


def child_link(urdf: str, joint: str) -> str:
    """The child link of ``joint``."""
    for j in _parse(urdf).findall("joint"):
        if j.get("name") == joint:
            return j.find("child").get("link")
    raise ModelError(f"joint {joint!r} is not in the URDF")


def ensure_mujoco_compiler(urdf: str) -> str:
    """Add MuJoCo's ``<mujoco><compiler .../></mujoco>`` extension if absent."""
    root = _parse(urdf)
    if root.find("mujoco") is None:
        root.insert(0, ET.fromstring(f"<mujoco>{MUJOCO_COMPILER}</mujoco>"))
    return _dump(root)


def fix_joints(urdf: str, names: Iterable[str]) -> str:
    """Turn the named joints into fixed joints (e.g. a gripper's fingers)."""
    names = set(names)
    root = _parse(urdf)
    found = set()
    for joint in root.findall("joint"):
        if joint.get("name") in names:
            joint.set("type", "fixed")
            for tag in ("limit", "axis", "dynamics", "mimic", "safety_controller"):
                for child in joint.findall(tag):
                    joint.remove(child)
            found.add(joint.get("name"))
    missing = names - found
    if missing:
        raise ModelError(f"cannot fix joints {sorted(missing)}: not in the URDF")
    return _dump(root)


def scale_inertials(
    urdf: str, mass_scale: float | Mapping[str, float] = 1.0, inertia_scale: float | None = None
) -> str:
    """Scale every link's mass (and rotational inertia) by a factor (or a factor per link).

    ``inertia_scale`` defaults to ``mass_scale`` (a uniform density change). The centre of mass
    is kept.
    """
    root = _parse(urdf)
    for link in root.findall("link"):
        name = link.get("name")
        inertial = link.find("inertial")
        if inertial is None:
            continue
        ms = mass_scale.get(name, 1.0) if isinstance(mass_scale, Mapping) else mass_scale
        isc = ms if inertia_scale is None else inertia_scale
        v.positive(f"mass scale of link {name!r}", ms)
        v.positive(f"inertia scale of link {name!r}", isc)
        mass = inertial.find("mass")
        if mass is not None:
            mass.set("value", repr(float(mass.get("value")) * float(ms)))
        inertia = inertial.find("inertia")
        if inertia is not None:
            for key in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
                if inertia.get(key) is not None:
                    inertia.set(key, repr(float(inertia.get(key)) * float(isc)))
    return _dump(root)


def add_payload(
    urdf: str,
    parent_link: str,
    mass: float,
    xyz: Iterable[float] = (0.0, 0.0, 0.0),
    radius: float = 0.03,
    name: str = "payload",
) -> str:
    """Attach a solid sphere of ``mass`` [kg] and ``radius`` [m] to ``parent_link`` at ``xyz``.

    A zero mass returns the URDF unchanged.
    """
    mass = v.nonnegative("payload mass", mass)
    if mass == 0.0:
        return urdf
    xyz = v.vector("payload offset", list(xyz), 3)
    radius = v.positive("payload radius", radius)
    root = _parse(urdf)
    if parent_link not in {link.get("name") for link in root.findall("link")}:
        raise ModelError(f"cannot attach a payload to link {parent_link!r}: not in the URDF")
    i = 0.4 * mass * radius**2
    pos = " ".join(repr(float(x)) for x in xyz)
    root.append(
        ET.fromstring(
            f'<link name="{name}"><inertial><origin xyz="0 0 0" rpy="0 0 0"/>'
            f'<mass value="{mass!r}"/><inertia ixx="{i!r}" ixy="0" ixz="0" iyy="{i!r}" iyz="0" '
            f'izz="{i!r}"/></inertial><visual><geometry><sphere radius="{radius!r}"/></geometry>'
            f"</visual></link>"
        )
    )
    root.append(
        ET.fromstring(
            f'<joint name="{name}_joint" type="fixed"><parent link="{parent_link}"/>'
            f'<child link="{name}"/><origin xyz="{pos}" rpy="0 0 0"/></joint>'
        )
    )
    return _dump(root)


def joint_efforts(urdf: str, names: Iterable[str]) -> list[float]:
    """The ``effort`` limits [N m] of the named joints."""
    by_name = {j.get("name"): j for j in _parse(urdf).findall("joint")}
    out = []
    for name in names:
        limit = by_name[name].find("limit") if name in by_name else None
        if limit is None or limit.get("effort") is None:
            raise ModelError(
                f'joint {name!r} has no effort limit in the URDF (<limit effort="..."> [N m]); '
                "a driven joint needs one, its joint module's torque limit"
            )
        (effort,) = _numbers(f'joint {name!r} <limit effort="...">', limit.get("effort"), 1)
        if not effort > 0.0:
            raise ModelError(
                f'joint {name!r} <limit effort="{limit.get("effort")}">: a driven joint needs an '
                "effort limit > 0 [N m], its joint module's torque limit (a continuous joint "
                "without a <limit> has none)"
            )
        out.append(effort)
    return out


def joint_limits(urdf: str, names: Iterable[str]) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper position limits of the named joints (``-inf``/``inf`` if none)."""
    root = _parse(urdf)
    by_name = {j.get("name"): j for j in root.findall("joint")}
    lower, upper = [], []
    for name in names:
        limit = by_name[name].find("limit")
        if limit is None or by_name[name].get("type") == "continuous":
            lower.append(-np.inf)
            upper.append(np.inf)
        else:
            lower.append(float(limit.get("lower", "-inf")))
            upper.append(float(limit.get("upper", "inf")))
    return np.array(lower), np.array(upper)


_XML_DECLARATION = re.compile(
    rb"""^<\?xml[^>]*?\sencoding\s*=\s*["']([A-Za-z0-9._-]+)["'][^>]*\?>"""
)
_BOMS = ((codecs.BOM_UTF32_LE, "utf-32"), (codecs.BOM_UTF32_BE, "utf-32"),
         (codecs.BOM_UTF8, "utf-8-sig"), (codecs.BOM_UTF16_LE, "utf-16"),
         (codecs.BOM_UTF16_BE, "utf-16"))  # fmt: skip


def decode_xml(raw: bytes, path: Path | str) -> str:
    """The text of the XML file ``path`` (its bytes ``raw``), decoded as XML says: by its byte
    order mark, else the encoding its ``<?xml ... encoding="..."?>`` declaration names, else
    UTF-8. The declaration's encoding is taken out of the text (the text is decoded now, and
    is handed on as such). Anything else is a :class:`ScenarioError` naming the file."""
    encoding, declared = "utf-8", None
    for bom, name in _BOMS:
        if raw.startswith(bom):
            encoding = name
            break
    else:
        found = _XML_DECLARATION.match(raw.lstrip()[:200])
        if found:
            declared = found.group(1).decode("ascii")
            try:
                encoding = codecs.lookup(declared).name
            except LookupError:
                raise ScenarioError(
                    f"the URDF {path}: its XML declaration names the encoding {declared!r}, "
                    "which Python does not know; save it as UTF-8"
                ) from None
    try:
        text = raw.decode(encoding)
    except UnicodeDecodeError as exc:
        said = f"the {declared!r} its XML declaration names" if declared else encoding.upper()
        line = raw[: exc.start].count(b"\n") + 1
        raise ScenarioError(
            f"the URDF {path}: byte {raw[exc.start]:#04x} on line {line} is not {said}; "
            'save it as UTF-8 (or declare its encoding: <?xml version="1.0" '
            'encoding="ISO-8859-1"?>)'
        ) from None
    return re.sub(r"""^(\ufeff?\s*<\?xml[^>]*?)\sencoding\s*=\s*["'][^"']*["']""", r"\1",
                  text.lstrip("\ufeff"), count=1)  # fmt: skip


# the heaviest link a URDF may give: a large industrial arm's links weigh hundreds of kg (a
# KUKA KR 1000 titan, 4.7 t in all); beyond this a mass is a typo or a unit slip
MAX_LINK_MASS_KG = 1e4
# a link's inertia entries [kg m^2]: 1e4 kg (the mass bound) at 1 m, an engineering bound
MAX_LINK_INERTIA_KGM2 = 1e4
JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")


def _numbers(where: str, text: str | None, count: int, default: str | None = None) -> np.ndarray:
    """The ``count`` finite numbers of an attribute's text (``default`` where it is absent),
    else a :class:`ModelError` naming ``where``."""
    if text is None:
        if default is None:
            raise ModelError(f"{where} is missing")
        text = default
    try:
        values = np.array([float(x) for x in text.split()], dtype=float)
    except ValueError:
        raise ModelError(f"{where} must be {count} number(s), got {text!r}") from None
    if values.shape != (count,):
        raise ModelError(f"{where} must be {count} number(s), got {text!r}")
    if not np.all(np.isfinite(values)):
        raise ModelError(f"{where} must be finite, got {text!r}")
    return values


def _check_origin(where: str, element: ET.Element) -> None:
    origin = element.find("origin")
    if origin is not None:
        for key in ("xyz", "rpy"):
            _numbers(f'{where} <origin {key}="...">', origin.get(key), 3, "0 0 0")


def _check_inertial(link: str, inertial: ET.Element) -> None:
    """A link's mass and inertia: what a rigid body can have."""
    where = f"link {link!r} <inertial>"
    _check_origin(where, inertial)
    mass_element = inertial.find("mass")
    if mass_element is None:
        raise ModelError(f'{where} has no <mass value="..."/> [kg]')
    (mass,) = _numbers(f'{where} <mass value="...">', mass_element.get("value"), 1)
    if not 0.0 <= mass <= MAX_LINK_MASS_KG:
        raise ModelError(
            f'{where} <mass value="{mass_element.get("value")}">: a link\'s mass [kg] must be in '
            f"[0, {MAX_LINK_MASS_KG:g}]"
        )
    inertia = inertial.find("inertia")
    if inertia is None:
        return
    keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    ixx, ixy, ixz, iyy, iyz, izz = (
        _numbers(f'{where} <inertia {k}="...">', inertia.get(k), 1, "0")[0] for k in keys
    )
    for key, value in zip(keys, (ixx, ixy, ixz, iyy, iyz, izz), strict=True):
        if abs(value) > MAX_LINK_INERTIA_KGM2:  # (1e308 overflowed in the eigenvalues)
            raise ModelError(
                f'{where} <inertia {key}="{inertia.get(key)}">: a link\'s inertia [kg m^2] must '
                f"be within +-{MAX_LINK_INERTIA_KGM2:g}"
            )
    matrix = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    moments = np.linalg.eigvalsh(matrix)  # the principal moments, ascending
    tol = 1e-9 * max(float(np.max(np.abs(moments))), 1e-300)
    if moments[0] < -tol:
        raise ModelError(
            f"{where} <inertia>: not positive semi-definite (principal moments "
            f"{', '.join(f'{m:.4g}' for m in moments)} kg m^2); a rigid body's are >= 0"
        )
    if moments[0] + moments[1] < moments[2] - 1e-6 * moments[2]:
        raise ModelError(
            f"{where} <inertia>: principal moments {', '.join(f'{m:.4g}' for m in moments)} "
            "kg m^2 break the triangle inequality (the smaller two must add up to at least the "
            "largest): no rigid body has this inertia; check the values (and their units)"
        )


def check_values(urdf: str) -> None:
    """Refuse a URDF that no rigid-body model can be built from, naming the element: its
    root not ``<robot>``, a link or joint name twice, a joint's parent or child link missing,
    a mass (beyond [0, :data:`MAX_LINK_MASS_KG`] kg) or inertia (not positive semi-definite,
    or breaking the triangle inequality) no body has, and an origin, axis, limit or mesh scale
    that is not finite numbers (a zero axis included). A :class:`ModelError`."""
    root = _parse(urdf)
    if root.tag != "robot":
        raise ModelError(f"the root element is <{root.tag}>, not <robot>: not a URDF")
    links = [lk.get("name") for lk in root.findall("link")]
    for kind, names in (("link", links), ("joint", [j.get("name") for j in root.findall("joint")])):
        if any(not name for name in names):
            raise ModelError(f"a <{kind}> has no name")
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            raise ModelError(f"<{kind} name={twice[0]!r}> is given more than once")
    for link in root.findall("link"):
        inertial = link.find("inertial")
        if inertial is not None:
            _check_inertial(link.get("name"), inertial)
        for mesh in link.iter("mesh"):
            where = f"link {link.get('name')!r} <mesh filename={mesh.get('filename', '')!r}>"
            scale = _numbers(f'{where} scale="..."', mesh.get("scale"), 3, "1 1 1")
            if np.any(scale == 0.0):
                raise ModelError(f'{where} scale="{mesh.get("scale")}": a zero scale flattens it')
    children = [j.find("child").get("link") for j in root.findall("joint")
                if j.find("child") is not None]  # fmt: skip
    for joint in root.findall("joint"):
        where = f"joint {joint.get('name')!r}"
        if joint.get("type") not in JOINT_TYPES:
            raise ModelError(
                f"{where} type={joint.get('type')!r}: a URDF joint's type is one of "
                f"{', '.join(JOINT_TYPES)}"
            )
        for tag in ("parent", "child"):
            element = joint.find(tag)
            name = None if element is None else element.get("link")
            if name is None:
                raise ModelError(f'{where} has no <{tag} link="..."/>')
            if name not in links:
                raise ModelError(f"{where} <{tag} link={name!r}>: no such link")
        _check_origin(where, joint)
        axis = joint.find("axis")
        if axis is not None:
            xyz = _numbers(f'{where} <axis xyz="...">', axis.get("xyz"), 3, "1 0 0")
            if joint.get("type") != "fixed" and not np.linalg.norm(xyz) > 0.0:
                raise ModelError(f'{where} <axis xyz="{axis.get("xyz")}">: a zero axis')
        limit = joint.find("limit")
        if limit is not None:
            values = {
                key: _numbers(f'{where} <limit {key}="...">', limit.get(key), 1)[0]
                for key in ("lower", "upper", "effort", "velocity")
                if limit.get(key) is not None
            }
            if values.get("lower", -np.inf) > values.get("upper", np.inf):
                raise ModelError(
                    f'{where} <limit lower="{limit.get("lower")}" upper="{limit.get("upper")}">: '
                    "lower is above upper"
                )
            for key in ("effort", "velocity"):
                if values.get(key, 0.0) < 0.0:
                    raise ModelError(f'{where} <limit {key}="{limit.get(key)}">: must be >= 0')
    twice = sorted({c for c in children if children.count(c) > 1})
    if twice:
        raise ModelError(f"link {twice[0]!r} is the child of more than one joint: a URDF is a tree")
    if not links:
        raise ModelError("the URDF has no <link> (a <robot> holds its links and joints)")
    roots = [name for name in links if name not in children]
    if len(roots) != 1:
        shape = (
            "no tree (every link is a joint's child: a cycle)"
            if not roots
            else f"{len(roots)} trees, rooted at {', '.join(map(repr, roots))}"
        )
        raise ModelError(
            f"the URDF's links form {shape}; a URDF is one tree of links joined by joints (one "
            "root link)"
        )
