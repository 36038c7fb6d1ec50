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

The bounding function ``Pitilde`` defaults to ``[1, ||qdot||, ||qdot||^2]``
(docs/paper_reading.md).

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

import numba
import numpy as np

from cobot_uk import validation as v
from cobot_uk.constraints.base import Constraint
from cobot_uk.constraints.posture import Posture
from cobot_uk.controllers.base import Controller, ControllerContext, Gains, check_gain
from cobot_uk.controllers.compiled import (
    CompiledLaw,
    LoopBuffers,
    entry_point,
    matvec,
    matvec_transposed,
)
from cobot_uk.controllers.damping import (
    DampedInverse,
    damped_factor,
    damped_solve,
    null_space_posture,
    warn_singular,
)
from cobot_uk.controllers.parameter import Parameter
from cobot_uk.dynamics.model import RobotState
from cobot_uk.errors import InvalidParameterError


@dataclass(frozen=True)
class UKGains(Gains):
    """Gains of the UK adaptive robust controller (units for a joint-space constraint)."""

    eta: float = 20.0  # p2 gain [1/s]: rho decays as exp(-eta t) on the nominal model
    # weighting of eqs. 26-29, P = diag(P): a number, or one per constraint row (> 0)
    P: float | tuple[float, ...] = 1.0
    epsilon: float = 0.05  # boundary of gamma (eq. 32) [rad^2/s^3 for joint tasks]
    eta1: float = 10.0  # adaptation gain of eq. 36
    eta2: float = 0.1  # leakage of eq. 36 [1/s]
    iota0: float | tuple[float, ...] = 0.1  # iota(t0), each > 0
    bound_order: int = 2  # Pitilde = [1, ||qdot||, ..., ||qdot||^order]
    # task-space rows: singular values of A Mbar^-1/2 below this share of the largest are
    # damped (controllers/damping.py); joint tasks (A = I) never need it
    singular_ratio: float = 0.01

    def __post_init__(self) -> None:
        v.nonnegative("eta", self.eta)
        check_gain("P", self.P, positive=True)
        v.in_range("singular_ratio", self.singular_ratio, 0.0, 1.0)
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


KAPPA = Parameter("kappa", 2.0, 2000.0)  # constraint rate [1/s]
ETA = Parameter("eta", 1.0, 3000.0)  # p2 gain [1/s]
# The law's own tools (eqs. 29-36): P weights p2 and p3 (with eta free, P only scales p3),
# epsilon is gamma's boundary, eta1 / eta2 the adaptation gain and leakage, iota0 the initial
# bound. Pitilde's order stays at the documented reading [1, ||qdot||, ||qdot||^2].
UK_ROBUST = (
    Parameter("P", 0.05, 20.0),
    Parameter("epsilon", 1e-3, 10.0),
    Parameter("eta1", 0.1, 3000.0),
    Parameter("eta2", 1e-3, 10.0),
    Parameter("iota0", 1e-3, 100.0),
)


class UdwadiaKalabaController(Controller):
    """``p1 + p2 + p3`` (``uk-arc``); subclasses switch terms off (``uk-p1``, ``uk-p1p2``).

    Diagnostics per step: ``rho`` (m), ``iota`` (bound_order + 1), ``p2`` and ``p3`` (n, joint
    torque [N m]; p1 is ``tau_cmd - p2 - p3``, plus the posture term where the task has one),
    ``Pi`` (1) and, for task-space rows, ``sigma_min`` (1): the smallest singular value of
    ``A Mbar^-1/2``. Where it falls below ``singular_ratio`` of the largest (a singular
    configuration, Assumption 3 fails) the weak directions are damped (controllers/damping.py)
    and a warning is given once per run.

    A task with a ``posture`` (:class:`~cobot_uk.constraints.posture.Posture`) gets ``N^T
    tau_posture`` added, in the null space of its rows (not in the paper: it steers the
    self-motion the UK force leaves free on a redundant arm, and leaves eq. 40 as it is).
    """

    name = "uk-arc"
    Gains = UKGains
    compiled_reproduces = ("compute", "bounding_function", "boundary", "constraint_force",
                           "_correction_direction")  # fmt: skip
    follows_constraint = True
    task_space = True
    search_space = (KAPPA, ETA, *UK_ROBUST)
    use_p2 = True
    use_p3 = True

    def __init__(self, context: ControllerContext, gains=None):
        super().__init__(context, gains)
        g = self.gains
        self.n_bound = g.bound_order + 1
        self.iota0 = np.broadcast_to(np.asarray(g.iota0, dtype=float), (self.n_bound,)).copy()
        self.iota = self.iota0.copy()
        self.Pinv = 1.0 / np.asarray(g.P, dtype=float)
        self._decay = math.exp(-g.eta2 * self.dt)
        self._pitilde = np.ones(self.n_bound)
        self._orders = np.arange(self.n_bound, dtype=float)
        self._rho = np.zeros(0)
        self._p2 = np.zeros(self.n)
        self._p3 = np.zeros(self.n)
        self._Pi = np.zeros(1)
        self._sigma = np.full(1, math.nan)
        self._S_inv = DampedInverse(g.singular_ratio)  # A Mbar^-1 A^T
        self._AAt_inv = DampedInverse(g.singular_ratio)  # A A^T
        self._warned = False
        self._task_space = False
        self._compiled_rows = None  # (rows m, the compiled task step's arrays), made at first use
        self._fast = self.reproduced_by_compiled_law()

    def reset(self) -> None:
        self.iota[:] = self.iota0
        self._sigma[0] = math.nan
        self._warned = False
        # the compiled task step's arrays afresh: its settings from the gains as they are now,
        # its eigenvectors from the identity (every run starts alike); and whether it still
        # reproduces this object's methods (one may have been set on the object since)
        self._compiled_rows = None
        self._fast = self.reproduced_by_compiled_law()

    def _row_weights(self, m: int) -> np.ndarray:
        """``P^-1`` as an array of the task's ``m`` rows."""
        Pinv = np.atleast_1d(self.Pinv)
        if Pinv.size not in (1, m):
            raise InvalidParameterError(
                f"{self.name}: P must be a number or {m} numbers (one per constraint row), "
                f"got {Pinv.size}"
            )
        return Pinv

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
        S = self._S_inv.factor(A @ X)  # A Mbar^-1 A^T, damped where A loses rank
        self._sigma[0] = S.sigma_min
        return A.T @ S.solve(y)

    def _correction_direction(
        self, state: RobotState, A: np.ndarray, rho: np.ndarray, identity: bool = False
    ):
        """``Mbar A^T (A A^T)^-1 P^-1 rho``, the common direction of p2 and p3."""
        Pinv = self._row_weights(len(rho))
        if identity:
            return state.M @ (Pinv * rho)
        w = self._AAt_inv.factor(A @ A.T).solve(Pinv * rho)
        return state.M @ (A.T @ w)

    def compute(self, state: RobotState, t: float, task: Constraint) -> np.ndarray:
        A, b, c = task.evaluate(state, t)
        if not task.identity_A and self._fast and "compute" not in vars(self):
            return self._compute_rows(state, t, task, A, b, c)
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
        if not identity:
            self._singularity_warning(t)
            if task.posture is not None:
                tau += null_space_posture(state, A, self._S_inv, task.posture)
        return tau

    def _layer_slope(self) -> float:
        """The boundary layer's slope of ``uk-arc-bl`` (0: the paper's boundary)."""
        return 0.0

    def _settings(self) -> np.ndarray:
        """The scalars of the compiled laws: eta, eta1, eta2, the leakage's decay over one
        period, epsilon, the layer's slope, use p2, use p3."""
        g = self.gains
        return np.array([g.eta, g.eta1, g.eta2, self._decay, g.epsilon, self._layer_slope(),
                         float(self.use_p2), float(self.use_p3)])  # fmt: skip

    def _compute_rows(self, state, t, task, A, b, c) -> np.ndarray:
        """:meth:`compute` on task-space rows in one compiled call (:func:`_uk_rows_step`):
        the same terms as :meth:`constraint_force`, :meth:`_correction_direction` and the
        posture, to rounding."""
        m, posture = len(b), task.posture
        key = (m, posture, state)  # the kernel's arguments are this state's own arrays
        if self._compiled_rows is None or self._compiled_rows[0] != key:
            self._compiled_rows = (key, self._rows_arrays(m, posture, state, A, b, c))
        call, args, a, mode = self._compiled_rows[1]
        args[0][:, :] = A  # the rows into the kernel's own arrays (A may be a view)
        args[1][:] = b
        args[2][:] = c
        if mode == 2:  # a posture of one's own: its acceleration from Python
            a[:] = posture.acceleration(state.q, state.qdot)
        S = self._S_inv
        S.sigma_min, S.condition, S.damped = call(*args)
        self._sigma[0] = S.sigma_min
        self._singularity_warning(t)
        return self._tau

    def _rows_arrays(self, m: int, posture, state, A, b, c):
        """The compiled task step's call and arrays for ``m`` rows and ``posture``: mode 0 no
        posture, 1 the shipped :class:`Posture` (computed in the kernel), 2 another."""
        n = self.n
        Pinv = np.broadcast_to(self._row_weights(m), (m,)).copy()
        V, inv, V2, inv2 = np.eye(m), np.zeros(m), np.eye(m), np.zeros(m)  # eigenvectors' start
        mode = 0 if posture is None else (1 if type(posture) is Posture else 2)
        a = np.zeros(n)
        gains = np.array([posture.kp, posture.kd] if mode == 1 else [0.0, 0.0])
        q_rest = np.asarray(posture.q_rest, dtype=float) if mode == 1 else np.zeros(n)
        rho = np.zeros(m)
        self._rho = rho
        self._S_inv._V, self._S_inv._inv = V, inv
        args = (np.zeros((m, n)), np.zeros(m), np.zeros(m), state.M, state.chol, state.h,
                state.F, state.q, state.qdot, self._settings(), Pinv, self._S_inv.ratio,
                self.iota, self._pitilde, self._orders, self._tau, self._p2, self._p3, self._Pi,
                rho, V, inv, V2, inv2, mode, gains, q_rest, a,
                np.zeros(rows_work_size(m, n)))  # fmt: skip
        return entry_point(_uk_rows_step, args), args, a, mode

    def _singularity_warning(self, t: float) -> None:
        if self._S_inv.damped and not self._warned:
            self._warned = True
            warn_singular(self.name, t, self._S_inv)

    def compiled_law(self, task: Constraint, buffers: LoopBuffers, diagnostics):
        """On a joint task (``A = I``); the Python path runs task-space rows (whose UK step is
        compiled as well, :func:`_uk_rows_step`)."""
        return self._joint_law(task, buffers, diagnostics)

    def _joint_law(self, task, buffers, diagnostics):
        if not task.identity_A:
            return None
        b, n = buffers, self.n
        settings = self._settings()
        Pinv = np.broadcast_to(self._row_weights(n), (n,)).copy()
        scratch = np.zeros((4, n))  # b, c, rho, the correction direction
        self._rho = scratch[2]  # what diagnostics() gives after a compiled run
        d = diagnostics
        return CompiledLaw(_uk_joint_law, (b.q_ref, b.qdot_ref, b.qddot_ref, b.q, b.qdot, b.M,
                                           b.h, b.F, b.tau, task.kappa, Pinv, settings,
                                           self.iota, self._pitilde, self._orders, self._p2,
                                           self._p3, self._Pi, scratch, d["rho"], d["iota"],
                                           d["p2"], d["p3"], d["Pi"]))  # fmt: skip

    def diagnostics(self) -> dict[str, np.ndarray]:
        d = {"rho": self._rho, "iota": self.iota, "p2": self._p2, "p3": self._p3, "Pi": self._Pi}
        if self._task_space:
            d["sigma_min"] = self._sigma
        return d

    def diagnostic_units(self, task: Constraint) -> dict[str, str | tuple[str, ...]]:
        # rho = A qdot - b: each row's rate; p2, p3: joint torques; iota, Pi: the bound's
        # coefficients and value, and sigma_min, in no one unit
        rho = tuple(f"{u}/s" for u in task.units) if len(task.units) == task.m else "-"
        return {"rho": rho, "p2": "N m", "p3": "N m"}

    def diagnostic_sizes(self, task: Constraint) -> dict[str, int]:
        self._task_space = not task.identity_A
        sizes = {"rho": task.m, "iota": self.n_bound, "p2": self.n, "p3": self.n, "Pi": 1}
        if self._task_space:
            sizes["sigma_min"] = 1
        return sizes


@numba.njit(cache=True, inline="always")
def _robust_terms(settings, direction, rho_norm, iota, pitilde, p2, p3, Pi_out, tau):
    """p2 and p3 along ``direction`` (``Mbar A^T (A A^T)^-1 P^-1 rho``) added to ``tau``, the
    bound Pi (eq. 31), gamma (eq. 32) and eq. 36 over one period: the part of
    :meth:`UdwadiaKalabaController.compute` both compiled steps share."""
    eta, eta1, eta2, decay, epsilon, slope = (settings[0], settings[1], settings[2],
                                              settings[3], settings[4], settings[5])  # fmt: skip
    use_p2, use_p3 = settings[6] != 0.0, settings[7] != 0.0
    scale_p2 = eta if use_p2 else 0.0
    scale_p3 = 0.0
    if use_p3:
        Pi = 0.0
        for i in range(iota.shape[0]):
            Pi += iota[i] * pitilde[i]
        Pi_out[0] = Pi
        phi_norm = rho_norm * Pi  # ||Phi||, Phi = rho Pi (eq. 33)
        eps = epsilon if slope == 0.0 else max(epsilon, Pi * Pi / slope)
        gamma = 1.0 / phi_norm if phi_norm > eps else 1.0 / eps  # eq. 32
        scale_p3 = gamma * Pi * Pi  # p3 = -direction gamma Pi^2 (eq. 35)
        forcing = eta1 * rho_norm / eta2  # eq. 36, exact over dt with the forcing held
        for i in range(iota.shape[0]):
            iota[i] = iota[i] * decay + forcing * (1.0 - decay) * pitilde[i]
    for j in range(direction.shape[0]):
        p2[j] = direction[j] * -scale_p2
        p3[j] = direction[j] * -scale_p3
        tau[j] = tau[j] + p2[j] + p3[j]


@numba.njit(cache=True)
def _uk_joint_law(
    k,
    q_ref,
    qdot_ref,
    qddot_ref,
    q,
    qdot,
    M,
    h,
    F,
    tau,
    kappa,
    Pinv,
    settings,
    iota,
    pitilde,
    orders,
    p2,
    p3,
    Pi_out,
    scratch,
    rho_log,
    iota_log,
    p2_log,
    p3_log,
    Pi_log,
):  # pragma: no cover - compiled
    """:meth:`UdwadiaKalabaController.compute` on a joint constraint (``A = I``,
    ``b = qdot_d - kappa (q - q_d)``, ``c = db/dt``) at step ``k``, compiled: the same
    arithmetic as the Python path (``settings``: eta, eta1, eta2, the leakage's decay over one
    period, epsilon, the boundary layer's slope (0: the paper's boundary), use p2, use p3)."""
    use_p2, use_p3 = settings[6] != 0.0, settings[7] != 0.0
    n = q.shape[0]
    b, c, rho, direction = scratch[0], scratch[1], scratch[2], scratch[3]
    speed2, rho2 = 0.0, 0.0
    for j in range(n):
        b[j] = (q_ref[k, j] - q[j]) * kappa[j] + qdot_ref[k, j]
        c[j] = (qdot_ref[k, j] - qdot[j]) * kappa[j] + qddot_ref[k, j]
        rho[j] = qdot[j] - b[j]
        speed2 += qdot[j] * qdot[j]
        rho2 += rho[j] * rho[j]
        rho_log[k, j] = rho[j]
    matvec(M, c, tau)  # p1 = Mbar c + h + Fbar (A = I)
    for j in range(n):
        tau[j] = tau[j] + h[j] + F[j]
    speed = np.sqrt(speed2)
    for i in range(pitilde.shape[0]):
        pitilde[i] = speed ** orders[i]
    rho_norm = np.sqrt(rho2)
    if use_p2 or use_p3:
        for j in range(n):
            c[j] = Pinv[j] * rho[j]  # c is free now: P^-1 rho
        matvec(M, c, direction)
        _robust_terms(settings, direction, rho_norm, iota, pitilde, p2, p3, Pi_out, tau)
    for i in range(iota.shape[0]):
        iota_log[k, i] = iota[i]
    for j in range(n):
        p2_log[k, j] = p2[j]
        p3_log[k, j] = p3[j]
    Pi_log[k, 0] = Pi_out[0]


@numba.njit(cache=True)
def _uk_rows_step(
    A,
    b,
    c,
    M,
    chol,
    h,
    F,
    q,
    qdot,
    settings,
    Pinv,
    ratio,
    iota,
    pitilde,
    orders,
    tau,
    p2,
    p3,
    Pi_out,
    rho,
    V,
    inv,
    V2,
    inv2,
    posture,
    posture_gains,
    q_rest,
    a,
    work,
):  # pragma: no cover - compiled
    """:meth:`UdwadiaKalabaController.compute` on ``m`` task-space rows ``A`` (m, n), compiled:
    p1 by two Cholesky solves and the damped inverse of ``A Mbar^-1 A^T`` (factor in ``V``,
    ``inv``), the correction direction by the damped inverse of ``A A^T`` (``V2``, ``inv2``),
    p2, p3, eq. 36, and the posture ``Mbar a - A^T S^-1 A a`` in the rows' null space
    (``posture`` 0: none; 1: ``a = kp (q_rest - q) - kd qdot``, ``posture_gains = (kp, kd)``;
    2: ``a`` as given); ``work`` scratch of :func:`rows_work_size` numbers (no allocation per
    step). Returns ``(sigma_min, condition, damped)`` of ``A Mbar^-1 A^T``."""
    use_p2, use_p3 = settings[6] != 0.0, settings[7] != 0.0
    m, n = A.shape
    rho2, speed2 = 0.0, 0.0
    matvec(A, qdot, rho)  # A qdot, then rho = A qdot - b
    for i in range(m):
        rho[i] = rho[i] - b[i]
        rho2 += rho[i] * rho[i]
    # scratch: hF, A^T w, the direction, Mbar a (n each); X (n, m); S (m, m); y, x, z (m each);
    # the eigen-decomposition's m + 2 m^2
    hF, Atw, direction, Ma = work[:n], work[n : 2 * n], work[2 * n : 3 * n], work[3 * n : 4 * n]
    o = 4 * n
    X = work[o : o + n * m].reshape((n, m))  # Mbar^-1 A^T by the Cholesky factor
    o += n * m
    S = work[o : o + m * m].reshape((m, m))
    o += m * m
    y, x, z = work[o : o + m], work[o + m : o + 2 * m], work[o + 2 * m : o + 3 * m]
    eig = work[o + 3 * m :]
    for j in range(n):
        hF[j] = h[j] + F[j]
        speed2 += qdot[j] * qdot[j]
    for i in range(m):  # L z = A^T, L^T X = z
        for r in range(n):
            s = A[i, r]
            for p in range(r):
                s -= chol[r, p] * X[p, i]
            X[r, i] = s / chol[r, r]
        for r in range(n - 1, -1, -1):
            s = X[r, i]
            for p in range(r + 1, n):
                s -= chol[p, r] * X[p, i]
            X[r, i] = s / chol[r, r]
    for i in range(m):
        s = 0.0
        for j in range(n):
            s += X[j, i] * hF[j]
        y[i] = c[i] + s
        for k in range(m):
            s = 0.0
            for j in range(n):
                s += A[i, j] * X[j, k]
            S[i, k] = s
    sigma_min, condition, damped = damped_factor(S, ratio, V, inv, eig)
    damped_solve(V, inv, y, x, z)
    matvec_transposed(A, x, tau)  # p1 = A^T S^-1 y
    speed = np.sqrt(speed2)
    for i in range(pitilde.shape[0]):
        pitilde[i] = speed ** orders[i]
    rho_norm = np.sqrt(rho2)
    if use_p2 or use_p3:
        for i in range(m):
            for k in range(m):
                s = 0.0
                for j in range(n):
                    s += A[i, j] * A[k, j]
                S[i, k] = s  # A A^T
            y[i] = Pinv[i] * rho[i]
        damped_factor(S, ratio, V2, inv2, eig)
        damped_solve(V2, inv2, y, x, z)
        matvec_transposed(A, x, Atw)
        matvec(M, Atw, direction)
        _robust_terms(settings, direction, rho_norm, iota, pitilde, p2, p3, Pi_out, tau)
    if posture:  # Mbar a - A^T S^-1 A a, S = A Mbar^-1 A^T as factored for p1
        if posture == 1:
            for j in range(n):
                a[j] = posture_gains[0] * (q_rest[j] - q[j]) - posture_gains[1] * qdot[j]
        matvec(A, a, y)
        damped_solve(V, inv, y, x, z)
        matvec(M, a, Ma)
        matvec_transposed(A, x, Atw)  # Atw is free again: A^T S^-1 A a
        for j in range(n):
            tau[j] += Ma[j] - Atw[j]
    return sigma_min, condition, damped


def rows_work_size(m: int, n: int) -> int:
    """The scratch :func:`_uk_rows_step` needs for ``m`` rows on ``n`` joints."""
    return 4 * n + n * m + m * m + 3 * m + (m + 2 * m * m)


def literal_constraint_force(state: RobotState, A: np.ndarray, c: np.ndarray) -> np.ndarray:
    """p1 as eq. 22 reads (Fbar inside the bracket): ``Mbar^1/2 (A Mbar^-1/2)^+ [c + A Mbar^-1
    (h + Fbar)]``, with a matrix square root and a pseudo-inverse at every call. Slow: for the
    checks and the benchmark that measure the controller against it."""
    from scipy.linalg import sqrtm

    root = np.real(sqrtm(state.M))
    inv_root = np.linalg.inv(root)
    y = c + A @ np.linalg.solve(state.M, state.h + state.F)
    return root @ (np.linalg.pinv(A @ inv_root) @ y)


class UKP1Controller(UdwadiaKalabaController):
    """p1 alone: the nominal UK constraint force (no correction of incompatibility)."""

    name = "uk-p1"
    search_space = (KAPPA,)
    use_p2 = False
    use_p3 = False


class UKP1P2Controller(UdwadiaKalabaController):
    """p1 + p2: nominal UK force plus the incompatibility correction."""

    name = "uk-p1p2"
    search_space = (KAPPA, ETA)  # P = 1: with A = I only eta / P acts in p2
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
    # and the largest slope of p3 inside its widened layer [1/s]
    search_space = (KAPPA, ETA, *UK_ROBUST, Parameter("slope", 1.0, 1e4))

    def boundary(self, Pi: float) -> float:
        g = self.gains
        return max(g.epsilon, Pi * Pi / g.slope)

    def _layer_slope(self) -> float:
        return self.gains.slope

    def compiled_law(self, task: Constraint, buffers: LoopBuffers, diagnostics):
        return self._joint_law(task, buffers, diagnostics)
