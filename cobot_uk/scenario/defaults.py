"""Default scenarios: ``scenarios/<robot>_<task>.toml``, what the CLI runs without --scenario."""

from __future__ import annotations

from pathlib import Path

from cobot_uk.data import scenarios_dir
from cobot_uk.errors import ScenarioError, UnknownNameError
from cobot_uk.scenario.schema import (
    TASK_KINDS,
    Scenario,
    load_scenario,
    scenario_data,
    scenario_from_mapping,
)

SCENARIO_DIR = scenarios_dir()  # the repository's scenarios/ in a clone, else the installed copy's


def _check_shipped() -> None:
    """An installed copy without its package data says so (not 'available: ' and nothing)."""
    if not SCENARIO_DIR.is_dir():
        raise ScenarioError(
            f"the shipped scenarios are missing: no folder {SCENARIO_DIR} (this copy of cobot_uk "
            "was installed without its package data; reinstall it: pip install .)"
        )


def default_path(robot: str, task: str) -> Path:
    """The file of the shipped scenario of ``robot`` and ``task``."""
    from cobot_uk.robots import ROBOTS

    if robot not in ROBOTS:
        raise UnknownNameError("robot", robot, list(ROBOTS))
    if task not in TASK_KINDS:
        raise UnknownNameError("task", task, list(TASK_KINDS))
    path = SCENARIO_DIR / f"{robot}_{task}.toml"
    _check_shipped()
    if not path.exists():
        available = sorted(p.stem.split("_")[-1] for p in SCENARIO_DIR.glob(f"{robot}_*.toml"))
        raise UnknownNameError(f"task for robot {robot!r}", task, available)
    return path


def default_scenario(robot: str, task: str) -> Scenario:
    """The shipped scenario of ``robot`` and ``task`` (``scenarios/<robot>_<task>.toml``)."""
    return load_scenario(default_path(robot, task))


def urdf_path(task: str) -> Path:
    """The file of the task a user's arm runs from the command line."""
    if task not in TASK_KINDS:
        raise UnknownNameError("task", task, list(TASK_KINDS))
    path = SCENARIO_DIR / "urdf" / f"{task}.toml"
    _check_shipped()
    if not path.exists():
        available = sorted(p.stem for p in (SCENARIO_DIR / "urdf").glob("*.toml"))
        raise UnknownNameError("task for a URDF robot", task, available)
    return path


def urdf_data(task: str) -> dict:
    """The raw mapping of :func:`urdf_scenario`'s file, with an empty ``[robot]`` table."""
    data = scenario_data(urdf_path(task), required=("task",))
    data.setdefault("robot", {})  # the caller sets it
    return data


def urdf_scenario(task: str) -> Scenario:
    """The task a user's arm runs from the command line (``scenarios/urdf/<task>.toml``; its
    robot is set by the caller)."""
    return scenario_from_mapping(urdf_data(task), where=str(urdf_path(task)))
