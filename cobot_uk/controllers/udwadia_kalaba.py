"""Leakage-type adaptive robust Udwadia-Kalaba controller (paper eqs. 22, 28-36).

``tau = p1 + p2 + p3``:

* ``p1`` (eqs. 22/28), the UK constraint force on the nominal model. Reading implemented: Fbar
  inside the bracket, so that eq. 40 holds, ``A Mbar^-1 (p1 - Cbar qdot - Gbar - Fbar) = c``:
  ``p1 = Mbar^(1/2) (A Mbar^(-1/2))^+ [c + A Mbar^-1 (Cbar qdot + Gbar + Fbar)]``. When
  ``A Mbar^-1 A^T`` is positive definite this is ``A^T (A Mbar^-1 A^T)^-1 [...]`` (two Cholesky
  solves, no square root); otherwise the Cholesky factor of ``Mbar`` stands in for the square
  root (both give the minimum ``Mbar^-1``-norm force, Gauss's principle) with a pseudo-inverse.
* ``p2`` (eq. 29) ``= -eta Mbar A^T (A A^T)^-1 P^-1 rho``, ``rho = A qdot - b``.
* ``p3`` (eqs. 31-35) ``= -Mbar A^T (A A^T)^-1 P^-1 gamma Phi Pi`` with ``Pi = iota^T Pitilde``,
  ``Phi = rho Pi`` and ``gamma = 1/||Phi||`` if ``||Phi|| > epsilon`` else ``1/epsilon``.
* Leakage law (eq. 36) ``d iota/dt = eta1 Pitilde ||rho|| - eta2 iota``, integrated exactly over
  each control period with its forcing held, so every ``iota_i`` stays positive (Remark 6).

The bounding function ``Pitilde`` defaults to ``[1, ||qdot||, ||qdot||^2]`` (READING.md).

``uk-arc-bl`` (:class:`UKBoundaryLayerController`) is a variant, not the paper's law: its
boundary ``epsilon`` widens with the bound, ``epsilon_eff = max(epsilon, Pi^2 / slope)``, so
that inside the layer p3 is a linear term whose gain on ``rho`` never exceeds ``slope`` (the
paper's layer ``||rho|| < epsilon / Pi`` shrinks as ``Pi`` grows, until measurement noise
alone switches p3). Outside the layer it is the paper's p3, so the robust push ``Pi`` is kept.
The reading and its effect on Theorem 2 are in ``docs/chattering.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import lapack

from cobot_uk import validation as v
from cobot_uk.constraints.base import Constraint
from cobot_uk.controllers.base import Controller, ControllerContext, Gains, check_gain
from cobot_uk.dynamics.model import RobotState
from cobot_uk.errors import InvalidParameterError


@dataclass(frozen=True)
class UKGains(Gains):
    """Gains of the UK adaptive robust controller (units for a joint-space constraint)."""

    eta: float = 20.0  # p2 gain [1/s]: rho decays as exp(-eta t) on the nominal model
    P: float = 1.0  # weighting P = P I of eqs. 26-29 (> 0)
    epsilon: float = 0.05  # boundary of gamma (eq. 32) [rad^2/s^3 for joint tasks]
    eta1: float = 10.0  # adaptation gain of eq. 36
    eta2: float = 0.1  # leakage of eq. 36 [1/s]
    iota0: float | tuple[float, ...] = 0.1  # iota(t0), each > 0
    bound_order: int = 2  # Pitilde = [1, ||qdot||, ..., ||qdot||^order]

    def __post_init__(self) -> None:
        v.nonnegative("eta", self.eta)
        v.positive("P", self.P)
        v.positive("epsilon", self.epsilon)
        v.nonnegative("eta1", self.eta1)
        v.positive("eta2", self.eta2)
        check_gain("iota0", self.iota0, positive=True)
        if isinstance(self.bound_order, bool) or not isinstance(self.bound_order, int):
            raise InvalidParameterError(f"bound_order must be an integer, got {self.bound_order!r}")
        if not 0 <= self.bound_order <= 4:
            raise InvalidParameterError(f"bound_order must be in 0..4, got {self.bound_order}")
        iota0 = np.atleast_1d(np.asarray(self.iota0, dtype=float))
        if iota0.size not in (1, self.bound_order + 1):
            raise InvalidParameterError(
                f"iota0 must be a number or {self.bound_order + 1} numbers, got {iota0.size}"
            )


class UdwadiaKalabaController(Controller):
    """``p1 + p2 + p3`` (``uk-arc``); subclasses switch terms off (``uk-p1``, ``uk-p1p2``).

    Diagnostics per step: ``rho`` (m), ``iota`` (bound_order + 1), ``p2`` and ``p3`` (n, joint
    torque [N m]; p1 is ``tau_cmd - p2 - p3``) and ``Pi`` (1).
    """

    name = "uk-arc"
    Gains = UKGains
    follows_constraint = True
    use_p2 = True
    use_p3 = True

    def __init__(self, context: ControllerContext, gains=None):
        super().__init__(context, gains)
        g = self.gains
        self.n_bound = g.bound_order + 1
        self.iota0 = np.broadcast_to(np.asarray(g.iota0, dtype=float), (self.n_bound,)).copy()
        self.iota = self.iota0.copy()
        self.Pinv = 1.0 / g.P
        self._decay = math.exp(-g.eta2 * self.dt)
        self._pitilde = np.ones(self.n_bound)
        self._orders = np.arange(self.n_bound, dtype=float)
        self._rho = np.zeros(0)
        self._p2 = np.zeros(self.n)
        self._p3 = np.zeros(self.n)
        self._Pi = np.zeros(1)

    def reset(self) -> None:
        self.iota[:] = self.iota0

    def boundary(self, Pi: float) -> float:
        """The boundary of gamma (eq. 32) at the present bound ``Pi``: ``epsilon``."""
        return self.gains.epsilon

    def bounding_function(self, state: RobotState) -> np.ndarray:
        """Pitilde(q, qdot, t) = [1, ||qdot||, ..., ||qdot||^order] (eq. 31)."""
        speed = math.sqrt(float(state.qdot @ state.qdot))
        np.power(speed, self._orders, out=self._pitilde)
        return self._pitilde

    def constraint_force(
        self, state: RobotState, A: np.ndarray, c: np.ndarray, identity: bool = False
    ) -> np.ndarray:
        """p1 (eqs. 22/28): the UK force that makes the nominal model satisfy ``A qddot = c``.

        ``identity`` (``A = I``, joint tracking) uses the closed form ``Mbar c + h + Fbar``.
        """
        if identity:
            return state.M @ c + state.h + state.F
        X = state.solve(A.T)  # Mbar^-1 A^T, (n, m)
        y = c + X.T @ (state.h + state.F)  # c + A Mbar^-1 (Cbar qdot + Gbar + Fbar)
        S = A @ X  # A Mbar^-1 A^T
        chol, info = lapack.dpotrf(S, lower=1, clean=0)
        if info == 0:
            lam, _ = lapack.dpotrs(chol, y, lower=1)
            return A.T @ lam
        # A Mbar^-1/2 has no full row rank: Mbar^1/2 (A Mbar^-1/2)^+ with the Cholesky factor
        Lc = state.chol
        B = np.linalg.solve(Lc, A.T).T  # A Lc^-T
        return Lc @ (np.linalg.pinv(B) @ y)

    def _correction_direction(
        self, state: RobotState, A: np.ndarray, rho: np.ndarray, identity: bool = False
    ):
        """``Mbar A^T (A A^T)^-1 P^-1 rho``, the common direction of p2 and p3."""
        if identity:
            return state.M @ (self.Pinv * rho)
        AAt = A @ A.T
        chol, info = lapack.dpotrf(AAt, lower=1, clean=0)
        if info == 0:
            w, _ = lapack.dpotrs(chol, self.Pinv * rho, lower=1)
        else:
            w = np.linalg.pinv(AAt) @ (self.Pinv * rho)
        return state.M @ (A.T @ w)

    def compute(self, state: RobotState, t: float, task: Constraint) -> np.ndarray:
        A, b, c = task.evaluate(state, t)
        rho = A @ state.qdot - b
        self._rho = rho
        identity = task.identity_A
        tau = self._tau
        tau[:] = self.constraint_force(state, A, c, identity)
        g = self.gains
        pitilde = self.bounding_function(state)
        rho_norm = math.sqrt(float(rho @ rho))
        if self.use_p2 or self.use_p3:
            direction = self._correction_direction(state, A, rho, identity)
            scale_p2 = g.eta if self.use_p2 else 0.0
            scale_p3 = 0.0
            if self.use_p3:
                Pi = float(self.iota @ pitilde)  # eq. 31
                self._Pi[0] = Pi
                phi_norm = rho_norm * Pi  # ||Phi||, Phi = rho Pi (eq. 33)
                eps = self.boundary(Pi)
                gamma = 1.0 / phi_norm if phi_norm > eps else 1.0 / eps  # eq. 32
                scale_p3 = gamma * Pi * Pi  # p3 = -direction * gamma * Pi^2 (eq. 35)
                # eq. 36, exact over dt with the forcing held: iota stays > 0
                forcing = g.eta1 * rho_norm / g.eta2
                self.iota *= self._decay
                self.iota += forcing * (1.0 - self._decay) * pitilde
            np.multiply(direction, -scale_p2, out=self._p2)
            np.multiply(direction, -scale_p3, out=self._p3)
            tau += self._p2
            tau += self._p3
        return tau

    def diagnostics(self) -> dict[str, np.ndarray]:
        return {"rho": self._rho, "iota": self.iota, "p2": self._p2, "p3": self._p3, "Pi": self._Pi}

    def diagnostic_sizes(self, task: Constraint) -> dict[str, int]:
        return {"rho": task.m, "iota": self.n_bound, "p2": self.n, "p3": self.n, "Pi": 1}


class UKP1Controller(UdwadiaKalabaController):
    """p1 alone: the nominal UK constraint force (no correction of incompatibility)."""

    name = "uk-p1"
    use_p2 = False
    use_p3 = False


class UKP1P2Controller(UdwadiaKalabaController):
    """p1 + p2: nominal UK force plus the incompatibility correction."""

    name = "uk-p1p2"
    use_p3 = False


@dataclass(frozen=True)
class UKBLGains(UKGains):
    """Gains of ``uk-arc-bl``: those of ``uk-arc`` and the largest slope of p3 in the layer."""

    slope: float = 100.0  # largest gain of p3 on rho inside the layer [1/s]

    def __post_init__(self) -> None:
        super().__post_init__()
        v.positive("slope", self.slope)


class UKBoundaryLayerController(UdwadiaKalabaController):
    """``uk-arc`` with a boundary layer that widens with the bound (a variant, not the paper's
    law): ``epsilon_eff = max(epsilon, Pi^2 / slope)``."""

    name = "uk-arc-bl"
    Gains = UKBLGains

    def boundary(self, Pi: float) -> float:
        g = self.gains
        return max(g.epsilon, Pi * Pi / g.slope)
