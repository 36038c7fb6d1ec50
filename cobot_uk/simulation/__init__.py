"""The plant (MuJoCo), disturbances, the closed-loop runner and its result."""

from cobot_uk.simulation.disturbance import Disturbance
from cobot_uk.simulation.plant import MujocoPlant, build_mujoco
from cobot_uk.simulation.result import RunResult
from cobot_uk.simulation.runner import Simulation

__all__ = ["Disturbance", "MujocoPlant", "RunResult", "Simulation", "build_mujoco"]
