"""``task_space.py``: every end-effector task against every kind of controller, as one table.

Runs the shipped end-effector scenarios (the Panda's five tasks, the UR5's circle and plane:
an unknown 1 kg payload, seeded link deviations, Stribeck friction, library default gains) with
the UK law, its variant, the operational-space baseline and the joint-space baselines (through
the task's inverse kinematics), then the self-motion study (20 s of the Panda circle with and
without the null-space posture), and writes both tables as markdown (``--out``).
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from cobot_uk.cli.common import EXIT_STATUS_HELP, description, guarded, positive_int
from cobot_uk.outputs import check_file_target, write_text_atomic

CASES = (("panda", "circle"), ("panda", "line"), ("panda", "eight"), ("panda", "plane"),
         ("panda", "pose"), ("ur5", "circle"), ("ur5", "plane"))  # fmt: skip
CONTROLLERS = ("uk-arc", "uk-p1p2", "uk-arc-bl", "osc", "ctc", "pid", "smc", "asmc")


def _cell(m) -> str:
    if not m.completed:
        return "diverged"
    rot = m.extra.get("orientation_max_deg")
    rot = f", {rot:.2f} deg" if rot is not None else ""
    return f"{m.rms_error:.2f} / {m.max_error:.2f}{rot} ({m.current_tv_A_per_s:.3g})"


@guarded
def main(argv: list[str] | None = None) -> int:
    from cobot_uk.experiments.campaign import default_workers

    p = argparse.ArgumentParser(description=description(__doc__),
                                epilog=EXIT_STATUS_HELP)  # fmt: skip
    p.add_argument("--out", type=Path, default=Path("docs/task_space_results.md"))
    p.add_argument("--workers", type=positive_int("--workers"), default=default_workers())
    a = p.parse_args(argv)
    check_file_target(a.out)
    from cobot_uk.analysis.metrics import joint_limit_margin, tracking_metrics
    from cobot_uk.experiments.campaign import Job, run_campaign
    from cobot_uk.robots import load_robot
    from cobot_uk.scenario.defaults import default_scenario

    t0 = time.perf_counter()
    scenarios = {case: default_scenario(*case) for case in CASES}
    jobs = [Job(sc, c) for sc in scenarios.values() for c in CONTROLLERS]
    done = run_campaign(jobs, workers=a.workers)
    table = {}
    margins = {}
    for jr in done:
        case = (jr.job.scenario.robot.name, jr.job.scenario.task.kind)
        table[(case, jr.job.controller)] = tracking_metrics(jr.result)
        robot = load_robot(case[0])
        margins[(case, jr.job.controller)] = joint_limit_margin(jr.result, robot.lower,
                                                                 robot.upper)  # fmt: skip
    lines = [
        "# End-effector tasks: every controller, the same actuator and limits",
        "",
        "Made by `python scripts/task_space.py` (library default gains, an unknown 1 kg "
        "payload, link masses and inertias off by up to 10 % (seed 0), Stribeck friction, "
        "encoder-measured state; 10 s each). Each cell: rms / max position error [mm] "
        "(orientation: max error [deg]) and, in brackets, the current's total variation "
        "[A/s]. `uk-p1p2` is uk-arc without p3 at the same gains (the ablation). `uk-*` and "
        "`osc` follow the task's rows; `ctc`, `pid`, `smc`, `asmc` the "
        "joint reference the task's inverse kinematics gives; every run is measured on the "
        "same rows, on the true state.",
        "",
        "| robot / task | " + " | ".join(CONTROLLERS) + " |",
        "|---" * (len(CONTROLLERS) + 1) + "|",
    ]
    for case in CASES:
        cells = [_cell(table[(case, c)]) for c in CONTROLLERS]
        lines.append(f"| {case[0]} / {case[1]} | " + " | ".join(cells) + " |")
    sigma = {case: min(table[(case, c)].extra.get("sigma_min", np.inf)
                       for c in ("uk-arc", "osc")) for case in CASES}  # fmt: skip
    lines += [
        "",
        "Smallest singular value of A Mbar^-1/2 over the uk-arc and osc runs, and the "
        "closest any controller came to a joint limit [deg]:",
        "",
        "| robot / task | sigma_min | closest joint limit |",
        "|---|---|---|",
    ]
    for case in CASES:
        joint, deg = min((margins[(case, c)] for c in CONTROLLERS), key=lambda x: x[1])
        lines.append(f"| {case[0]} / {case[1]} | {sigma[case]:.3g} | {deg:.1f} ({joint}) |")
    lines += ["", drift_study(a.workers)]
    write_text_atomic(a.out, "\n".join(lines) + "\n")
    print("\n".join(lines))
    print(f"\nwrote {a.out} in {time.perf_counter() - t0:.0f} s")
    return 0


def drift_study(workers: int | None) -> str:
    """20 s of the Panda circle (3 rows, 4 free joints) with and without the posture."""
    from cobot_uk.analysis.metrics import tracking_metrics
    from cobot_uk.experiments.campaign import Job, run_campaign
    from cobot_uk.scenario.defaults import default_scenario

    base = default_scenario("panda", "circle")
    jobs = []
    for posture in (False, True):
        sc = replace(base, task=replace(base.task, duration_s=20.0, posture=posture))
        jobs += [Job(sc, c, label=f"{c}, posture {'on' if posture else 'off'}")
                 for c in ("uk-arc", "osc")]  # fmt: skip
    lines = [
        "## Self-motion on the redundant Panda (20 s of the circle)",
        "",
        "The UK force is the least Mbar^-1-norm force that satisfies the rows: it leaves the "
        "arm's self-motion free. `loop-to-loop drift`: the largest change of the posture "
        "between two passes of the same point of the path, 4 s apart [deg, joint-space norm].",
        "",
        "| run | position rms [mm] | largest distance from the start posture [deg] | "
        "loop-to-loop drift, largest / last loop [deg] |",
        "|---|---|---|---|",
    ]
    for jr in run_campaign(jobs, workers=workers):
        r = jr.result
        far = np.rad2deg(np.linalg.norm(r.q - r.q[0], axis=1)).max()
        loop = np.rad2deg(np.linalg.norm(r.q[4000:] - r.q[:-4000], axis=1))
        m = tracking_metrics(r)
        lines.append(f"| {jr.job.name} | {m.rms_error:.2f} | {far:.1f} | {loop.max():.1f} / "
                     f"{loop[-4000:].max():.1f} |")  # fmt: skip
    return "\n".join(lines)


if __name__ == "__main__":
    raise SystemExit(main())
