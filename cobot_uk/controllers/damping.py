"""Inverse of a task-space matrix that degrades gracefully where the task loses rank.

``S = A Mbar^-1 A^T`` (or ``A A^T``) is symmetric positive semi-definite; Assumption 3 of the
paper (``A`` of full row rank) makes it definite, and near a singular configuration it is
nearly singular: a plain Cholesky solve then still succeeds and returns a force that grows
without bound. The rule implemented here damps only the poorly conditioned directions,
selectively (in the spirit of A. A. Maciejewski, C. A. Klein, "Numerical filtering for the
operation of robotic manipulators through kinematically singular configurations", J. Robotic
Systems 5(6), 1988, and of the conditioning thresholds of recent operational-space code):

with ``S = V diag(lambda) V^T`` and ``lambda_t = ratio^2 lambda_max``, each direction gets
``1 / lambda_i`` where ``lambda_i >= lambda_t`` (untouched) and
``lambda_i / (lambda_i^2 + (1 - lambda_i / lambda_t) lambda_t^2)`` below it: continuous at
``lambda_t``, zero as ``lambda_i -> 0`` (no force along a direction the task cannot move).
``ratio`` bounds the condition number of ``A Mbar^-1/2`` that is inverted as it is (default
0.01: singular values below 1 % of the largest are damped). ``sigma_min = sqrt(lambda_min)``
is kept for the log. The decomposition is an eigen-decomposition of an m x m matrix (m <= 6):
it is needed anyway to know ``lambda_min``; joint-space tasks (``A = I``) never come here.
"""

from __future__ import annotations

import math
import warnings

import numba
import numpy as np
from scipy.linalg import lapack

from cobot_uk import validation as v
from cobot_uk.errors import SingularityWarning


class DampedInverse:
    """Factor a symmetric positive semi-definite ``S`` (m, m) once, then solve ``S x = y``."""

    def __init__(self, ratio: float = 0.01):
        self.ratio = v.in_range("singular ratio", ratio, 0.0, 1.0)
        self.sigma_min = math.nan  # sqrt of the smallest eigenvalue at the last factor()
        self.condition = math.nan  # sigma_max / sigma_min at the last factor()
        self.damped = False  # whether the last factor() damped a direction
        self._V = np.zeros((0, 0))
        self._inv = np.zeros(0)

    def factor(self, S: np.ndarray) -> DampedInverse:
        w, V, info = lapack.dsyevd(S, compute_v=1, lower=1)
        if info != 0 or not np.all(np.isfinite(w)):
            w = np.zeros(len(S))
            V = np.eye(len(S))
        lam_max = max(float(w[-1]), 0.0)
        lam_min = max(float(w[0]), 0.0)
        self.sigma_min = math.sqrt(lam_min)
        self.condition = math.sqrt(lam_max / lam_min) if lam_min > 0 else math.inf
        lam_t = self.ratio**2 * lam_max
        self.damped = bool(w[0] < lam_t) or lam_max == 0.0
        if not self.damped:  # the usual case: every direction inverted as it is
            inv = 1.0 / w
        elif lam_t > 0.0:
            lam = np.maximum(w, 0.0)
            damped = lam / (lam * lam + (1.0 - lam / lam_t) * lam_t * lam_t)
            inv = np.where(lam >= lam_t, 1.0 / np.maximum(lam, lam_t), damped)
        else:
            inv = np.zeros_like(w)
        self._V, self._inv = V, inv
        return self

    def solve(self, y: np.ndarray) -> np.ndarray:
        """``S^-1 y`` with the damping of the last :meth:`factor` (y of shape (m,) or (m, k))."""
        V = self._V
        z = V.T @ y
        z = (self._inv * z.T).T
        return V @ z


@numba.njit(cache=True)
def damped_factor(S, ratio, V, inv):  # pragma: no cover - compiled
    """:meth:`DampedInverse.factor` in compiled code, into ``V`` (m, m) and ``inv`` (m,):
    ``(sigma_min, condition, damped)``."""
    m = S.shape[0]
    finite = True
    for i in range(m):
        for j in range(m):
            finite = finite and math.isfinite(S[i, j])
    if finite:
        w, vecs = np.linalg.eigh(S)
        for i in range(m):
            finite = finite and math.isfinite(w[i])
    if not finite:
        w, vecs = np.zeros(m), np.eye(m)
    V[:, :] = vecs
    lam_max, lam_min = max(w[m - 1], 0.0), max(w[0], 0.0)
    sigma_min = math.sqrt(lam_min)
    condition = math.sqrt(lam_max / lam_min) if lam_min > 0 else math.inf
    lam_t = ratio * ratio * lam_max
    damped = w[0] < lam_t or lam_max == 0.0
    for i in range(m):
        if not damped:
            inv[i] = 1.0 / w[i]
        elif lam_t > 0.0:
            lam = max(w[i], 0.0)
            if lam >= lam_t:
                inv[i] = 1.0 / max(lam, lam_t)
            else:
                inv[i] = lam / (lam * lam + (1.0 - lam / lam_t) * lam_t * lam_t)
        else:
            inv[i] = 0.0
    return sigma_min, condition, damped


@numba.njit(cache=True)
def damped_solve(V, inv, y, out):  # pragma: no cover - compiled
    """:meth:`DampedInverse.solve` of a vector in compiled code: ``out = V diag(inv) V^T y``."""
    m = y.shape[0]
    z = np.empty(m)
    for i in range(m):
        s = 0.0
        for j in range(m):
            s += V[j, i] * y[j]
        z[i] = inv[i] * s
    for i in range(m):
        s = 0.0
        for j in range(m):
            s += V[i, j] * z[j]
        out[i] = s


def warn_singular(controller: str, t: float, S_inv: DampedInverse) -> None:
    """The once-per-run warning of a controller that damps weak task directions."""
    warnings.warn(
        f"{controller}: the constraint rows lose rank at t = {t:.3f} s (smallest singular "
        f"value of A Mbar^-1/2 = {S_inv.sigma_min:.3g}, condition {S_inv.condition:.3g}); "
        "damping the weak directions (Assumption 3 fails there); sigma_min is logged",
        SingularityWarning,
        stacklevel=4,
    )


def null_space_posture(state, A: np.ndarray, S_inv: DampedInverse, posture) -> np.ndarray:
    """``N^T tau_p`` with ``tau_p = Mbar a_p``, ``N^T = I - A^T S^-1 A Mbar^-1`` and ``S^-1``
    the factored (damped) inverse of ``A Mbar^-1 A^T``: ``Mbar a_p - A^T S^-1 A a_p``."""
    a = posture.acceleration(state.q, state.qdot)
    return state.M @ a - A.T @ S_inv.solve(A @ a)
