"""An end-effector path recorded in a file: positions, and orientations as unit quaternions.

The position is a :class:`~cobot_uk.trajectories.recorded.RecordedTrajectory` of the three
coordinates (a path is a Trajectory of three coordinates). The orientation fits the same spline
to the quaternion's four components (signs made continuous) and normalises it: with
``u = p / |p|``, ``R_d = R(u)``, and in world axes ``omega_d = 2 vec(u' u*)`` and
``omegadot_d = 2 vec(u'' u*)`` (the term ``2 vec(u' u'*)`` is zero), continuous because ``p``,
``p'`` and ``p''`` are.
"""

from __future__ import annotations

import numpy as np

from cobot_uk.errors import InvalidParameterError
from cobot_uk.paths.orientation import OrientationPoint, OrientationTarget
from cobot_uk.trajectories.recorded import RecordedTrajectory, fit_spline
from cobot_uk.trajectories.samples import Samples


def quaternion_matrix(u: np.ndarray) -> np.ndarray:
    """The rotation (3, 3) of the unit quaternion ``u = (w, x, y, z)``."""
    w, x, y, z = u
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def _twice_vec_times_conj(a: np.ndarray, u: np.ndarray) -> np.ndarray:
    """``2 vec(a u*)`` for quaternions (w, x, y, z)."""
    return 2.0 * (u[0] * a[1:] - a[0] * u[1:] - np.cross(a[1:], u[1:]))


class RecordedOrientation(OrientationTarget):
    """``R_d(t)`` from a spline of the quaternion's components (a 4-coordinate Trajectory)."""

    def __init__(self, components: RecordedTrajectory):
        if components.n != 4:
            raise InvalidParameterError(f"a quaternion has 4 components, got {components.n}")
        self.components = components

    def evaluate(self, t: float) -> OrientationPoint:
        p, dp, ddp = self.components.evaluate(t)
        r = float(np.linalg.norm(p))
        u = p / r
        dr = float(u @ dp)
        du = (dp - u * dr) / r
        ddr = float(du @ dp + u @ ddp)
        ddu = (ddp - 2.0 * du * dr - u * ddr) / r
        return OrientationPoint(
            quaternion_matrix(u), _twice_vec_times_conj(du, u), _twice_vec_times_conj(ddu, u)
        )


def recorded_pose(
    samples: Samples, *, cutoff_hz: float, resample_hz: float = 0.0, time_scale: float = 1.0
) -> tuple[RecordedTrajectory, RecordedOrientation | None]:
    """The fitted position path and, where the samples hold quaternions, the orientation."""
    fit = fit_spline(samples.time, samples.values, cutoff_hz=cutoff_hz, resample_hz=resample_hz)
    position = RecordedTrajectory(fit._replace(coef=fit.coef[:, :, :3]), time_scale)
    if samples.values.shape[1] == 3:
        return position, None
    quat = RecordedTrajectory(fit._replace(coef=fit.coef[:, :, 3:]), time_scale)
    return position, RecordedOrientation(quat)
