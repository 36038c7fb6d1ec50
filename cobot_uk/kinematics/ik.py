"""Inverse kinematics of a task-space constraint: where it starts, and the joint motion that
follows it, so that joint-space controllers (PID, CTC, SMC, ...) can run the same task.

Pinocchio's frames and the constraint's own rows do the work (no separate IK library): at each
sample the joint velocity is the least-norm solution of the rows,
``qdot = A^+ (yd' - kappa_ik e) + (I - A^+ A) k_post (q_rest - q)``, with ``A^+ = A^T (A
A^T)^-1`` through the same damped inverse as the controllers (so a singular sample does not
blow up), integrated at the control period; the acceleration is the central difference of the
velocities. The start is found by Newton steps on ``e`` from the robot's home posture with the
same posture in the null space. The result is checked before any run: every sample within the
joint limits, and the task error small (else the path leaves the workspace or the rows
conflict).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cobot_uk import validation as v
from cobot_uk.constraints.base import TaskSpaceConstraint
from cobot_uk.controllers.damping import DampedInverse
from cobot_uk.dynamics.model import KinematicModel
from cobot_uk.errors import InvalidParameterError
from cobot_uk.trajectories.sampled import SampledTrajectory

# largest task error the IK may leave, per unit of the rows: a path it cannot follow closer than
# this is out of reach (1 mm, 0.5 deg)
TOLERANCE = {"m": 1e-3, "rad": np.deg2rad(0.5)}


@dataclass(frozen=True)
class IKResult:
    trajectory: SampledTrajectory  # the joint reference q_d(t), qdot_d, qddot_d
    q0: np.ndarray  # the start on the task [rad]
    max_error: dict[str, float]  # largest task error over the samples, per unit ("m", "rad")
    sigma_min: float  # smallest singular value of A over the samples
    closest_limit: tuple[str, float]  # joint and its smallest distance to a limit [rad]


class InverseKinematics:
    """Inverse kinematics of ``constraint`` on ``kinematics`` (a :class:`KinematicModel`)."""

    def __init__(
        self,
        kinematics: KinematicModel,
        constraint: TaskSpaceConstraint,
        lower: np.ndarray,
        upper: np.ndarray,
        joint_names: tuple[str, ...],
        *,
        q_rest: np.ndarray,
        kappa: float = 200.0,
        posture_gain: float = 5.0,
        singular_ratio: float = 0.01,
    ):
        self.kin = kinematics
        self.constraint = constraint
        self.lower, self.upper = np.asarray(lower, float), np.asarray(upper, float)
        self.joint_names = tuple(joint_names)
        self.q_rest = v.vector("q_rest", q_rest, kinematics.n).copy()
        self.kappa = v.positive("ik kappa", kappa)
        self.posture_gain = v.nonnegative("ik posture gain", posture_gain)
        self._inv = DampedInverse(singular_ratio)
        self._zero = np.zeros(kinematics.n)

    def _rows(self, q: np.ndarray, t: float):
        state = self.kin.update(q, self._zero, t)
        A, e, _, v, _ = self.constraint.task_terms(state, t)
        return A, e, -v  # at qdot = 0, v = -yd': the reference rate

    def _least_norm(self, A, rhs, q, gain: float) -> np.ndarray:
        """``A^+ rhs + (I - A^+ A) gain (q_rest - q)``."""
        S = self._inv.factor(A @ A.T)
        post = gain * (self.q_rest - q)
        return A.T @ S.solve(rhs - A @ post) + post

    def start(self, q_guess: np.ndarray, t: float = 0.0, iterations: int = 200) -> np.ndarray:
        """A posture on the task at ``t`` (Newton steps on ``e`` from ``q_guess``)."""
        q = np.array(q_guess, dtype=float)
        for _ in range(iterations):
            A, e, _ = self._rows(q, t)
            if self._within(e, 1e-3):
                break
            q = q + self._least_norm(A, -e, q, 0.2)  # a Newton step; a fifth of the way to rest
        A, e, _ = self._rows(q, t)
        worst = self._worst(e)
        if worst:
            raise InvalidParameterError(
                f"the task cannot be reached at t = {t:g} s from the home posture: {worst} "
                "(is the path out of the workspace, or do its constraints conflict?)"
            )
        return q

    def follow(self, q0: np.ndarray, duration: float, dt: float) -> IKResult:
        """The joint motion along the task from ``q0`` for ``duration`` s, sampled every ``dt``."""
        steps = round(duration / dt) + 1
        n = self.kin.n
        Q, Qd = np.zeros((steps, n)), np.zeros((steps, n))
        err_max: dict[str, float] = {}
        units = np.array(self.constraint.units, dtype=object)
        sigma = np.inf
        q = np.array(q0, dtype=float)
        for k in range(steps):
            t = k * dt
            A, e, rate = self._rows(q, t)
            qdot = self._least_norm(A, rate - self.kappa * e, q, self.posture_gain)
            sigma = min(sigma, self._inv.sigma_min)
            for u in dict.fromkeys(self.constraint.units):
                err_max[u] = max(err_max.get(u, 0.0), float(np.linalg.norm(e[units == u])))
            Q[k], Qd[k] = q, qdot
            q = q + qdot * dt
        Qdd = np.gradient(Qd, dt, axis=0)
        self._check(Q, err_max, dt)
        margin = np.minimum(Q - self.lower, self.upper - Q).min(axis=0)
        j = int(np.argmin(margin))
        return IKResult(SampledTrajectory(dt, Q, Qd, Qdd), Q[0].copy(), err_max, float(sigma),
                        (self.joint_names[j], float(margin[j])))  # fmt: skip

    def _check(self, Q: np.ndarray, err_max: dict[str, float], dt: float) -> None:
        below, above = self.lower > Q, self.upper < Q
        if below.any() or above.any():
            k, j = np.argwhere(below | above)[0]
            lim = self.lower[j] if below[k, j] else self.upper[j]
            raise InvalidParameterError(
                f"the task crosses a joint limit: {self.joint_names[j]} = {Q[k, j]:.4g} rad at "
                f"t = {k * dt:.3f} s (limit {lim:.4g}); change the path's size, centre or plane"
            )
        for unit, worst in err_max.items():
            if worst > TOLERANCE[unit]:
                shown = f"{worst * 1e3:.3g} mm" if unit == "m" else f"{np.rad2deg(worst):.3g} deg"
                raise InvalidParameterError(
                    f"the task leaves the arm's reach: inverse kinematics cannot follow it closer "
                    f"than {shown} (path out of the workspace, through a singularity, or "
                    "constraints that conflict)"
                )

    def _within(self, e: np.ndarray, scale: float) -> bool:
        return not self._worst(e, scale)

    def _worst(self, e: np.ndarray, scale: float = 1.0) -> str:
        units = np.array(self.constraint.units, dtype=object)
        for u in dict.fromkeys(self.constraint.units):
            norm = float(np.linalg.norm(e[units == u]))
            if norm > TOLERANCE[u] * scale:
                shown = f"{norm * 1e3:.3g} mm" if u == "m" else f"{np.rad2deg(norm):.3g} deg"
                return f"error {shown}"
        return ""
