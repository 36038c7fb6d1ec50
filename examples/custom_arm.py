"""An arm of one's own from its URDF: the xArm7 that example-robot-data ships, with a joint
module in every joint, under uk-arc and PID.

    python examples/custom_arm.py [--urdf PATH] [--duration S]

The same from the command line:

    python scripts/run_arm.py --robot path/to/arm.urdf --modules auto
    python scripts/run_arm.py --scenario scenarios/xarm7_sine.toml
    python scripts/run_arm.py --robot package://example-robot-data/robots/panda_description/urdf/panda.urdf

(the last, an arm with a gripper: its prismatic finger joints are frozen, with a note;
``--fixed-joints none`` drives them, ``--fixed-joints J1,J2`` freezes the joints named).

``urdf_robot`` takes the movable joints in the URDF's order, gives each a module (a table
joint = module here; ``"auto"`` picks the smallest module that delivers each joint's URDF
effort limit), sets each current limit from that effort limit, and resolves the URDF's
``package://`` mesh paths. The module data of the truth and of the model can then be changed
per joint from the scenario (``[plant.modules]``, ``[nominal.modules]``).
"""

from __future__ import annotations

import argparse

from cobot_uk.analysis.metrics import tracking_metrics
from cobot_uk.robots.arms import robots_dir
from cobot_uk.robots.custom import urdf_robot
from cobot_uk.scenario import build_simulation, scenario_from_mapping

MODULES = {"joint1": "large", "joint2": "large", "joint3": "tbm6025_csf17",
           "joint4": "tbm6025_csf17", "joint5": "tbm6025_csf17", "joint6": "small",
           "joint7": "small"}  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--urdf", default=str(robots_dir() / "xarm_description/urdf/xarm7.urdf"))
    p.add_argument("--duration", type=float, default=10.0, help="simulated seconds")
    args = p.parse_args(argv)
    robot = urdf_robot(args.urdf, modules=MODULES, home=[0.0, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0])
    print(f"{robot.name}: {robot.n} joints, modules {[m.name for m in robot.modules]}")
    print(f"  torque limits [N m] {robot.torque_limit.round(1).tolist()}, flange "
          f"{robot.flange_link!r}, frozen joints {list(robot.fixed_joints)}")  # fmt: skip
    scenario = scenario_from_mapping({
        "task": {"kind": "sine", "amplitude_deg": 15.0, "period_s": 4.0},
        "plant": {"payload_kg": 0.5, "modules": {"f_c": 2.5}},  # truth: more Coulomb friction
    })  # fmt: skip
    print(f"sine of 15 deg, {args.duration:g} s: rms / max joint error [deg]")
    for controller in ("uk-arc", "pid"):
        result = build_simulation(scenario, controller, robot=robot).run(args.duration)
        m = tracking_metrics(result)
        print(f"  {controller:8s} {m.rms_error:8.3f} {m.max_error:8.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
