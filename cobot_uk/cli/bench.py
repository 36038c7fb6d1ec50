"""Cost per control step of cobot_uk's pieces, in microseconds, and real-time factors.

    cobot-uk bench [--robot joint_module,panda,ur5] [--controller uk-arc,pid,...]
                   [--steps N] [--first-run] [--no-campaign]

(``python scripts/bench.py ...`` in a clone.)

Prints, per robot: the nominal-model update (Pinocchio), the actuator step (FOC current loop
at 10 kHz + PMSM), the plant step (friction + mj_step), the loop's floor (one mj_step and
Pinocchio's computeAllTerms on the same models); then per controller its step on the Python
path (``compute``) and its compiled law, the full closed loop per step (the path a run takes)
and its ratio to the floor, and the wall time and real-time factor of a 10 s run at 1 kHz
(median of three runs; the first controller's also on the Python path, one run). Then the UK
step (p1 + p2 + p3 + the adaptive law) on the joint task, compiled and in Python, against the
naive law (eq. 22 written literally, a matrix square root and pseudo-inverses every step) with
the ratio; for the arms the task-space UK step on the full pose task (6 rows), compiled, and
its p1 against eq. 22's; and the campaign throughput with 1 and 2 workers (the robot's sine
campaign, 4 plants afresh, plant-runs per minute, overall and once every worker is up).
``--first-run`` adds the main job's first run in a fresh process. Step timings are the median
of repeated batches (time.perf_counter).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from cobot_uk.cli.common import EXIT_STATUS_HELP, description, guarded, positive_int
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


def compiled_step_us(sim, steps: int) -> float | None:
    """The controller's compiled law per call (``None`` where it has none for the task)."""
    from cobot_uk.simulation.compiled import compiled_law
    from cobot_uk.simulation.result import RunResult

    if sim.path()[0] != "compiled":
        return None
    log = RunResult.allocate(sim.controller.name, sim.robot_name, sim.joint_names, sim.dt,
                             steps, sim.controller.diagnostic_sizes(sim.task))  # fmt: skip
    found = compiled_law(sim, log, steps)
    if found is None:
        return None
    law, args, _ = found
    sim.model.update(sim.q0, np.full(sim.model.n, 0.3), 0.1)
    k = iter(range(10**9))
    return per_call_us(lambda: law(next(k) % steps, *args), steps)


def naive_uk_step(ctrl, state, task, t: float) -> np.ndarray:
    """The UK law as the paper writes it, every step: p1 by eq. 22 (a matrix square root and a
    pseudo-inverse), ``Mbar A^T (A A^T)^+ P^-1`` by a pseudo-inverse for p2 and p3 (eqs. 29,
    35), the bound and eq. 36 (the gains of ``ctrl``, which it updates like the law)."""
    from cobot_uk.controllers.udwadia_kalaba import literal_constraint_force

    g = ctrl.gains
    A, b, c = task.evaluate(state, t)
    rho = A @ state.qdot - b
    p1 = literal_constraint_force(state, A, c)
    W = state.M @ A.T @ np.linalg.pinv(A @ A.T) @ np.diag(np.broadcast_to(ctrl.Pinv, len(b)))
    pitilde = np.linalg.norm(state.qdot) ** np.arange(ctrl.n_bound)
    Pi = float(ctrl.iota @ pitilde)
    phi = rho * Pi
    gamma = 1.0 / np.linalg.norm(phi) if np.linalg.norm(phi) > g.epsilon else 1.0 / g.epsilon
    p2 = -g.eta * W @ rho
    p3 = -W @ (gamma * phi * Pi)
    decay = np.exp(-g.eta2 * ctrl.dt)
    ctrl.iota[:] = ctrl.iota * decay + g.eta1 * np.linalg.norm(rho) / g.eta2 * (1 - decay) * pitilde
    return p1 + p2 + p3


def bench_uk(robot: str, steps: int) -> None:
    """The UK step on the joint task: compiled, Python, and the naive law."""
    sim = build_simulation(default_scenario(robot, "sine"), "uk-arc")
    sim.run(0.01)
    ctrl, task = sim.controller, sim.task
    state = sim.model.update(sim.q0, np.full(sim.model.n, 0.3), 0.1)
    t_python = per_call_us(lambda: ctrl.compute(state, 0.1, task), steps)
    t_naive = per_call_us(lambda: naive_uk_step(ctrl, state, task, 0.1), steps)
    t_compiled = compiled_step_us(sim, steps)
    print(f"\n-- {robot}: the UK step (p1 + p2 + p3 + eq. 36) on the joint task --")
    print(f"{'compiled law':44s} {t_compiled:8.2f} us")
    print(f"{'Python path (compute)':44s} {t_python:8.2f} us")
    print(f"{'naive (eq. 22 as written: sqrtm + pinv)':44s} {t_naive:8.2f} us   "
          f"({t_naive / t_compiled:.0f}x the compiled law)")  # fmt: skip


def bench_campaign(robot: str) -> None:
    from cobot_uk.campaigns import CampaignSpec
    from cobot_uk.campaigns.run import measure_throughput

    spec = CampaignSpec(robot=robot)
    rates = measure_throughput(spec)
    print(f"\n-- {robot}: campaign throughput ({', '.join(spec.controllers)}; 10 s runs, "
          "4 plants afresh, build included) --")  # fmt: skip
    for w, r in rates.items():
        print(f"{w} worker(s): {r.overall:7.1f} plant-runs/min overall, {r.steady:7.1f} once "
              "every worker is up")  # fmt: skip
    print(f"2 / 1 workers: {rates[2].overall / rates[1].overall:.2f}x overall, "
          f"{rates[2].steady / rates[1].steady:.2f}x once up")  # fmt: skip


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
        t_law = compiled_step_us(s, steps)
        walls = []
        for _ in range(3):
            t0 = time.perf_counter()
            s.run(10.0)
            walls.append(time.perf_counter() - t0)
        wall = statistics.median(walls)
        rows.append((name, t_ctrl, t_law, s.last_path, wall * 1e6 / 10000, wall))
        if name == controllers[0]:  # the same run on the Python path, for comparison
            s.compiled = False
            t0 = time.perf_counter()
            s.run(10.0)
            wall = time.perf_counter() - t0
            rows.append((name, t_ctrl, None, s.last_path, wall * 1e6 / 10000, wall))
    print(f"\n{'controller':10s} {'Python step':>12s} {'compiled':>9s} {'path':>9s} "
          f"{'loop [us/step]':>15s} {'loop / floor':>13s} {'10 s run [s]':>13s} "
          f"{'real-time x':>12s}")  # fmt: skip
    for name, t_ctrl, t_law, path, loop, wall in rows:
        law = "-" if t_law is None else f"{t_law:.2f}"
        print(f"{name:10s} {t_ctrl:12.2f} {law:>9s} {path:>9s} {loop:15.1f} "
              f"{loop / t_floor:13.1f} {wall:13.3f} {10.0 / wall:12.1f}")  # fmt: skip


def floor_us(sim, steps: int) -> float:
    """The loop's floor per step: one ``mj_step`` and Pinocchio's ``computeAllTerms`` on the
    simulation's own models (what no controller can avoid), timed like the rest."""
    import pinocchio as pin

    from cobot_uk._mujoco import mujoco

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
    models, one controller's 10 s run): ``cobot-uk run --controller uk-arc``, no plots, on
    this very copy of the package."""
    import subprocess
    import tempfile

    import cobot_uk

    here = str(Path(cobot_uk.__file__).resolve().parents[1])  # where this cobot_uk is imported from
    path = os.pathsep.join(p for p in (here, os.environ.get("PYTHONPATH")) if p)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "cobot_uk", "run", "--controller", "uk-arc",
                        "--no-plots", "--no-animation", "--out", str(Path(tmp) / "out")],
                       check=True, capture_output=True, cwd=tmp,
                       env=dict(os.environ, PYTHONPATH=path))  # fmt: skip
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
    b = task.evaluate(state, 0.1)[1].copy()
    t_uk = per_call_us(lambda: ctrl._compute_rows(state, 0.1, task, A, b, c), steps)
    t_p1 = per_call_us(lambda: ctrl.constraint_force(state, A, c), steps)
    t_naive = per_call_us(lambda: literal_constraint_force(state, A, c), steps)
    print(f"\n-- {robot}: task-space UK step on the pose task ({task.m} rows), median of 5 "
          f"batches of {steps} calls --")  # fmt: skip
    print(f"{'nominal model update with the frame':44s} {t_model:8.2f} us")
    print(f"{'constraint rows (A, b, c)':44s} {t_rows:8.2f} us")
    print(f"{'uk-arc step (rows + p1 + p2 + p3 + posture)':44s} {t_step:8.2f} us")
    print(f"{'  of which the UK step, compiled (no rows)':44s} {t_uk:8.2f} us")
    print(f"{'p1, two solves and a damped inverse':44s} {t_p1:8.2f} us")
    print(f"{'p1 as eq. 22 reads (sqrtm + pinv)':44s} {t_naive:8.2f} us   "
          f"({t_naive / t_p1:.1f}x the p1 above)")  # fmt: skip


@guarded
def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=description(__doc__), epilog=EXIT_STATUS_HELP)
    p.add_argument("--robot", default="joint_module", help=f"comma list of {', '.join(ROBOTS)}")
    p.add_argument("--controller", default=",".join(CONTROLLERS))
    p.add_argument("--steps", type=positive_int("--steps"), default=2000)
    p.add_argument("--first-run", action="store_true",
                   help="also time the main job's first run in a fresh process")  # fmt: skip
    p.add_argument("--no-campaign", action="store_true",
                   help="leave out the campaign throughput (the slowest part)")  # fmt: skip
    a = p.parse_args(argv)
    robots = [r for r in a.robot.split(",") if r]
    for robot in robots:  # every name checked before any timing
        if robot not in ROBOTS:
            raise UnknownNameError("robot", robot, list(ROBOTS))
    for name in a.controller.split(","):
        controller_class(name)
    for robot in robots:
        bench_robot(robot, a.controller.split(","), a.steps)
        bench_uk(robot, a.steps)
        if robot != "joint_module":
            bench_task_space(robot, a.steps)
            if not a.no_campaign:
                bench_campaign(robot)
    if a.first_run:
        print(f"\nmain job's first run in a fresh process (uk-arc, 10 s): {first_run_s():.2f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
