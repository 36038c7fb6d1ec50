"""Default scenarios per robot and task (what the CLI runs without ``--scenario``)."""

from __future__ import annotations

from dataclasses import replace

from cobot_uk.errors import UnknownNameError
from cobot_uk.scenario.schema import TASK_KINDS, PlantSpec, Scenario, TaskSpec

# The single joint follows the paper: sine of amplitude pi/3 and period 4 s, step of pi/3.
_TASKS = {
    "joint_module": {
        "sine": TaskSpec(kind="sine", amplitude_deg=60.0, period_s=4.0, duration_s=10.0),
        "step": TaskSpec(kind="step", step_deg=60.0, duration_s=5.0),
        "p2p": TaskSpec(kind="p2p", step_deg=60.0, move_s=1.5, duration_s=4.0),
    },
}


def default_scenario(robot: str, task: str) -> Scenario:
    """The built-in scenario of ``robot`` and ``task`` (truth: 0.5 kg payload, Stribeck)."""
    if robot not in _TASKS:
        raise UnknownNameError("robot", robot, list(_TASKS))
    if task not in TASK_KINDS:
        raise UnknownNameError("task", task, list(TASK_KINDS))
    spec = _TASKS[robot][task]
    return Scenario(
        name=f"{robot}_{task}",
        description=f"built-in {task} scenario of {robot}",
        task=replace(spec),
        plant=PlantSpec(payload_kg=0.5),
        robot=replace(Scenario().robot, name=robot),
    )
