"""Servo constraints followed by the Udwadia-Kalaba controller."""

from cobot_uk.constraints.base import Constraint, ConstraintTerms
from cobot_uk.constraints.joint_trajectory import JointTrajectoryConstraint

__all__ = ["Constraint", "ConstraintTerms", "JointTrajectoryConstraint"]
