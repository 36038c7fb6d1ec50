"""The single-joint test bench: one joint module driving a link in the vertical plane.

The link is a slender rod of ``link_length`` [m] and ``link_mass`` [kg] along its x axis; the
joint axis is horizontal (``-y``), so gravity acts and ``q = 0`` holds the link horizontal, with
positive ``q`` lifting it. A tip load is a payload at ``(link_length, 0, 0)`` in the link frame
(values from docs/joint_module_sources.md, "The single-joint bench"). Its rated payload is the
largest of the bench's loads, 1 kg (:data:`RATED_PAYLOAD_KG`): a campaign's payload range
reaches it by default, and a scenario beyond it is refused unless it sets its own
``robot.rated_payload_kg``.
"""

from __future__ import annotations

import math

from cobot_uk import validation as v
from cobot_uk.actuators.params import JointModuleParams, load_module
from cobot_uk.errors import InvalidParameterError
from cobot_uk.robots.description import RobotDescription

DEFAULT_MODULE = "tbm6025_csf17"
# the bench's tip loads are 0, 0.5 and 1 kg (docs/joint_module_sources.md, after the paper's
# experiments, docs/paper_reading.md section 4): its rating is the largest of them
RATED_PAYLOAD_KG = 1.0


def single_joint_urdf(
    link_length: float = 0.3, link_mass: float = 0.5, radius: float = 0.02
) -> str:
    length = v.positive("link_length", link_length)
    mass = v.positive("link_mass", link_mass)
    radius = v.positive("link_radius", radius)
    i_axial = 0.5 * mass * radius**2
    i_trans = mass * (3 * radius**2 + length**2) / 12.0
    half = 0.5 * length
    return f"""<?xml version="1.0"?>
<robot name="joint_module">
  <link name="base">
    <visual><origin xyz="0 0.05 0" rpy="1.5707963 0 0"/>
      <geometry><cylinder radius="0.05" length="0.08"/></geometry></visual>
  </link>
  <link name="link">
    <inertial><origin xyz="{half!r} 0 0" rpy="0 0 0"/><mass value="{mass!r}"/>
      <inertia ixx="{i_axial!r}" ixy="0" ixz="0" iyy="{i_trans!r}" iyz="0" izz="{i_trans!r}"/>
    </inertial>
    <visual><origin xyz="{half!r} 0 0" rpy="0 1.5707963 0"/>
      <geometry><cylinder radius="{radius!r}" length="{length!r}"/></geometry></visual>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="base"/><child link="link"/><origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="{-math.pi!r}" upper="{math.pi!r}" effort="54" velocity="4"/>
  </joint>
</robot>
"""


def joint_module_robot(
    link_length: float = 0.3,
    link_mass: float = 0.5,
    module: JointModuleParams | str = DEFAULT_MODULE,
) -> RobotDescription:
    """The single joint module test bench as a :class:`RobotDescription` (n = 1)."""
    if isinstance(module, str):
        params = load_module(module)
    elif isinstance(module, JointModuleParams):
        params = module
    else:
        raise InvalidParameterError(
            "robot.options.module must be a module name of models/joint_modules.toml, got "
            f"{type(module).__name__}; set single fields in [plant.modules] / [nominal.modules]"
        )
    return RobotDescription(
        name="joint_module",
        urdf=single_joint_urdf(link_length, link_mass),
        joint_names=("joint1",),
        modules=(params,),
        home=[0.0],
        flange_link="link",
        payload_offset=(float(link_length), 0.0, 0.0),
        rated_payload_kg=RATED_PAYLOAD_KG,
    )
