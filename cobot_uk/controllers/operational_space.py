"""Operational-space control (O. Khatib, IEEE J. Robotics and Automation 3(1), 1987).

On the task's error coordinates (:class:`~cobot_uk.constraints.base.TaskTerms`):
``tau = A^T Lambda (a_ref - kd v - kp e) + Cbar qdot + Gbar + Fbar + N^T tau_posture``,
``Lambda = (A Mbar^-1 A^T)^-1``, so that the nominal model's rows accelerate as
``A qddot = a_ref - kd v - kp e`` (for a position row ``pddot = pddot_d - kd (pdot - pdot_d) -
kp (p - p_d)``). It shares the UK controller's orientation error, its singularity rule
(``singular_ratio``, :mod:`~cobot_uk.controllers.damping`) and its null-space posture, so the
two differ only in the law. On a joint task (``A = I``) it is computed-torque control.
Gains rule: a double pole at ``-omega``, ``kp = omega^2``, ``kd = 2 omega`` (per row possible).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from cobot_uk import validation as v
from cobot_uk.constraints.base import Constraint
from cobot_uk.controllers.base import Controller, ControllerContext, Gain, Gains, check_gain
from cobot_uk.controllers.compiled import CompiledLaw, LoopBuffers, model_torque
from cobot_uk.controllers.damping import DampedInverse, null_space_posture, warn_singular
from cobot_uk.controllers.parameter import Parameter
from cobot_uk.dynamics.model import RobotState
from cobot_uk.errors import InvalidParameterError


@dataclass(frozen=True)
class OSCGains(Gains):
    bandwidth: float = 20.0  # omega [rad/s]
    kp: Gain | None = None  # [1/s^2], a number or one per task row
    kd: Gain | None = None  # [1/s]
    singular_ratio: float = 0.01  # as the UK controller's

    def __post_init__(self) -> None:
        v.positive("bandwidth", self.bandwidth)
        for name in ("kp", "kd"):
            if getattr(self, name) is not None:
                check_gain(name, getattr(self, name), positive=False)
        v.in_range("singular_ratio", self.singular_ratio, 0.0, 1.0)


class OperationalSpaceController(Controller):
    name = "osc"
    Gains = OSCGains
    task_space = True
    search_space = (Parameter("kp", 4.0, 4e6), Parameter("kd", 1.0, 4000.0))

    def __init__(self, context: ControllerContext, gains=None):
        super().__init__(context, gains)
        g = self.gains
        w = g.bandwidth
        self.kp = np.atleast_1d(np.asarray(w * w if g.kp is None else g.kp, dtype=float))
        self.kd = np.atleast_1d(np.asarray(2.0 * w if g.kd is None else g.kd, dtype=float))
        self._S_inv = DampedInverse(g.singular_ratio)
        self._sigma = np.full(1, math.nan)
        self._warned = False
        self._task_space = False

    def reset(self) -> None:
        self._sigma[0] = math.nan
        self._warned = False

    def _per_row(self, gain: np.ndarray, m: int, name: str) -> np.ndarray:
        if gain.size not in (1, m):
            raise InvalidParameterError(
                f"osc: {name} must be a number or {m} numbers (one per task row), got {gain.size}"
            )
        return gain

    def compute(self, state: RobotState, t: float, task: Constraint) -> np.ndarray:
        A, e, _, vel, a_ref = task.task_terms(state, t)
        m = len(e)
        acc = a_ref - self._per_row(self.kd, m, "kd") * vel - self._per_row(self.kp, m, "kp") * e
        tau = self._tau
        if task.identity_A:
            tau[:] = state.M @ acc + state.h + state.F
            return tau
        S = self._S_inv.factor(A @ state.solve(A.T))  # Lambda^-1 = A Mbar^-1 A^T
        self._sigma[0] = S.sigma_min
        tau[:] = A.T @ S.solve(acc) + state.h + state.F
        if S.damped and not self._warned:
            self._warned = True
            warn_singular(self.name, t, S)
        if task.posture is not None:
            tau += null_space_posture(state, A, S, task.posture)
        return tau

    def diagnostics(self) -> dict[str, np.ndarray]:
        return {"sigma_min": self._sigma} if self._task_space else {}

    def diagnostic_sizes(self, task: Constraint) -> dict[str, int]:
        self._task_space = not task.identity_A
        return {"sigma_min": 1} if self._task_space else {}

    def compiled_law(self, task: Constraint, buffers: LoopBuffers, diagnostics):
        """On a joint task (``A = I``) only: the Python path runs task-space rows."""
        if not task.identity_A:
            return None
        b, n = buffers, self.n
        kp = np.broadcast_to(self._per_row(self.kp, n, "kp"), (n,)).copy()
        kd = np.broadcast_to(self._per_row(self.kd, n, "kd"), (n,)).copy()
        return CompiledLaw(_osc_joint_law, (b.q_ref, b.qdot_ref, b.qddot_ref, b.q, b.qdot, b.M,
                                            b.h, b.F, b.tau, kp, kd, np.zeros(n)))  # fmt: skip


@numba.njit(cache=True)
def _osc_joint_law(
    k, q_ref, qdot_ref, qddot_ref, q, qdot, M, h, F, tau, kp, kd, acc
):  # pragma: no cover - compiled
    """:meth:`OperationalSpaceController.compute` on a joint task at step ``k``, compiled:
    ``acc = qddot_d - kd (qdot - qdot_d) - kp (q - q_d)``."""
    for j in range(q.shape[0]):
        acc[j] = qddot_ref[k, j] - kd[j] * (qdot[j] - qdot_ref[k, j]) - kp[j] * (q[j] - q_ref[k, j])
    model_torque(M, acc, h, F, tau)
