"""Inverse kinematics of task-space constraints (the joint references of the joint baselines)."""

from cobot_uk.kinematics.ik import IKResult, InverseKinematics

__all__ = ["IKResult", "InverseKinematics"]
