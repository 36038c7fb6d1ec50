"""End-effector paths in the world frame: a position ``p_d(t)`` [m] with two derivatives.

A path is a :class:`~cobot_uk.trajectories.Trajectory` of three coordinates (``evaluate(t)``
returns ``TrajectoryPoint(q=p_d, qdot=pdot_d, qddot=pddot_d)``), so it samples and caches like
the joint references. Periodic shapes run on a phase ``phi(t)`` that starts at rest: its rate
ramps from 0 to ``2 pi / period`` over ``ramp_s`` seconds with a minimum-jerk profile, so the
reference starts with zero velocity and acceleration and the arm can start at rest on it.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from cobot_uk import validation as v
from cobot_uk.errors import InvalidParameterError
from cobot_uk.trajectories.base import Trajectory

PLANES = {"xy": (0.0, 0.0, 1.0), "yz": (1.0, 0.0, 0.0), "xz": (0.0, 1.0, 0.0)}


class Phase(NamedTuple):
    phi: float  # [rad]
    rate: float  # [rad/s]
    accel: float  # [rad/s^2]


def ramped_phase(t: float, omega: float, ramp_s: float) -> Phase:
    """``phi(t)`` whose rate rises from 0 to ``omega`` over ``ramp_s`` (minimum jerk), then holds.

    ``phi' = omega s(tau)``, ``s = 10 tau^3 - 15 tau^4 + 6 tau^5``, ``tau = t / ramp_s``, so
    ``phi = omega ramp_s (2.5 tau^4 - 3 tau^5 + tau^6)`` during the ramp and
    ``omega (t - ramp_s / 2)`` after it; ``phi(0) = phi'(0) = phi''(0) = 0``.
    """
    if t <= 0.0:
        return Phase(0.0, 0.0, 0.0)
    if ramp_s <= 0.0 or t >= ramp_s:
        return Phase(omega * (t - 0.5 * max(ramp_s, 0.0)), omega, 0.0)
    tau = t / ramp_s
    phi = omega * ramp_s * tau**4 * (2.5 - 3.0 * tau + tau**2)
    rate = omega * tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)
    accel = omega * 30.0 * tau**2 * (1.0 - tau) ** 2 / ramp_s
    return Phase(phi, rate, accel)


def plane_basis(plane) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(u, w, normal)``: an orthonormal in-plane pair and the unit normal of ``plane``.

    ``plane`` is ``"xy"``, ``"yz"``, ``"xz"`` or a normal vector (3,). ``u`` is the world x axis
    projected on the plane (the y axis if x is normal to it), ``w = normal x u``.
    """
    if isinstance(plane, str):
        if plane not in PLANES:
            raise InvalidParameterError(
                f"plane must be one of {', '.join(PLANES)} or a normal vector, got {plane!r}"
            )
        plane = PLANES[plane]
    normal = v.vector("plane normal", plane, 3)
    norm = float(np.linalg.norm(normal))
    if norm < 1e-9:
        raise InvalidParameterError(f"plane normal must not be zero, got {list(normal)}")
    normal = normal / norm
    ref = np.array([1.0, 0.0, 0.0]) if abs(normal[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = ref - (ref @ normal) * normal
    u /= np.linalg.norm(u)
    return u, np.cross(normal, u), normal


class PeriodicPath(Trajectory):
    """A closed or back-and-forth shape in a plane, run once per ``period_s`` after the ramp.

    Subclasses give the shape ``f(phi)`` and its first two derivatives in the plane's
    coordinates ``(u, w)``.
    """

    def __init__(self, centre, plane, period_s: float, ramp_s: float | None = None):
        super().__init__(3)
        self.centre = v.vector("path centre", centre, 3)
        self.u, self.w, self.normal = plane_basis(plane)
        self.period_s = v.positive("period_s", period_s)
        self.ramp_s = self.period_s / 2.0 if ramp_s is None else v.nonnegative("ramp_s", ramp_s)
        self.omega = 2.0 * math.pi / self.period_s

    def shape(self, phi: float) -> tuple[tuple[float, float], ...]:
        """``((a, b), (da, db), (dda, ddb))``: in-plane coordinates and their phase derivatives."""
        raise NotImplementedError

    def _fill(self, t, q, qd, qdd):
        phase = ramped_phase(t, self.omega, self.ramp_s)
        (a, b), (da, db), (dda, ddb) = self.shape(phase.phi)
        r1, r2 = phase.rate, phase.accel
        q[:] = self.centre + a * self.u + b * self.w
        qd[:] = (da * self.u + db * self.w) * r1
        qdd[:] = (dda * self.u + ddb * self.w) * r1 * r1 + (da * self.u + db * self.w) * r2

    def length(self) -> float:
        """Length of one period of the shape [m] (numerically, 2000 chords)."""
        phis = np.linspace(0.0, 2.0 * math.pi, 2001)
        pts = np.array([self.shape(float(p))[0] for p in phis])
        return float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))
