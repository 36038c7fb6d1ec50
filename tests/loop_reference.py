"""Logs recorded before the closed loop's fast path existed, and how to record them again.

``python -m tests.loop_reference`` writes ``tests/data/loop_reference.npz``: a short run of every
registered controller on the shipped joint-module, Panda and UR5 sine scenarios (and the Panda
circle task for the task-space controllers), every logged column but those that follow from
another (``qdot_ref``, ``current_ref``), every ``STRIDE``-th step, and the library versions and
machine it was recorded with (numbers reproduce only there).
With each column it keeps its rounding spread (:func:`spread`).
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


def run_case(robot: str, task: str, controller: str, compiled: bool = True, nudge: bool = False):
    """The recorded run; ``compiled = False`` on the Python path, ``nudge`` with the start
    moved by one unit in the last place (what rounding alone changes)."""
    from cobot_uk.scenario import build_simulation
    from cobot_uk.scenario.defaults import default_scenario

    sim = build_simulation(default_scenario(robot, task), controller)
    sim.compiled = compiled
    if nudge:
        sim.q0 = np.nextafter(sim.q0, np.inf)
    return sim.run(DURATION)


def cpu() -> str:
    """The processor's model name (the BLAS kernels, and so the last bits, depend on it)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    import platform as pf

    return pf.processor() or "unknown processor"


def platform() -> str:
    """What the numbers depend on besides the code: libraries, architecture and processor."""
    import platform as pf

    import mujoco
    import numba
    import pinocchio

    return (f"numpy {np.__version__}, mujoco {mujoco.__version__}, pinocchio "
            f"{pinocchio.__version__}, numba {numba.__version__}, {pf.machine()}, "
            f"{cpu()}")  # fmt: skip


def key(robot: str, task: str, controller: str, column: str) -> str:
    return f"{robot}/{task}/{controller}/{column}"


def spread(case) -> dict[str, float]:
    """How far each column moves when the start moves by one unit in the last place: the
    size of a rounding difference after the closed loop has carried it (most runs: 1e-15; a
    saturated, switching run: far more)."""
    a, b = columns(run_case(*case, compiled=False)), columns(run_case(*case, compiled=False,
                                                                       nudge=True))  # fmt: skip
    out = {}
    for column, x in a.items():
        y = b[column]
        if x.dtype == bool:  # the share of flags that flip
            out[column] = float(np.mean(x != y)) if x.size else 0.0
        else:
            out[column] = float(np.abs(x - y).max()) if x.size else 0.0
    return out


def record(spread_only: bool = False) -> None:
    """Write the reference (``spread_only``: add the rounding spreads to the one there)."""
    data = dict(np.load(PATH)) if spread_only else {}
    for case in cases():
        if not spread_only:
            for column, arr in columns(run_case(*case, compiled=False)).items():
                data[key(*case, column)] = np.asarray(arr)[::STRIDE]
        for column, value in spread(case).items():
            data["spread/" + key(*case, column)] = np.array(value)
    if not spread_only:
        data["_platform"] = np.array(platform())
    PATH.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(PATH, **data)
    print(f"wrote {PATH} ({PATH.stat().st_size / 1e3:.0f} kB, {len(data)} arrays)")


if __name__ == "__main__":
    import sys

    record(spread_only="--spread-only" in sys.argv)
