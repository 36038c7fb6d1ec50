"""Joint-space reference trajectories."""

from cobot_uk.trajectories.base import Trajectory, TrajectoryPoint
from cobot_uk.trajectories.minimum_jerk import MinimumJerkTrajectory
from cobot_uk.trajectories.recorded import RecordedTrajectory, fit_spline
from cobot_uk.trajectories.sine import SineTrajectory
from cobot_uk.trajectories.step import StepTrajectory

__all__ = [
    "MinimumJerkTrajectory",
    "RecordedTrajectory",
    "SineTrajectory",
    "StepTrajectory",
    "Trajectory",
    "TrajectoryPoint",
    "fit_spline",
]
