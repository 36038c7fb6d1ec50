"""End-effector orientation references: ``R_d(t)`` with its angular velocity and acceleration,
all in world axes (``dR_d/dt = [omega_d]x R_d``)."""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from cobot_uk import validation as v
from cobot_uk.errors import InvalidParameterError
from cobot_uk.paths.base import ramped_phase


class OrientationPoint(NamedTuple):
    R: np.ndarray  # (3, 3) frame to world
    omega: np.ndarray  # (3,) [rad/s], world axes
    omegadot: np.ndarray  # (3,) [rad/s^2], world axes


def rotation(R, what: str = "rotation") -> np.ndarray:
    """``R`` checked to be a rotation matrix (orthonormal, det +1, to 1e-6)."""
    R = np.array(R, dtype=float)
    if R.shape != (3, 3) or not np.all(np.isfinite(R)):
        raise InvalidParameterError(f"{what} must be a finite 3x3 matrix, got shape {R.shape}")
    if np.abs(R.T @ R - np.eye(3)).max() > 1e-6 or abs(np.linalg.det(R) - 1.0) > 1e-6:
        raise InvalidParameterError(f"{what} is not a rotation matrix (R^T R != I or det != 1)")
    return R


class OrientationTarget(ABC):
    @abstractmethod
    def evaluate(self, t: float) -> OrientationPoint:
        """The reference at ``t`` [s] (fresh or cached arrays; callers must not write them)."""


class FixedOrientation(OrientationTarget):
    """Hold ``R`` (a copy is kept: a rotation read from a state buffer stays put)."""

    def __init__(self, R):
        self._point = OrientationPoint(rotation(R).copy(), np.zeros(3), np.zeros(3))

    def evaluate(self, t: float) -> OrientationPoint:
        return self._point


class AxisOscillation(OrientationTarget):
    """``R_d = exp([a]x theta) R0`` with ``theta = amplitude sin(phi(t))`` about the world axis
    ``a``; ``phi`` ramps up from rest like the paths' phase."""

    def __init__(
        self, R0, axis, amplitude_rad: float, period_s: float, ramp_s: float | None = None
    ):
        self.R0 = rotation(R0, "R0").copy()
        a = v.vector("axis", axis, 3)
        norm = float(np.linalg.norm(a))
        if norm < 1e-9:
            raise InvalidParameterError("axis must not be zero")
        self.axis = a / norm
        self.amplitude = v.real("amplitude_rad", amplitude_rad)
        self.period_s = v.positive("period_s", period_s)
        self.ramp_s = self.period_s / 2.0 if ramp_s is None else v.nonnegative("ramp_s", ramp_s)
        self.omega = 2.0 * math.pi / self.period_s

    def evaluate(self, t: float) -> OrientationPoint:
        ph = ramped_phase(t, self.omega, self.ramp_s)
        s, c = math.sin(ph.phi), math.cos(ph.phi)
        theta = self.amplitude * s
        dtheta = self.amplitude * c * ph.rate
        ddtheta = self.amplitude * (c * ph.accel - s * ph.rate**2)
        R = pin.exp3(self.axis * theta) @ self.R0
        return OrientationPoint(R, self.axis * dtheta, self.axis * ddtheta)
