"""Rigid-body terms of the controller's nominal model (Pinocchio)."""

from cobot_uk.dynamics.model import (
    FrameState,
    KinematicModel,
    NominalModel,
    RobotState,
    build_pinocchio,
    velocity_indices,
)

__all__ = [
    "FrameState",
    "KinematicModel",
    "NominalModel",
    "RobotState",
    "build_pinocchio",
    "velocity_indices",
]
