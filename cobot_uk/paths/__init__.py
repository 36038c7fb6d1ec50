"""End-effector references in the world frame: position paths and orientation targets."""

from cobot_uk.paths.base import PeriodicPath, plane_basis, ramped_phase
from cobot_uk.paths.orientation import (
    AxisOscillation,
    FixedOrientation,
    OrientationPoint,
    OrientationTarget,
)
from cobot_uk.paths.recorded import RecordedOrientation, recorded_pose
from cobot_uk.paths.shapes import CirclePath, FigureEightPath, LinePath

__all__ = [
    "AxisOscillation",
    "CirclePath",
    "FigureEightPath",
    "FixedOrientation",
    "LinePath",
    "OrientationPoint",
    "OrientationTarget",
    "PeriodicPath",
    "RecordedOrientation",
    "plane_basis",
    "ramped_phase",
    "recorded_pose",
]
