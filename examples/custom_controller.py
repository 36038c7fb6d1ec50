"""A controller of one's own: PD plus gravity compensation, run on the Panda beside uk-arc.

    python examples/custom_controller.py [--duration S]

or through the command line, by import path (this folder on the Python path):

    PYTHONPATH=examples python scripts/run_arm.py --controller custom_controller:PDGravity,uk-arc

The law is ``tau = kp (q_d - q) + kd (qdot_d - qdot) + G + F`` with the nominal gravity ``G``
and friction ``F`` from the state; ``kp`` and ``kd`` [N m/rad, N m s/rad] follow one bandwidth
``omega`` from the nominal inertia the context gives: ``kp = J omega^2``, ``kd = 2 J omega``.
It is one class, with its gains, a search space (so that the tuning rule can tune it) and test
gains; nothing in the library is edited.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

import numpy as np

from cobot_uk.analysis.metrics import tracking_metrics
from cobot_uk.controllers import Controller, Gains
from cobot_uk.controllers.base import Gain, check_gain, joint_reference, per_joint
from cobot_uk.controllers.parameter import Parameter
from cobot_uk.scenario import build_simulation
from cobot_uk.scenario.defaults import default_scenario


@dataclass(frozen=True)
class PDGravityGains(Gains):
    bandwidth: Gain = 20.0  # omega [rad/s], a number or one per joint


class PDGravity(Controller):
    name = "pd-gravity"
    Gains = PDGravityGains
    search_space = (Parameter("bandwidth", 2.0, 200.0),)

    def __init__(self, context, gains=None):
        super().__init__(context, gains)
        check_gain("bandwidth", self.gains.bandwidth)
        w = per_joint("bandwidth", self.gains.bandwidth, self.n, positive=True)
        self.kp = context.inertia * w**2  # [N m/rad]
        self.kd = 2.0 * context.inertia * w  # [N m s/rad]

    def compute(self, state, t, task):
        ref = joint_reference(self, task, t)  # a clear error on a task with no joint reference
        tau = self._tau
        np.subtract(ref.q, state.q, out=tau)
        tau *= self.kp
        tau += self.kd * (ref.qdot - state.qdot)
        tau += state.G  # gravity alone, [N m] (n,)
        tau += state.F  # nominal friction, [N m] (n,)
        return tau


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--duration", type=float, default=10.0, help="simulated seconds")
    args = p.parse_args(argv)
    scenario = default_scenario("panda", "sine")
    print(f"Panda sine, {args.duration:g} s: rms / max joint error [deg]")
    for controller in ("custom_controller:PDGravity", "uk-arc"):
        result = build_simulation(scenario, controller).run(args.duration)
        m = tracking_metrics(result)
        print(f"  {controller:28s} {m.rms_error:8.3f} {m.max_error:8.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
