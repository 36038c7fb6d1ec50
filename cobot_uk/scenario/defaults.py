"""Default scenarios per robot and task (what the CLI runs without ``--scenario``)."""

from __future__ import annotations

from dataclasses import replace

from cobot_uk.errors import UnknownNameError
from cobot_uk.scenario.schema import TASK_KINDS, PlantSpec, Scenario, TaskSpec

# The single joint follows the paper: sine of amplitude pi/3 and period 4 s, step of pi/3.
_PANDA_SINE_AMP = (25.0, 20.0, 25.0, 20.0, 30.0, 25.0, 30.0)
_PANDA_SINE_PERIOD = (5.0, 4.0, 5.0, 4.0, 3.0, 3.0, 3.0)
_PANDA_STEP = (20.0, 15.0, 20.0, 15.0, 25.0, 20.0, 25.0)
_UR5_SINE_AMP = (30.0, 20.0, 25.0, 30.0, 30.0, 40.0)
_UR5_SINE_PERIOD = (5.0, 5.0, 4.0, 4.0, 3.0, 3.0)
_UR5_STEP = (20.0, 15.0, 20.0, 25.0, 25.0, 30.0)

_TASKS = {
    "panda": {
        "sine": TaskSpec(
            kind="sine", amplitude_deg=_PANDA_SINE_AMP, period_s=_PANDA_SINE_PERIOD, duration_s=10.0
        ),
        "step": TaskSpec(kind="step", step_deg=_PANDA_STEP, duration_s=4.0),
        "p2p": TaskSpec(kind="p2p", step_deg=_PANDA_STEP, move_s=2.0, duration_s=4.0),
    },
    "ur5": {
        "sine": TaskSpec(
            kind="sine", amplitude_deg=_UR5_SINE_AMP, period_s=_UR5_SINE_PERIOD, duration_s=10.0
        ),
        "step": TaskSpec(kind="step", step_deg=_UR5_STEP, duration_s=4.0),
        "p2p": TaskSpec(kind="p2p", step_deg=_UR5_STEP, move_s=2.0, duration_s=4.0),
    },
    "joint_module": {
        "sine": TaskSpec(kind="sine", amplitude_deg=60.0, period_s=4.0, duration_s=10.0),
        "step": TaskSpec(kind="step", step_deg=60.0, duration_s=5.0),
        "p2p": TaskSpec(kind="p2p", step_deg=60.0, move_s=1.5, duration_s=4.0),
    },
}


def default_scenario(robot: str, task: str) -> Scenario:
    """The built-in scenario of ``robot`` and ``task``.

    Truth: Stribeck friction and an unknown payload (0.5 kg on the single joint; 1 kg at the
    flange of an arm, whose links also deviate by up to +-10 % in mass and inertia).
    """
    if robot not in _TASKS:
        raise UnknownNameError("robot", robot, list(_TASKS))
    if task not in TASK_KINDS:
        raise UnknownNameError("task", task, list(TASK_KINDS))
    spec = _TASKS[robot][task]
    return Scenario(
        name=f"{robot}_{task}",
        description=f"built-in {task} scenario of {robot}",
        task=replace(spec),
        plant=PlantSpec(payload_kg=0.5)
        if robot == "joint_module"
        else PlantSpec(payload_kg=1.0, mass_spread=0.1, seed=0),
        robot=replace(Scenario().robot, name=robot),
    )
