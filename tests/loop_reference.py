"""Logs recorded before the closed loop's fast path existed, and how to record them again.

``python -m tests.loop_reference`` writes ``tests/data/loop_reference.npz``: a short run of every
registered controller on the shipped joint-module, Panda and UR5 sine scenarios (and the Panda
circle task for the task-space controllers), every logged column but those that follow from
another (``qdot_ref``, ``current_ref``), every ``STRIDE``-th step, and the library versions and
machine it was recorded with (numbers reproduce only there).
``tests/test_loop_regression.py`` compares today's runs with it. Record again only when a
change of the numbers is intended, and say so in the commit.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

PATH = Path(__file__).resolve().parent / "data" / "loop_reference.npz"
DURATION = 0.5  # [s]
STRIDE = 10  # keep every 10th step
JOINT_CASES = [(robot, "sine") for robot in ("joint_module", "panda", "ur5")] + [("panda", "step")]
TASK_CASES = [("panda", "circle")]


def cases() -> list[tuple[str, str, str]]:
    """(robot, task, controller) of every recorded run."""
    from cobot_uk.controllers import CONTROLLERS

    out = []
    for robot, task in JOINT_CASES:
        out += [(robot, task, name) for name in CONTROLLERS]
    for robot, task in TASK_CASES:
        out += [(robot, task, name) for name, cls in CONTROLLERS.items() if cls.task_space]
    return out


def columns(result) -> dict[str, np.ndarray]:
    """Every logged array of a run, by name."""
    cols = {name: getattr(result, name) for name in (
        "q_ref", "q", "qdot", "tau_cmd", "tau", "current", "voltage", "friction",
        "voltage_saturated")}  # fmt: skip
    cols.update({f"diag.{k}": v for k, v in result.diagnostics.items()})
    if result.task is not None:
        cols.update({f"task.{k}": v for k, v in result.task.columns().items()})
    return cols


def run_case(robot: str, task: str, controller: str):
    from cobot_uk.scenario import build_simulation
    from cobot_uk.scenario.defaults import default_scenario

    sim = build_simulation(default_scenario(robot, task), controller)
    return sim.run(DURATION)


def platform() -> str:
    """What the numbers depend on besides the code: libraries and machine architecture."""
    import platform as pf

    import mujoco
    import numba
    import pinocchio

    return (f"numpy {np.__version__}, mujoco {mujoco.__version__}, pinocchio "
            f"{pinocchio.__version__}, numba {numba.__version__}, {pf.machine()}")  # fmt: skip


def key(robot: str, task: str, controller: str, column: str) -> str:
    return f"{robot}/{task}/{controller}/{column}"


def record() -> None:
    data = {}
    for case in cases():
        for column, arr in columns(run_case(*case)).items():
            data[key(*case, column)] = np.asarray(arr)[::STRIDE]
    data["_platform"] = np.array(platform())
    PATH.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(PATH, **data)
    print(f"wrote {PATH} ({PATH.stat().st_size / 1e3:.0f} kB, {len(data)} arrays)")


if __name__ == "__main__":
    record()
