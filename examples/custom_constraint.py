"""A constraint of one's own: the end effector's height follows a sine, the rest is free.

    python examples/custom_constraint.py [--duration S]

or through a scenario file that names the factory by import path (this folder on the Python
path):

    PYTHONPATH=examples python scripts/run_arm.py --scenario examples/height.toml

One row, ``z(t) = z0 + a sin(2 pi t / T)`` for the flange's height, written as a
``TaskSpaceConstraint`` that returns its error coordinates; ``b`` and ``c`` of the servo
constraint ``A qdot = b``, ``A qddot = c`` follow from them. The six freedoms the row leaves
are held near home by a posture in the null space. The uk-* controllers follow the row itself,
``osc`` its error coordinates; the joint-space baselines have no joint reference to follow.
From the command line, ``tracking.png`` plots the row's error [mm] of each controller.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from cobot_uk.analysis.metrics import tracking_metrics
from cobot_uk.constraints import Posture, Stack, TaskSpaceConstraint, TaskTerms
from cobot_uk.dynamics.model import KinematicModel
from cobot_uk.scenario import build_simulation, scenario_from_mapping


class HeightSine(TaskSpaceConstraint):
    """The height of ``frame`` [m] on ``z0 + amplitude sin(2 pi t / period)`` (one row)."""

    def __init__(self, frame, n, z0, amplitude=0.05, period=4.0, kappa=20.0):
        super().__init__(1, n, kappa, units=("m",), frames=(frame,))
        self.frame, self.z0, self.amplitude = frame, float(z0), float(amplitude)
        self.w = 2.0 * math.pi / float(period)
        self._e = np.zeros(1)
        self._v = np.zeros(1)
        self._a = np.zeros(1)

    def reference(self, t):
        s, c = math.sin(self.w * t), math.cos(self.w * t)
        a, w = self.amplitude, self.w
        return self.z0 + a * s, a * w * c, -a * w * w * s  # z, zdot, zddot

    def task_terms(self, state, t):
        f = state.frame(self.frame)
        z, zdot, zddot = self.reference(t)
        A = f.J[2:3]  # the height row of the frame's Jacobian (1, n)
        self._e[0] = f.p[2] - z  # error [m]
        self._v[0] = A[0] @ state.qdot - zdot  # its rate [m/s]
        self._a[0] = zddot - f.Jdot_qdot[2]  # reference acceleration minus Adot qdot
        return TaskTerms(A, self._e, self._v, self._v, self._a)


def height(robot, amplitude_m=0.05, period_s=4.0, kappa=20.0):
    """The factory a scenario names (``task.constraint = "custom_constraint:height"``): the
    row about the flange's height at home, with a posture for the other freedoms."""
    kin = KinematicModel(robot.urdf, robot.joint_names, (robot.ee_frame,))
    z0 = kin.update(robot.home, np.zeros(robot.n), 0.0).frame(robot.ee_frame).p[2]
    row = HeightSine(robot.ee_frame, robot.n, z0, amplitude_m, period_s, kappa)
    return Stack(row, posture=Posture(robot.home))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--duration", type=float, default=8.0, help="simulated seconds")
    args = p.parse_args(argv)
    scenario = scenario_from_mapping({"robot": {"name": "panda"}, "plant": {"payload_kg": 1.0}})
    print(f"Panda, flange height on a 5 cm sine, {args.duration:g} s: height error [mm]")
    for controller in ("uk-arc", "osc"):
        result = build_simulation(scenario, controller, task=height).run(args.duration)
        m = tracking_metrics(result)  # measured on the row, on the true state
        print(f"  {controller:8s} rms {m.rms_error:7.3f}  max {m.max_error:7.3f}  "
              f"residual rms {m.extra['residual_rms']:.2e}")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
