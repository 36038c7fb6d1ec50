#!/usr/bin/env python
"""Cost per control step of cobot_uk's pieces, in microseconds, and real-time factors.

    python scripts/bench.py [--robot joint_module] [--controller uk-arc,pid,...] [--steps N]

Prints, per robot: the nominal-model update (Pinocchio), each controller's step, the actuator
step (FOC current loop at 10 kHz + PMSM), the plant step (friction + mj_step), the loop's floor
(one mj_step and Pinocchio's computeAllTerms on the same models), the full closed loop per step
and its ratio to the floor, and the wall time and real-time factor of a 10 s run at 1 kHz
(median of three runs); ``--first-run`` adds the main job's first run in a fresh process.
Step timings are the median of repeated batches (time.perf_counter).

For the arms it then times the task-space UK step on the full pose task (``pose``: 6 rows)
against the same step with p1 written as eq. 22 reads, a matrix square root and a
pseudo-inverse every step (``literal_constraint_force``), in the same run, with the ratio.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cobot_uk.cli.common import EXIT_STATUS_HELP, guarded, positive_int
from cobot_uk.controllers import CONTROLLERS, controller_class
from cobot_uk.errors import UnknownNameError
from cobot_uk.robots import ROBOTS
from cobot_uk.scenario import build_simulation
from cobot_uk.scenario.defaults import default_scenario


def per_call_us(fn, steps: int, repeats: int = 5) -> float:
    fn()
    batches = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(steps):
            fn()
        batches.append((time.perf_counter() - t0) / steps * 1e6)
    return statistics.median(batches)


def bench_robot(robot: str, controllers: list[str], steps: int) -> None:
    scenario = default_scenario(robot, "sine")
    sim = build_simulation(scenario, "uk-arc")
    sim.run(0.01)  # compile numba kernels, warm caches
    plant, model, act = sim.plant, sim.model, sim.actuator
    q = plant.q.copy()
    qd = np.full(sim.model.n, 0.3)
    state = model.update(q, qd, 0.1)
    print(f"\n== {robot} (n = {model.n}), median of 5 batches of {steps} calls ==")
    t_model = per_call_us(lambda: model.update(q, qd, 0.1), steps)
    print(f"{'nominal model update (Pinocchio)':44s} {t_model:8.2f} us")
    tau = np.full(model.n, 5.0)
    t_act = per_call_us(lambda: act.step(tau, qd), steps)
    print(f"{'actuator step (FOC 10 kHz + PMSM)':44s} {t_act:8.2f} us")
    t_plant = per_call_us(lambda: plant.step(np.zeros(model.n)), steps)
    plant.reset(sim.q0)
    print(f"{'plant step (friction + mj_step)':44s} {t_plant:8.2f} us")
    t_floor = floor_us(sim, steps)
    print(f"{'floor: mj_step + Pinocchio computeAllTerms':44s} {t_floor:8.2f} us")
    rows = []
    for name in controllers:
        s = build_simulation(scenario, name)
        s.run(0.01)
        ctrl = s.controller
        state = s.model.update(q, qd, 0.1)
        t_ctrl = per_call_us(lambda c=ctrl, st=state, tk=s.task: c.compute(st, 0.1, tk), steps)
        walls = []
        for _ in range(3):
            t0 = time.perf_counter()
            s.run(10.0)
            walls.append(time.perf_counter() - t0)
        wall = statistics.median(walls)
        rows.append((name, t_ctrl, wall * 1e6 / 10000, wall))
    base = next((r[1] for r in rows if r[0] == "pid"), rows[0][1])
    print(f"\n{'controller':10s} {'step [us]':>10s} {'vs pid':>8s} {'loop [us/step]':>15s} "
          f"{'loop / floor':>13s} {'10 s run [s]':>13s} {'real-time x':>12s}")  # fmt: skip
    for name, t_ctrl, loop, wall in rows:
        print(f"{name:10s} {t_ctrl:10.2f} {t_ctrl / base:8.2f} {loop:15.1f} "
              f"{loop / t_floor:13.1f} {wall:13.3f} {10.0 / wall:12.1f}")  # fmt: skip


def floor_us(sim, steps: int) -> float:
    """The loop's floor per step: one ``mj_step`` and Pinocchio's ``computeAllTerms`` on the
    simulation's own models (what no controller can avoid), timed like the rest."""
    import mujoco
    import pinocchio as pin

    m, d = sim.plant.model, sim.plant.data
    pm, pd = sim.model.pin_model, sim.model.pin_data
    q, v = pin.neutral(pm), np.full(pm.nv, 0.1)

    def step():
        mujoco.mj_step(m, d)
        pin.computeAllTerms(pm, pd, q, v)

    t = per_call_us(step, steps)
    sim.plant.reset(sim.q0)
    return t


def first_run_s() -> float:
    """Wall time of the main job's first run in a fresh process (imports, cached kernels,
    models, one controller's 10 s run): ``run_arm.py --controller uk-arc``, no plots."""
    import subprocess
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        subprocess.run([sys.executable, str(Path(__file__).with_name("run_arm.py")),
                        "--controller", "uk-arc", "--no-plots", "--no-animation", "--out",
                        str(Path(tmp) / "out")], check=True, capture_output=True)  # fmt: skip
        return time.perf_counter() - t0


def bench_task_space(robot: str, steps: int) -> None:
    from cobot_uk.controllers.udwadia_kalaba import literal_constraint_force

    scenario = default_scenario(robot, "pose")
    sim = build_simulation(scenario, "uk-arc")
    sim.run(0.01)
    model, ctrl, task = sim.model, sim.controller, sim.task
    q, qd = sim.q0.copy(), np.full(model.n, 0.3)
    state = model.update(q, qd, 0.1)
    A, _, c = task.evaluate(state, 0.1)
    A, c = A.copy(), c.copy()
    t_model = per_call_us(lambda: model.update(q, qd, 0.1), steps)
    t_rows = per_call_us(lambda: task.evaluate(state, 0.1), steps)
    t_step = per_call_us(lambda: ctrl.compute(state, 0.1, task), steps)
    t_p1 = per_call_us(lambda: ctrl.constraint_force(state, A, c), steps)
    t_naive = per_call_us(lambda: literal_constraint_force(state, A, c), steps)
    print(f"\n-- {robot}: task-space UK step on the pose task ({task.m} rows), median of 5 "
          f"batches of {steps} calls --")  # fmt: skip
    print(f"{'nominal model update with the frame':44s} {t_model:8.2f} us")
    print(f"{'constraint rows (A, b, c)':44s} {t_rows:8.2f} us")
    print(f"{'uk-arc step (rows + p1 + p2 + p3 + posture)':44s} {t_step:8.2f} us")
    print(f"{'p1, two solves and a damped inverse':44s} {t_p1:8.2f} us")
    print(f"{'p1 as eq. 22 reads (sqrtm + pinv)':44s} {t_naive:8.2f} us   "
          f"({t_naive / t_p1:.1f}x the p1 above)")  # fmt: skip


@guarded
def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0], epilog=EXIT_STATUS_HELP)
    p.add_argument("--robot", default="joint_module", help=f"comma list of {', '.join(ROBOTS)}")
    p.add_argument("--controller", default=",".join(CONTROLLERS))
    p.add_argument("--steps", type=positive_int("--steps"), default=2000)
    p.add_argument("--first-run", action="store_true",
                   help="also time the main job's first run in a fresh process")  # fmt: skip
    a = p.parse_args(argv)
    robots = [r for r in a.robot.split(",") if r]
    for robot in robots:  # every name checked before any timing
        if robot not in ROBOTS:
            raise UnknownNameError("robot", robot, list(ROBOTS))
    for name in a.controller.split(","):
        controller_class(name)
    for robot in robots:
        bench_robot(robot, a.controller.split(","), a.steps)
        if robot != "joint_module":
            bench_task_space(robot, a.steps)
    if a.first_run:
        print(f"\nmain job's first run in a fresh process (uk-arc, 10 s): {first_run_s():.2f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
