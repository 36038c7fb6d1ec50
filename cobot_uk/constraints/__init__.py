"""Servo constraints followed by the Udwadia-Kalaba controller."""

from cobot_uk.constraints.base import Constraint, ConstraintTerms, TaskSpaceConstraint, TaskTerms
from cobot_uk.constraints.joint_trajectory import JointTrajectoryConstraint
from cobot_uk.constraints.orientation import OrientationConstraint
from cobot_uk.constraints.position import PositionConstraint
from cobot_uk.constraints.posture import Posture
from cobot_uk.constraints.stack import Stack
from cobot_uk.constraints.surface import PlaneConstraint, SphereConstraint

__all__ = [
    "Constraint",
    "ConstraintTerms",
    "JointTrajectoryConstraint",
    "OrientationConstraint",
    "PlaneConstraint",
    "PositionConstraint",
    "Posture",
    "SphereConstraint",
    "Stack",
    "TaskSpaceConstraint",
    "TaskTerms",
]
