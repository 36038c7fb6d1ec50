"""A reference fitted to recorded samples: a quintic spline, continuous to ``qddot``.

:func:`fit_spline` turns samples at irregular times into one piecewise quintic per coordinate;
:class:`RecordedTrajectory` evaluates it (with a time scale) through the Trajectory interface.

Two fits (``cutoff_hz``):

- ``cutoff_hz > 0`` (the default, for logged data: noisy and irregular): a penalised quintic
  B-spline (a P-spline, Eilers and Marx 1996) on knots ``1 / resample_hz`` apart, fitted by
  least squares to the positions, and to the velocities and accelerations where given
  (weighted by ``tau = 1 / (2 pi cutoff_hz)`` and ``tau^2``, so that each is in radians), with a
  third-difference penalty on the coefficients. The penalty is set so that, fitted to
  positions alone, a sine of frequency ``cutoff_hz`` comes out at about half its amplitude
  (45 %): the smoother's gain is about ``1 / (1 + (f / cutoff_hz)^6)``, flat below the cutoff
  and falling 36 dB per octave above it (8 Hz at a 4 Hz cutoff: 0.9 %). Given velocities add
  rows the penalty does not see, so less is smoothed away: 62 % at the cutoff, 4.5 % at twice
  it (docs/recorded.md).
- ``cutoff_hz = 0`` (for clean exports from a planner): the spline passes through every sample.
  Positions alone: the quintic interpolating spline (``make_interp_spline``, k = 5). With
  velocities: the quintic Hermite spline through the positions, velocities and accelerations
  (``BPoly.from_derivatives``); accelerations not given are the derivative of the cubic spline
  through the velocities.

Either way ``q``, ``qdot`` and ``qddot`` are continuous (the P-spline's up to the fourth
derivative), as ``c = db/dt`` of the UK constraint needs.

The P-spline is corrected at its two ends (:func:`_padded`): alone, its penalty pulls each end
toward a quadratic and so bends the speed and acceleration of a file that starts or stops
moving; each end is padded with samples extrapolated from a local least-squares quartic.
"""

from __future__ import annotations

import bisect
import math
from typing import NamedTuple

import numpy as np
from scipy import sparse
from scipy.interpolate import BPoly, BSpline, CubicSpline, make_interp_spline
from scipy.sparse.linalg import splu

from cobot_uk import validation as v
from cobot_uk.errors import InvalidParameterError
from cobot_uk.trajectories.base import Trajectory, TrajectoryPoint

DEGREE = 5  # quintic pieces: q, qdot, qddot continuous (and more, for the P-spline)
PENALTY_ORDER = 3
MIN_SAMPLES = DEGREE + 1
KNOTS_PER_CUTOFF = 10.0  # default resample_hz = 10 cutoff_hz
# what a recorded task's samples carry (check_smoothing): knots at most ten times their rate,
# a cutoff period at most ten times their span
MAX_KNOTS_PER_SAMPLE = 10
MAX_PERIOD_SPANS = 10
SMOOTHING_TOLERANCE = 1e-6  # relative, on those bounds
SMOOTHING_NAMES = ("cutoff_hz", "resample_hz")
# the P-spline's end correction (see _padded): a quartic fitted over the last 0.75 cutoff
# period of samples at each end, extrapolated one cutoff period beyond it
END_DEGREE = 4
END_WINDOW_PERIODS = 0.75
END_PAD_PERIODS = 1.0


class Piecewise(NamedTuple):
    """Piecewise polynomials of degree 5: ``f(x) = sum_m coef[i, m] (x - breaks[i])^m`` on
    ``[breaks[i], breaks[i+1]]``; ``coef`` (pieces, 6, n)."""

    breaks: np.ndarray
    coef: np.ndarray


def _to_piecewise(spline, breaks: np.ndarray) -> Piecewise:
    """Local power coefficients of a scipy spline of degree <= 5 on ``breaks``."""
    left = breaks[:-1]
    coef = np.stack(
        [
            np.asarray(spline.derivative(m)(left) if m else spline(left)) / math.factorial(m)
            for m in range(DEGREE + 1)
        ],
        axis=1,
    )
    return Piecewise(breaks.copy(), coef.reshape(len(left), DEGREE + 1, -1))


def default_resample_hz(cutoff_hz: float) -> float:
    """Ten knots to a cutoff period (sparse samples too: the penalty bridges them)."""
    return KNOTS_PER_CUTOFF * cutoff_hz


def sampling_rate_hz(times) -> float:
    """The samples' rate [Hz]: one over their median spacing (irregular samples too)."""
    return 1.0 / float(np.median(np.diff(np.asarray(times, dtype=float))))


def _rounded(x: float, up: bool) -> str:
    """``x`` to four significant digits, rounded toward the side that is allowed (within the
    checks' tolerance: 50 Hz, not 49.99, for samples 10 ms apart as written to six decimals)."""
    if not (math.isfinite(x) and x > 0.0):
        return f"{x:.4g}"
    x *= 1.0 - SMOOTHING_TOLERANCE if up else 1.0 + SMOOTHING_TOLERANCE
    scale = 10.0 ** (math.floor(math.log10(x)) - 3)
    return f"{(math.ceil(x / scale) if up else math.floor(x / scale)) * scale:.4g}"


def check_smoothing(
    times, cutoff_hz: float, resample_hz: float = 0.0, names: tuple[str, str] = SMOOTHING_NAMES
) -> None:
    """Refuse a smoothing that a file's samples at ``times`` [s] cannot carry (what a recorded
    task checks before its fit; :func:`fit_spline` itself also takes sparse samples): a cutoff
    above their Nyquist frequency (half their rate: nothing above it is in the samples to
    smooth away, and the knots, ten to a cutoff period, would outnumber the samples five to
    one and more), one whose period is more than ``MAX_PERIOD_SPANS`` times the samples' span
    (it smooths them all into one curve, and pads each end with a period of samples), and
    knots (``resample_hz``) more than ``MAX_KNOTS_PER_SAMPLE`` to a sample. ``names``: the
    cutoff's and the knots' rate's names where the caller took them (a flag, a scenario key).
    ``cutoff_hz = 0`` (through every sample) is always carried."""
    if cutoff_hz == 0.0:
        return
    rate = sampling_rate_hz(times)
    span = float(times[-1] - times[0])
    carried = (f"the samples' rate is {rate:.4g} Hz, a median {1e3 / rate:.3g} ms apart, over "
               f"{span:.4g} s")  # fmt: skip
    slack = 1.0 + SMOOTHING_TOLERANCE  # times written to a few decimals: 10 ms is 100 Hz
    if cutoff_hz > rate / 2.0 * slack:
        raise InvalidParameterError(
            f"{names[0]} = {cutoff_hz:g} Hz is above the samples' Nyquist frequency "
            f"{rate / 2.0:.4g} Hz ({carried}): nothing above it is in the samples to smooth "
            f"away; give at most {_rounded(rate / 2.0, up=False)} Hz, or 0 to pass through "
            "every sample"
        )
    if cutoff_hz * span * MAX_PERIOD_SPANS * slack < 1.0:
        raise InvalidParameterError(
            f"{names[0]} = {cutoff_hz:g} Hz has a period of {1.0 / cutoff_hz:.4g} s, more than "
            f"{MAX_PERIOD_SPANS} times the samples' span ({carried}): it would smooth them all "
            f"into one curve; give at least {_rounded(1.0 / (MAX_PERIOD_SPANS * span), up=True)} Hz"
        )
    if resample_hz > MAX_KNOTS_PER_SAMPLE * rate * slack:
        raise InvalidParameterError(
            f"{names[1]} = {resample_hz:g} Hz puts more than {MAX_KNOTS_PER_SAMPLE} knots to a "
            f"sample ({carried}): give at most {_rounded(MAX_KNOTS_PER_SAMPLE * rate, up=False)} "
            "Hz, or 0 for ten knots to a cutoff period"
        )


def _end_fit(times, values, derivs, t_end: float, window: float, tau: float) -> np.ndarray:
    """Coefficients (END_DEGREE + 1, n) of the least-squares polynomial in ``s = t - t_end``
    through the samples within ``window`` of ``t_end`` (at least END_DEGREE + 2 of them), fitted
    to the positions and, where given, the derivatives (weighted as in the P-spline)."""
    d = np.abs(times - t_end)
    near = d <= window
    if near.sum() < END_DEGREE + 2:
        near = d <= np.sort(d)[min(END_DEGREE + 1, len(d) - 1)]
    s = times[near] - t_end
    scale = max(float(np.abs(s).max()), 1e-12)  # conditioning: powers of s / scale
    u = s / scale
    powers = np.arange(END_DEGREE + 1)
    rows, rhs = [u[:, None] ** powers], [values[near]]
    for order, given in enumerate(derivs, start=1):
        if given is not None:
            fact = np.array([math.perm(m, order) for m in powers], dtype=float)
            design = fact * u[:, None] ** np.maximum(powers - order, 0) / scale**order
            rows.append(tau**order * design)
            rhs.append(tau**order * given[near])
    coef = np.linalg.lstsq(np.vstack(rows), np.vstack(rhs), rcond=None)[0]
    return coef / scale ** powers[:, None]


def _extrapolate(coef: np.ndarray, s: np.ndarray, order: int) -> np.ndarray:
    out = np.zeros((len(s), coef.shape[1]))
    for m in range(order, len(coef)):
        out += np.outer(math.perm(m, order) * s ** (m - order), coef[m])
    return out


def _padded(times, values, derivs, cutoff_hz: float, spacing: float):
    """The samples with ``END_PAD_PERIODS / cutoff_hz`` more at each end, ``spacing`` apart,
    extrapolated (positions, and derivatives where given) from :func:`_end_fit`."""
    tau = 1.0 / (2.0 * math.pi * cutoff_hz)
    pad, window = END_PAD_PERIODS / cutoff_hz, END_WINDOW_PERIODS / cutoff_hz
    count = max(1, math.ceil(pad / spacing - 1e-9))
    parts = []
    for t_end, sign in ((float(times[0]), -1.0), (float(times[-1]), 1.0)):
        coef = _end_fit(times, values, derivs, t_end, window, tau)
        s = sign * spacing * np.arange(1, count + 1)
        parts.append(
            (
                t_end + s,
                _extrapolate(coef, s, 0),
                [None if g is None else _extrapolate(coef, s, o) for o, g in enumerate(derivs, 1)],
            )
        )
    (tl, vl, dl), (tr, vr, dr) = parts
    order = slice(None, None, -1)  # the left padding, increasing in time
    t = np.concatenate([tl[order], times, tr])
    y = np.concatenate([vl[order], values, vr])
    d = tuple(
        None if g is None else np.concatenate([a[order], g, b])
        for g, a, b in zip(derivs, dl, dr, strict=True)
    )
    return t, y, d, count


def _pspline(times, values, derivs, cutoff_hz: float, resample_hz: float) -> Piecewise:
    t0, t1 = float(times[0]), float(times[-1])
    pieces = max(1, math.ceil((t1 - t0) * resample_hz - 1e-9))
    h = (t1 - t0) / pieces
    density = len(times) / pieces  # samples per knot interval
    # the end correction: samples extrapolated beyond each end, at the samples' mean spacing,
    # so that the penalty's pull toward a quadratic falls outside the samples' span
    times, values, derivs, count = _padded(
        times, values, derivs, cutoff_hz, (t1 - t0) / (len(times) - 1)
    )
    extra = math.ceil((times[count] - times[0]) / h - 1e-9)  # knot intervals before t0
    # where the padding ends on a knot, rounding may leave its last sample outside the knots
    while t0 + h * -extra > times[0] or t0 + h * (pieces + extra) < times[-1]:
        extra += 1
    k = DEGREE
    knots = t0 + h * np.arange(-extra - k, pieces + extra + k + 1)
    first = k + extra
    knots[first], knots[first + pieces] = t0, t1  # the samples' span exactly
    count = pieces + 2 * extra + k  # coefficients
    basis = BSpline.design_matrix(times, knots, k).tocsr()
    rows, rhs = [basis], [values]
    tau = 1.0 / (2.0 * math.pi * cutoff_hz)
    low, degree, diff = knots, k, sparse.identity(count, format="csr")
    for order, given in enumerate(derivs, start=1):  # f': B-splines of one degree less
        size = diff.shape[0]
        scale = degree / (low[degree + 1 : degree + size] - low[1:size])
        step = sparse.diags([-scale, scale], [0, 1], shape=(size - 1, size))
        diff, low, degree = (step @ diff).tocsr(), low[1:-1], degree - 1
        if given is not None:
            design = BSpline.design_matrix(times, low, degree).tocsr()
            rows.append(tau**order * (design @ diff))
            rhs.append(tau**order * given)
    X = sparse.vstack(rows).tocsr()
    Y = np.vstack(rhs)
    D = sparse.identity(count, format="csr")
    for _ in range(PENALTY_ORDER):
        D = (D[1:] - D[:-1]).tocsr()
    lam = density / (2.0 * math.sin(math.pi * min(cutoff_hz * h, 0.5))) ** (2 * PENALTY_ORDER)
    system = (X.T @ X + lam * (D.T @ D)).tocsc()
    coef = splu(system).solve(np.asarray(X.T @ Y))
    return _to_piecewise(BSpline(knots, coef, k), knots[first : first + pieces + 1])


def _interpolate(times, values, derivs) -> Piecewise:
    qdot, qddot = derivs
    if qdot is None:
        return _to_piecewise(make_interp_spline(times, values, k=DEGREE), times)
    if qddot is None:
        qddot = CubicSpline(times, qdot).derivative()(times)
    coef = []
    for j in range(values.shape[1]):
        y = np.column_stack([values[:, j], qdot[:, j], qddot[:, j]])
        coef.append(_to_piecewise(BPoly.from_derivatives(times, y), times).coef[:, :, 0])
    return Piecewise(times.copy(), np.stack(coef, axis=2))


def fit_spline(
    times, values, qdot=None, qddot=None, *, cutoff_hz: float = 4.0, resample_hz: float = 0.0
) -> Piecewise:
    """A quintic spline through (or near) samples at strictly increasing ``times`` [s].

    ``values`` (N, n); ``qdot``, ``qddot`` (N, n) or None: the samples' derivatives where
    recorded. ``cutoff_hz``: the smoothing (0: pass through every sample); ``resample_hz``: the
    knots' rate when smoothing (0: ten times the cutoff). A recorded task checks them against
    its file's samples first (:func:`check_smoothing`).
    """
    times = v.vector("times", times)
    values = np.array(values, dtype=float).reshape(len(times), -1)
    if len(times) < MIN_SAMPLES:
        raise InvalidParameterError(
            f"{len(times)} samples are too few to fit a quintic spline (at least {MIN_SAMPLES})"
        )
    if np.any(np.diff(times) <= 0):
        raise InvalidParameterError("times must be strictly increasing")
    derivs = tuple(
        None if d is None else np.array(d, float).reshape(values.shape) for d in (qdot, qddot)
    )
    cutoff_hz = v.nonnegative("cutoff_hz", cutoff_hz)
    if cutoff_hz == 0.0:
        return _interpolate(times, values, derivs)
    resample_hz = v.nonnegative("resample_hz", resample_hz) or default_resample_hz(cutoff_hz)
    if resample_hz < 2.0 * cutoff_hz:
        raise InvalidParameterError(
            f"resample_hz = {resample_hz:g} Hz cannot carry cutoff_hz = {cutoff_hz:g} Hz "
            "(at least twice the cutoff)"
        )
    return _pspline(times, values, derivs, cutoff_hz, resample_hz)


class RecordedTrajectory(Trajectory):
    """A fitted spline (:func:`fit_spline`) as a reference, played ``time_scale`` times slower.

    ``q_d(t) = f(t / time_scale)`` for ``0 <= t <= duration`` [s], with ``f`` starting at the
    first sample (its time taken as 0); before 0 and after the end it holds the first / last
    position at rest. ``duration = time_scale (t_last - t_first)``.
    """

    def __init__(self, spline: Piecewise, time_scale: float = 1.0):
        breaks, coef = np.asarray(spline.breaks, float), np.asarray(spline.coef, float)
        if coef.ndim != 3 or coef.shape[:2] != (len(breaks) - 1, DEGREE + 1):
            raise InvalidParameterError(
                f"coefficients must have shape ({len(breaks) - 1}, {DEGREE + 1}, n), got "
                f"{coef.shape}"
            )
        super().__init__(coef.shape[2])
        self.time_scale = v.positive("time_scale", time_scale)
        self.spline = Piecewise(breaks, coef)
        self._breaks = (breaks - breaks[0]).tolist()
        self._coef = coef
        self.span = self._breaks[-1]
        self.duration = self.span * self.time_scale
        self._first = coef[0, 0].copy()
        s = self.span - self._breaks[-2]
        self._last = sum(coef[-1, m] * s**m for m in range(DEGREE + 1))
        # one (6, 3n) block per piece: the powers of s times it give q, qdot, qddot at once,
        # the time scale folded in (d/dt = d/dx / time_scale)
        m = np.arange(DEGREE + 1)[:, None]
        r = 1.0 / self.time_scale
        d1 = np.zeros_like(coef)
        d1[:, :-1] = coef[:, 1:] * m[1:] * r
        d2 = np.zeros_like(coef)
        d2[:, :-2] = coef[:, 2:] * (m[1:-1] * m[2:]) * r * r
        self._block = np.concatenate([coef, d1, d2], axis=2)
        self._powers = np.zeros(DEGREE + 1)
        self._buf = np.zeros((3, self.n))
        self._flat = self._buf.reshape(-1)
        self._scratch = np.zeros(3 * self.n)
        self._q, self._qd, self._qdd = self._buf  # evaluate()'s buffers: views filled at once

    def _fill(self, t, q, qd, qdd):
        x = t / self.time_scale
        if x < 0.0 or x > self.span:
            q[:] = self._first if x < 0.0 else self._last
            qd[:] = 0.0
            qdd[:] = 0.0
            return
        i = min(bisect.bisect_right(self._breaks, x) - 1, len(self._breaks) - 2)
        s = x - self._breaks[i]
        s2 = s * s
        self._powers[:] = (1.0, s, s2, s2 * s, s2 * s2, s2 * s2 * s)
        if q.base is self._buf:  # evaluate()'s own buffers: filled at once
            np.matmul(self._powers, self._block[i], out=self._flat)
            return
        out = np.matmul(self._powers, self._block[i], out=self._scratch).reshape(3, -1)
        q[:], qd[:], qdd[:] = out  # sample()'s rows, or buffers of another name

    def sample(self, times: np.ndarray) -> TrajectoryPoint:
        """:meth:`_fill` at every time at once (vectorised), arrays (len(times), n)."""
        times = np.asarray(times, dtype=float)
        q, qd, qdd = evaluate_piecewise(self.spline, times, self.time_scale)
        before, after = times < 0.0, times / self.time_scale > self.span
        q[before], q[after] = self._first, self._last
        qd[before | after] = 0.0
        qdd[before | after] = 0.0
        return TrajectoryPoint(q, qd, qdd)

    @property
    def breaks(self) -> np.ndarray:
        """The pieces' joins [s of the reference's own time, from 0], shape (pieces + 1,)."""
        return np.array(self._breaks)


def evaluate_piecewise(spline: Piecewise, x: np.ndarray, time_scale: float = 1.0):
    """``(q, qdot, qddot)``, each (len(x), n), of ``spline`` at the reference's times ``x``
    [s, from 0, played ``time_scale`` times slower], vectorised (for checks and reports)."""
    breaks = spline.breaks - spline.breaks[0]
    u = np.clip(np.asarray(x, dtype=float) / time_scale, 0.0, breaks[-1])
    i = np.clip(np.searchsorted(breaks, u, side="right") - 1, 0, len(breaks) - 2)
    s = (u - breaks[i])[:, None]
    c = spline.coef[i]  # (len(x), 6, n)
    q = sum(c[:, m] * s**m for m in range(DEGREE + 1))
    qd = sum(m * c[:, m] * s ** (m - 1) for m in range(1, DEGREE + 1)) / time_scale
    qdd = sum(m * (m - 1) * c[:, m] * s ** (m - 2) for m in range(2, DEGREE + 1)) / time_scale**2
    return q, qd, qdd
