"""Rigid-body terms of the controller's nominal model (Pinocchio)."""

from cobot_uk.dynamics.model import NominalModel, RobotState, build_pinocchio, velocity_indices

__all__ = ["NominalModel", "RobotState", "build_pinocchio", "velocity_indices"]
