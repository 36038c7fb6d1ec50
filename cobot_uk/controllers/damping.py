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
:class:`DampedInverse` uses LAPACK's; the compiled UK step (:func:`damped_factor`) Jacobi
rotations started from the last step's eigenvectors, one or two sweeps a step.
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


EPS = float(np.finfo(float).eps)


@numba.njit(cache=True)
def _orthonormalise(V):  # pragma: no cover - compiled
    """Modified Gram-Schmidt on the columns of ``V`` in place; the identity where a column is
    lost (a first call, or a start that was not a basis)."""
    m = V.shape[0]
    for j in range(m):
        for i in range(j):
            d = 0.0
            for k in range(m):
                d += V[k, i] * V[k, j]
            for k in range(m):
                V[k, j] -= d * V[k, i]
        norm = 0.0
        for k in range(m):
            norm += V[k, j] * V[k, j]
        norm = math.sqrt(norm)
        if not norm > 0.5:  # V was no near-orthonormal basis: start afresh
            for a in range(m):
                for b in range(m):
                    V[a, b] = 1.0 if a == b else 0.0
            return
        for k in range(m):
            V[k, j] /= norm


@numba.njit(cache=True)
def symmetric_eigen(S, V, w, work):  # pragma: no cover - compiled
    """``S = V diag(w) V^T`` for a symmetric ``S`` (m, m) by cyclic Jacobi rotations, started
    from the ``V`` given (the last call's, re-orthonormalised): the matrices of a closed loop
    change little from one step to the next, so one or two sweeps finish it (a cold start takes
    about six for m = 6). Each rotation zeroes an off-diagonal entry; it stops when every one
    is below the machine epsilon times the geometric mean of its two diagonal entries, i.e. to
    rounding (eigenvalues within a few units in the last place of ``||S||`` of LAPACK's
    dsyevd; a tighter bound would rotate rounding noise between equal eigenvalues forever).
    ``w`` is not sorted; ``work`` is scratch of at least ``2 m^2`` numbers. Returns the number
    of sweeps."""
    m = S.shape[0]
    _orthonormalise(V)
    T = work[: m * m].reshape((m, m))
    B = work[m * m : 2 * m * m].reshape((m, m))
    for i in range(m):
        for j in range(m):
            x = 0.0
            for k in range(m):
                x += S[i, k] * V[k, j]
            T[i, j] = x
    for i in range(m):
        for j in range(m):
            x = 0.0
            for k in range(m):
                x += V[k, i] * T[k, j]
            B[i, j] = x
    sweeps, rotated = 0, True
    while rotated and sweeps < 30:
        sweeps += 1
        rotated = False
        for p in range(m - 1):
            for q in range(p + 1, m):
                bpq = B[p, q]
                if bpq == 0.0 or abs(bpq) <= EPS * math.sqrt(abs(B[p, p] * B[q, q])):
                    continue
                rotated = True
                theta = (B[q, q] - B[p, p]) / (2.0 * bpq)
                t = (1.0 if theta >= 0.0 else -1.0) / (abs(theta) + math.sqrt(theta * theta + 1.0))
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                for k in range(m):
                    bkp, bkq = B[k, p], B[k, q]
                    B[k, p] = c * bkp - s * bkq
                    B[k, q] = s * bkp + c * bkq
                for k in range(m):
                    bpk, bqk = B[p, k], B[q, k]
                    B[p, k] = c * bpk - s * bqk
                    B[q, k] = s * bpk + c * bqk
                for k in range(m):
                    vkp, vkq = V[k, p], V[k, q]
                    V[k, p] = c * vkp - s * vkq
                    V[k, q] = s * vkp + c * vkq
    for i in range(m):
        w[i] = B[i, i]
    return sweeps


@numba.njit(cache=True)
def damped_factor(S, ratio, V, inv, work):  # pragma: no cover - compiled
    """:meth:`DampedInverse.factor` in compiled code: the eigen-decomposition by
    :func:`symmetric_eigen` (``V`` (m, m) holds the last call's vectors and receives the new
    ones), the inverted or damped eigenvalues into ``inv`` (m,), ``work`` scratch of at least
    ``m + 2 m^2`` numbers; returns ``(sigma_min, condition, damped)``."""
    m = S.shape[0]
    finite = True
    for i in range(m):
        for j in range(m):
            finite = finite and math.isfinite(S[i, j])
    w = work[:m]
    w[:] = 0.0
    if finite:
        symmetric_eigen(S, V, w, work[m:])
        for i in range(m):
            finite = finite and math.isfinite(w[i])
    if not finite:
        for i in range(m):
            w[i] = 0.0
            for j in range(m):
                V[i, j] = 1.0 if i == j else 0.0
    lam_max, lam_min = max(w.max(), 0.0), max(w.min(), 0.0)
    sigma_min = math.sqrt(lam_min)
    condition = math.sqrt(lam_max / lam_min) if lam_min > 0 else math.inf
    lam_t = ratio * ratio * lam_max
    damped = w.min() < lam_t or lam_max == 0.0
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
def damped_solve(V, inv, y, out, z):  # pragma: no cover - compiled
    """:meth:`DampedInverse.solve` of a vector in compiled code: ``out = V diag(inv) V^T y``
    (``z`` scratch of ``m`` numbers)."""
    m = y.shape[0]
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
