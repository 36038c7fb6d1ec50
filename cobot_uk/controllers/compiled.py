"""What a controller's compiled law is given, and the arithmetic the laws share.

The closed loop's fast path (cobot_uk.simulation.compiled) calls, once per control step,
``law(k, *args)``: a Numba-compiled function of the step index ``k`` and the arguments the
controller chose when the run began (:meth:`Controller.compiled_law`): the run's
:class:`LoopBuffers`, its own gains and state arrays (shared with its Python attributes, so
both paths leave the controller in the same state), and the rows of the log it writes its
diagnostics into. A law writes the torque command into ``buffers.tau`` and row ``k`` of each
diagnostic.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numba
import numpy as np


class LoopBuffers(NamedTuple):
    """The arrays a compiled law reads and writes, fixed for the run.

    ``q_ref``, ``qdot_ref``, ``qddot_ref`` the joint reference at every step (steps, n);
    ``q``, ``qdot`` the measured state, ``M`` (n, n), ``h`` (n,) and ``F`` (n,) the nominal
    model's terms at it (the :class:`~cobot_uk.dynamics.model.RobotState`'s own arrays);
    ``tau`` (n,) the command the law writes (the controller's own buffer, which
    :meth:`~cobot_uk.controllers.base.Controller.compute` returns).
    """

    q_ref: np.ndarray
    qdot_ref: np.ndarray
    qddot_ref: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    M: np.ndarray
    h: np.ndarray
    F: np.ndarray
    tau: np.ndarray


class CompiledLaw(NamedTuple):
    """``law(k, *args)`` is one control step (see the module's docstring)."""

    law: Callable
    args: tuple


def entry_point(dispatcher, args: tuple):
    """``dispatcher``'s compiled entry point for the types of ``args``: a call that skips the
    dispatcher's type resolution (a third of a small kernel's cost), for a hot loop whose
    arguments keep their types (a plain function under ``NUMBA_DISABLE_JIT=1``: itself)."""
    if not hasattr(dispatcher, "compile"):
        return dispatcher
    return dispatcher.compile(tuple(numba.typeof(a) for a in args))


@numba.njit(cache=True, inline="always")
def model_torque(M, acc, h, F, tau):  # pragma: no cover - compiled
    """``tau = M acc + h + F``: the nominal model's torque for the joint acceleration ``acc``."""
    n = acc.shape[0]
    for i in range(n):
        x = 0.0
        for j in range(n):
            x += M[i, j] * acc[j]
        tau[i] = x + h[i] + F[i]


@numba.njit(cache=True, inline="always")
def matvec(M, x, out):  # pragma: no cover - compiled
    """``out = M x`` (M of shape (len(out), len(x)))."""
    for i in range(out.shape[0]):
        s = 0.0
        for j in range(x.shape[0]):
            s += M[i, j] * x[j]
        out[i] = s


@numba.njit(cache=True, inline="always")
def matvec_transposed(A, x, out):  # pragma: no cover - compiled
    """``out = A^T x`` (A of shape (len(x), len(out)))."""
    for j in range(out.shape[0]):
        s = 0.0
        for i in range(x.shape[0]):
            s += A[i, j] * x[i]
        out[j] = s


@numba.njit(cache=True, inline="always")
def sign(x):  # pragma: no cover - compiled
    """``np.sign`` of a float: -1, 0 or 1 (NaN stays NaN)."""
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return x
