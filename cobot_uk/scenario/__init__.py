"""Scenario files (TOML) and the builder that turns one into a closed loop."""

from cobot_uk.scenario.build import build_simulation
from cobot_uk.scenario.defaults import default_scenario
from cobot_uk.scenario.schema import (
    NominalSpec,
    PlantSpec,
    RobotSpec,
    Scenario,
    SimulationSpec,
    TaskSpec,
    load_scenario,
    scenario_from_mapping,
)

__all__ = [
    "NominalSpec",
    "PlantSpec",
    "RobotSpec",
    "Scenario",
    "SimulationSpec",
    "TaskSpec",
    "build_simulation",
    "default_scenario",
    "load_scenario",
    "scenario_from_mapping",
]
