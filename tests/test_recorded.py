"""Recorded references (task kinds ``file`` and ``ee_file``): the fit's invariants, the file
formats, every bad input with its file, column and row, and a logged-looking Panda trajectory
(irregular samples, measurement noise) tracked in closed loop."""

from __future__ import annotations

import json
import math
import re
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from cobot_uk.analysis import tracking_metrics
from cobot_uk.cli.run_arm import main
from cobot_uk.errors import CobotUKError, InvalidParameterError
from cobot_uk.paths.recorded import recorded_pose
from cobot_uk.robots import load_robot
from cobot_uk.scenario import build_simulation, load_scenario
from cobot_uk.scenario.build import resolve_robot
from cobot_uk.scenario.recorded import ee_reference, reference_report
from cobot_uk.scenario.schema import TaskSpec
from cobot_uk.trajectories.recorded import (
    DEGREE,
    RecordedTrajectory,
    evaluate_piecewise,
    fit_spline,
)
from cobot_uk.trajectories.reference_file import ReferenceFileError, Table, read_table
from cobot_uk.trajectories.samples import joint_samples, pose_samples
from tests.conftest import run_cli

ROOT = Path(__file__).resolve().parents[1]
PANDA = load_robot("panda")
JOINTS = PANDA.joint_names
FAST = ["--controller", "pid", "--no-plots", "--no-animation"]


# ---------------------------------------------------------------- a logged-looking trajectory
def truth(t: np.ndarray):
    """A smooth Panda motion about home (q, qdot), at rest at t = 0."""
    w = 2 * np.pi * np.array([0.25, 0.3, 0.2, 0.35, 0.3, 0.25, 0.4])
    amp = np.array([0.4, 0.25, 0.3, 0.3, 0.3, 0.3, 0.4])
    q = PANDA.home + amp * (1 - np.cos(np.outer(t, w))) / 2
    qd = amp * w * np.sin(np.outer(t, w)) / 2
    return q, qd


def logged(seed: int = 3, duration: float = 4.0, period: float = 0.008, noise: float = 2e-4):
    """Irregular sample times (jitter +-40 %, 3 % dropped), noisy positions and velocities."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration + 1e-9, period)
    t[1:-1] += rng.uniform(-0.4 * period, 0.4 * period, len(t) - 2)
    keep = np.r_[True, rng.uniform(size=len(t) - 2) > 0.03, True]
    t = t[keep]
    q, qd = truth(t)
    return t, q + rng.normal(0, noise, q.shape), qd + rng.normal(0, 5e-3, qd.shape)


def write_csv(path: Path, t, q, qd=None, header=None, offset: float = 100.0) -> Path:
    cols = ["time", *JOINTS] + ([f"{j}_vel" for j in JOINTS] if qd is not None else [])
    data = np.column_stack([t + offset, q] + ([qd] if qd is not None else []))
    lines = [",".join(header or cols)] + [",".join(f"{x:.9g}" for x in row) for row in data]
    path.write_text("\n".join(lines) + "\n")
    return path


def joins(traj: RecordedTrajectory):
    """q, qdot, qddot at every interior join, from the piece on its left and on its right."""
    breaks, coef = traj.spline.breaks, traj.spline.coef
    h = np.diff(breaks)[:-1, None]
    out = []
    for order in range(3):
        m = np.arange(order, DEGREE + 1)
        fact = np.array([math.factorial(k) / math.factorial(k - order) for k in m])
        left = np.einsum("imn,m,im->in", coef[:-1, m], fact, h ** (m - order))
        right = coef[1:, order] * math.factorial(order)
        out.append((left, right))
    return out


# ---------------------------------------------------------------- the fit
@pytest.mark.parametrize("mode", ["smoothed", "smoothed with velocities", "exact", "hermite"])
def test_position_velocity_and_acceleration_are_continuous_at_every_join(mode):
    t, q, qd = logged()
    if mode in ("exact", "hermite"):  # clean samples, as a planner exports them
        t = t[::5]
        q, qd = truth(t)
    fit = fit_spline(t, q, qd if "velocit" in mode or mode == "hermite" else None,
                     cutoff_hz=0.0 if mode in ("exact", "hermite") else 4.0)  # fmt: skip
    traj = RecordedTrajectory(fit)
    assert len(traj.breaks) > 20
    for order, (left, right) in enumerate(joins(traj)):
        scale = max(1.0, float(np.abs(right).max()))
        assert np.abs(left - right).max() < 1e-9 * scale * 10**order, (mode, order)


@pytest.mark.parametrize("seed", range(20))
def test_any_span_and_origin_fits(seed):
    rng = np.random.default_rng(seed)
    t = np.sort(rng.uniform(0.0, rng.uniform(0.5, 30.0), rng.integers(6, 400))) + rng.uniform(
        -1e3, 1e9)  # fmt: skip
    t = np.unique(t)
    if len(t) < 6:
        return
    y = np.column_stack([np.sin(t - t[0]), np.cos(2 * (t - t[0]))])
    for cutoff in (0.0, 4.0):
        traj = RecordedTrajectory(fit_spline(t - t[0], y, cutoff_hz=cutoff))
        assert traj.span == pytest.approx(t[-1] - t[0], abs=1e-9)
        assert np.all(np.isfinite(traj.sample(np.linspace(0, traj.duration, 50)).qddot))


def test_the_smoothed_reference_is_nearer_the_motion_than_the_noisy_samples():
    t, q, qd = logged(noise=1e-3)
    traj = RecordedTrajectory(fit_spline(t, q, qd))
    ref = traj.sample(t)
    q_true, qd_true = truth(t)
    noise = np.sqrt(np.mean((q - q_true) ** 2))
    assert np.sqrt(np.mean((ref.q - q_true) ** 2)) < noise / 3
    assert np.abs(ref.q - q_true).max() < 1e-3  # at most the noise's sigma, anywhere
    assert np.sqrt(np.mean((ref.qdot - qd_true) ** 2)) < 5e-3  # the logged velocity's sigma


def test_the_exact_fits_pass_through_the_samples_and_their_velocities():
    t, _, _ = logged()
    t = t[::4]
    q, qd = truth(t)
    ref = RecordedTrajectory(fit_spline(t, q, cutoff_hz=0.0)).sample(t - t[0])
    assert np.abs(ref.q - q).max() < 1e-12
    ref = RecordedTrajectory(fit_spline(t, q, qd, cutoff_hz=0.0)).sample(t - t[0])
    assert np.abs(ref.q - q).max() < 1e-12 and np.abs(ref.qdot - qd).max() < 1e-9


# The gains of the default 4 Hz smoothing, a unit sine through fit_spline on 4 ms samples, its
# amplitude in the middle of the file (2-8 s of 10 s), as docs/recorded.md and README state:
#                          1 Hz     2 Hz    4 Hz    8 Hz
#   positions only         99.96 %  98.3 %  45.1 %  0.94 %
#   with true velocities   99.97 %  98.6 %  62.1 %  4.53 %
# The velocities' rows (weight tau) add data the penalty does not see, so less is smoothed away.
# The fit is deterministic: the same to 1e-4 with samples 2.5 ms or 10 ms apart (with +-40 %
# jitter, 45.5 / 62.3 % and 2.0 / 6.0 %). The bands allow +-0.02 at 4 Hz (3-4 % of the gain) and
# +-25 % of the 8 Hz one, for a change of solver or rounding, yet do not overlap between the
# two cases, so each figure the docs give is the one the test holds.
GAINS = {False: {1.0: 0.9996, 4.0: 0.4506, 8.0: 0.0094},
         True: {1.0: 0.9997, 4.0: 0.6212, 8.0: 0.0453}}  # fmt: skip


@pytest.mark.parametrize("given_velocities", [False, True])
def test_the_cutoff_keeps_slow_motion_and_removes_fast_noise(given_velocities):
    t = np.arange(0.0, 10.0, 0.004)

    def gain(f):
        w = 2 * np.pi * f
        qd = w * np.cos(w * t) if given_velocities else None
        traj = RecordedTrajectory(fit_spline(t, np.sin(w * t), qd, cutoff_hz=4.0))
        return np.abs(traj.sample(t[500:2000]).q).max()

    want = GAINS[given_velocities]
    assert gain(1.0) == pytest.approx(want[1.0], abs=5e-4)
    assert gain(4.0) == pytest.approx(want[4.0], abs=0.02)
    assert gain(8.0) == pytest.approx(want[8.0], rel=0.25)


def _sine(f: float, phase: float, t: np.ndarray, amp: float = 0.3):
    w = 2 * np.pi * f
    return amp * np.sin(w * t + phase), amp * w * np.cos(w * t + phase), -amp * w * w * np.sin(
        w * t + phase)  # fmt: skip


def _near_the_ends(t_last: float) -> np.ndarray:
    return np.r_[np.linspace(0.0, 0.06, 25), t_last - np.linspace(0.0, 0.06, 25)]


# The end correction (recorded.py, _padded) extrapolates a quartic fitted over the last 0.75
# cutoff period (0.19 s at 4 Hz), so its error at the ends grows with the motion's frequency
# as a Taylor remainder would. Measured (2.5 ms jittered samples, 12 phases, with and without
# velocities, within 60 ms of either end), as a fraction of the amplitude of q, qdot, qddot:
# 1 Hz: 0.13 %, 0.65 %, 2.1 %; 2 Hz: 1.7 %, 4.1 %, 17 %. The tolerances are about twice that.
# Without the correction (the penalty pulls each end toward a quadratic) 1 Hz gave 1.5 %,
# 12 %, 48 %, and the 1.6 Hz repro 3.82 rad/s for 3.02 and -22 rad/s^2 for 0.
END_TOLERANCE = {1.0: (0.003, 0.015, 0.05), 2.0: (0.035, 0.08, 0.3)}


@pytest.mark.parametrize("f", [0.5, 1.0, 1.6, 2.0])
@pytest.mark.parametrize("given_velocities", [False, True])
def test_the_smoothed_fit_keeps_a_motion_that_starts_and_ends_moving(f, given_velocities):
    rng = np.random.default_rng(7)
    t = np.arange(0.0, 2.13, 2.5e-3)  # not a whole number of periods: ends mid-motion
    t[1:-1] += rng.uniform(-1e-3, 1e-3, len(t) - 2)
    tol = END_TOLERANCE[1.0 if f <= 1.0 else 2.0]
    x = _near_the_ends(t[-1])
    w = 2 * np.pi * f
    for phase in np.linspace(0.0, 2 * np.pi, 6, endpoint=False):
        q, qd, _ = _sine(f, phase, t)
        fit = fit_spline(t, q, qd if given_velocities else None)
        for order, (got, want) in enumerate(
            zip(evaluate_piecewise(fit, x), _sine(f, phase, x), strict=True)
        ):
            err = np.abs(got[:, 0] - want).max() / (0.3 * w**order)
            assert err < tol[order], (f, phase, order, err)


# Given velocities are fitted too (weight tau): near the ends, where the positions are seen from
# one side only, they pin the slope. Measured (the noisy cases below, within 60 ms of an end),
# the largest velocity error without velocities over that with them: 2.0-5.0 with the true
# velocities, 2.1-7.9 with velocities of 5e-3 rad/s noise (as logged). Required: 1.5.
@pytest.mark.parametrize("f", [1.0, 1.6])
@pytest.mark.parametrize("velocity_noise", [0.0, 5e-3])
def test_given_velocities_bring_the_fit_nearer_the_true_velocity_at_the_ends(f, velocity_noise):
    for seed in range(4):
        rng = np.random.default_rng(seed)
        t = np.arange(0.0, 3.07, 4e-3)
        t[1:-1] += rng.uniform(-1.6e-3, 1.6e-3, len(t) - 2)
        phase = rng.uniform(0.0, 2 * np.pi)
        q, qd, _ = _sine(f, phase, t)
        q = q + rng.normal(0.0, 2e-4, len(t))
        qd = qd + rng.normal(0.0, velocity_noise, len(t))
        ends = _near_the_ends(t[-1])
        want = _sine(f, phase, ends)[1]
        without = np.abs(evaluate_piecewise(fit_spline(t, q), ends)[1][:, 0] - want).max()
        given = np.abs(evaluate_piecewise(fit_spline(t, q, qd), ends)[1][:, 0] - want).max()
        assert given < without / 1.5, (f, seed, without, given)


@pytest.mark.parametrize("span", [1.2, 0.7, 2.3, 6.0])
def test_a_padding_that_ends_on_a_knot_fits(span):
    # 100 Hz samples over 1.2 s: the padding (25 samples, 0.25 s) ended on the tenth knot
    # interval before t = 0, and rounding put its first sample outside the knots (a ValueError)
    t = np.linspace(0.0, span, round(span / 0.01) + 1)
    fit = fit_spline(t, np.column_stack([np.sin(t), np.cos(t)]))
    np.testing.assert_allclose(evaluate_piecewise(fit, t)[0][:, 0], np.sin(t), atol=1e-4)


def test_the_repro_of_the_end_effect_is_fixed():
    t = np.arange(0.0, 2.0 + 1e-9, 2.5e-3)
    _, qd, qdd = evaluate_piecewise(fit_spline(t, 0.3 * np.sin(2 * np.pi * 1.6 * t)), [0.0])
    assert qd[0, 0] == pytest.approx(0.3 * 2 * np.pi * 1.6, abs=0.1)  # 3.07 for 3.02 (was 3.82)
    assert abs(qdd[0, 0]) < 3.0  # 1.45 for 0 (was -22), of an amplitude of 30 rad/s^2


# With noise the ends are estimated from one side only: the correction's quartic, fitted to
# 0.19 s of samples, passes more of the noise on than the interior's two-sided smoothing does.
# Measured (8 seeds, 1 and 1.6 Hz, noise 2e-4 rad, 4 ms jittered samples), the largest error
# within 60 ms of an end over the largest in the interior: q 4.2, qdot 29, qddot 52 (without the
# correction 44, 247, 348 at 1 Hz: the bias dominated). The factors allowed are about 1.5 times.
@pytest.mark.parametrize("f", [1.0, 1.6])
def test_with_noise_the_ends_are_not_much_worse_than_the_interior(f):
    for seed in range(4):
        rng = np.random.default_rng(seed)
        t = np.arange(0.0, 3.07, 4e-3)
        t[1:-1] += rng.uniform(-1.6e-3, 1.6e-3, len(t) - 2)
        phase = rng.uniform(0.0, 2 * np.pi)
        fit = fit_spline(t, _sine(f, phase, t)[0] + rng.normal(0.0, 2e-4, len(t)))
        ends, inner = _near_the_ends(t[-1]), np.linspace(0.5, t[-1] - 0.5, 600)
        for order, factor in enumerate((6.0, 45.0, 80.0)):
            end = np.abs(evaluate_piecewise(fit, ends)[order][:, 0] - _sine(f, phase, ends)[order])
            mid = np.abs(
                evaluate_piecewise(fit, inner)[order][:, 0] - _sine(f, phase, inner)[order]
            )
            assert end.max() < factor * mid.max(), (f, seed, order, end.max() / mid.max())


def test_time_scale_stretches_time_and_scales_the_derivatives():
    t, q, qd = logged()
    fit = fit_spline(t, q, qd)
    one, two = RecordedTrajectory(fit), RecordedTrajectory(fit, 2.0)
    assert two.duration == pytest.approx(2 * one.duration)
    a, b = one.sample(np.array([1.3])), two.sample(np.array([2.6]))
    np.testing.assert_allclose(b.q, a.q, atol=1e-12)
    np.testing.assert_allclose(b.qdot, a.qdot / 2, atol=1e-12)
    np.testing.assert_allclose(b.qddot, a.qddot / 4, atol=1e-12)
    h = 1e-5  # and they are its derivatives
    fd = (two.sample(np.array([2.6 + h])).q - two.sample(np.array([2.6 - h])).q) / (2 * h)
    np.testing.assert_allclose(fd, b.qdot, atol=1e-7)


def test_evaluate_matches_sample_and_the_vectorised_form_and_holds_after_the_end():
    t, q, qd = logged()
    traj = RecordedTrajectory(fit_spline(t, q, qd), 1.5)
    times = np.sort(np.random.default_rng(0).uniform(0, traj.duration, 50))
    batch = traj.sample(times)
    vec = evaluate_piecewise(traj.spline, times, 1.5)
    for k, x in enumerate(times):
        point = traj.evaluate(float(x))
        for a, b, c in zip(point, batch, vec, strict=True):
            np.testing.assert_allclose(a, b[k], atol=1e-12)
            np.testing.assert_allclose(a, c[k], atol=1e-9)
    first = traj.evaluate(0.0).q.copy()
    traj.sample(times)  # sample() must not disturb what evaluate() hands out
    np.testing.assert_array_equal(traj.evaluate(0.0).q, first)
    end = traj.evaluate(traj.duration + 1.0)
    np.testing.assert_allclose(end.q, traj.sample(np.array([traj.duration])).q[0], atol=1e-12)
    assert not end.qdot.any() and not end.qddot.any()


def test_the_orientation_rates_are_the_derivatives_of_the_rotation():
    import pinocchio as pin

    t = np.linspace(0.0, 3.0, 400)
    angle = 0.6 * np.sin(2 * np.pi * 0.3 * t)
    axis = np.array([0.2, -0.5, 0.8]) / np.linalg.norm([0.2, -0.5, 0.8])
    quat = np.column_stack([np.cos(angle / 2), np.outer(np.sin(angle / 2), axis)])
    quat[::2] *= -1  # the file's signs flip from row to row: the same rotations
    columns = {"time": t, "x": np.full(len(t), 0.3), "y": np.zeros(len(t)),
               "z": np.full(len(t), 0.5)}  # fmt: skip
    columns.update(zip(("qw", "qx", "qy", "qz"), quat.T, strict=True))
    samples = pose_samples(Table("flips.csv", columns))  # the library makes them continuous
    assert np.all(np.sum(samples.values[1:, 3:] * samples.values[:-1, 3:], axis=1) > 0.9)
    _, target = recorded_pose(samples, cutoff_hz=4.0)
    h = 1e-5
    for x in (0.4, 1.1, 2.5):
        p, plus, minus = target.evaluate(x), target.evaluate(x + h), target.evaluate(x - h)
        W = (plus.R - minus.R) / (2 * h) @ p.R.T
        np.testing.assert_allclose([W[2, 1], W[0, 2], W[1, 0]], p.omega, atol=1e-7)
        np.testing.assert_allclose((plus.omega - minus.omega) / (2 * h), p.omegadot, atol=1e-5)
        np.testing.assert_allclose(p.R, pin.exp3(axis * 0.6 * np.sin(2 * np.pi * 0.3 * x)),
                                   atol=1e-4)  # fmt: skip


# ---------------------------------------------------------------- formats
def test_csv_npz_and_parquet_give_the_same_samples(tmp_path):
    t, q, qd = logged()
    a = joint_samples(read_table(write_csv(tmp_path / "a.csv", t, q, qd)), JOINTS)
    cols = {"time": t, **{j: q[:, k] for k, j in enumerate(JOINTS)},
            **{f"{j}_vel": qd[:, k] for k, j in enumerate(JOINTS)}}  # fmt: skip
    np.savez(tmp_path / "b.npz", **cols)
    np.savez(tmp_path / "c.npz", time=t, q=q, qdot=qd, joints=np.array(JOINTS))
    np.savez(tmp_path / "d.npz", time=t, q=q, qdot=qd)  # columns in the arm's order
    np.savez(tmp_path / "f.npz", time=t, q=q, qdot=qd, joints=np.array(JOINTS, dtype="S"))
    others = ["b.npz", "c.npz", "d.npz", "f.npz"]  # f: the names as bytes (h5py, MATLAB)
    if _has_pyarrow():
        import pyarrow as pa
        import pyarrow.parquet as pq

        pq.write_table(pa.table(cols), tmp_path / "e.parquet")
        others.append("e.parquet")
    for name in others:
        b = joint_samples(read_table(tmp_path / name), JOINTS)
        np.testing.assert_allclose(b.values, a.values, atol=1e-8)
        np.testing.assert_allclose(b.qdot, a.qdot, atol=1e-8)
        np.testing.assert_allclose(b.time, a.time, atol=1e-6)


def _has_pyarrow() -> bool:
    try:
        import pyarrow.parquet  # noqa: F401
    except ImportError:
        return False
    return True


def test_parquet_without_pyarrow_says_how_to_install_it(tmp_path, monkeypatch):
    path = tmp_path / "log.parquet"
    path.write_bytes(b"PAR1 not really")
    monkeypatch.setitem(sys.modules, "pyarrow.parquet", None)
    monkeypatch.setitem(sys.modules, "pyarrow", None)
    with pytest.raises(ReferenceFileError, match=r"needs pyarrow.*pip install pyarrow"):
        read_table(path)


def test_degrees_are_accepted_when_the_task_says_so(tmp_path):
    t, q, _ = logged()
    deg = joint_samples(read_table(write_csv(tmp_path / "deg.csv", t, np.rad2deg(q))), JOINTS,
                        angle_unit="deg")  # fmt: skip
    np.testing.assert_allclose(deg.values, q, atol=1e-9)


def test_a_csv_with_a_byte_order_mark_reads_as_without(tmp_path):
    t, q, _ = logged()
    plain = write_csv(tmp_path / "plain.csv", t, q)
    bom = tmp_path / "bom.csv"  # Excel's "CSV UTF-8" and many Windows tools write one
    bom.write_bytes(b"\xef\xbb\xbf" + plain.read_bytes())
    a, b = read_table(plain), read_table(bom)
    assert list(b.columns) == list(a.columns) == ["time", *JOINTS]
    np.testing.assert_array_equal(b.columns["time"], a.columns["time"])


# ---------------------------------------------------------------- bad input
def _csv_text(rows, header=None):
    header = header or ["time", *JOINTS]
    return "\n".join([",".join(header)] + [",".join(str(x) for x in r) for r in rows]) + "\n"


def _good_rows(n=40, dt=0.01):
    t = np.arange(n) * dt
    q, _ = truth(t)
    return [[f"{x:.6f}" for x in [ti, *qi]] for ti, qi in zip(t, q, strict=True)]


def _with(rows, row, col, value):
    rows = [list(r) for r in rows]
    rows[row][col] = value
    return rows


def _npz_six(path):
    t = np.arange(40) * 0.01
    np.savez(path, time=t, q=truth(t)[0][:, :6])


def _fast_acc(path):
    """Joint 2 at 0.5 rad/s at most but 9 rad/s^2 (beyond its 7.5)."""
    t = np.arange(0.0, 1.0, 0.002)
    q = np.tile(PANDA.home, (len(t), 1))
    q[:, 1] += 0.5 / 18 * (1 - np.cos(18 * t))
    write_csv(path, t, q, offset=0.0)


BAD = [
    ("time not increasing", _with(_good_rows(), 7, 0, "0.05"), ("time", "row 8 (line 9)",
                                                                 "strictly increasing")),
    ("NaN", _with(_good_rows(), 12, 3, "nan"), ("'panda_joint3'", "row 13 (line 14)", "finite")),
    ("inf", _with(_good_rows(), 5, 7, "inf"), ("'panda_joint7'", "row 6", "finite")),
    ("not a number", _with(_good_rows(), 4, 2, "abc"), ("'panda_joint2'", "row 5", "not a number")),
    ("missing joint", [r[:-1] for r in _good_rows()], ("'panda_joint7'",
                                                        "missing: the joints of 'panda' are")),
    ("unknown column", [[*r, "1"] for r in _good_rows()], ("'gripper'",
                                                           "unknown column for the joints of")),
    ("beyond joint limits", _with(_good_rows(), 9, 4, "0.5"), ("'panda_joint4'", "row 10",
                                                               "beyond the joint's limits")),
    ("degrees", [[r[0], *(f"{float(x) * 57.3:.3f}" for x in r[1:])] for r in _good_rows()],
     ("'panda_joint2'", "row 1", "looks like degrees")),
    ("too short", _good_rows()[:3], ("'time'", "too few to interpolate")),
    ("header only", [], ("header and no samples",)),
    ("field count", [*_good_rows()[:5], _good_rows()[5][:4], *_good_rows()[6:]],
     ("row 6 (line 7)", "fields where the header names 8")),
    ("partial velocities", [[*r, "0.0"] for r in _good_rows()],
     ("'panda_joint2_vel'", "missing", "every joint or for none")),
]  # fmt: skip
HEADERS = {"unknown column": ["time", *JOINTS, "gripper"], "missing joint": ["time", *JOINTS[:-1]],
           "partial velocities": ["time", *JOINTS, "panda_joint1_vel"]}  # fmt: skip


def _run(argv, tmp_path, capsys):
    """(exit status, the error lines or else all of stderr, the names made under tmp_path)."""
    code, lines, err, made = run_cli(main, argv, tmp_path, capsys)
    return code, lines or [err], made


@pytest.mark.parametrize(("case", "rows", "expected"), BAD, ids=[b[0] for b in BAD])
def test_each_bad_csv_exits_2_naming_the_file_column_and_row(case, rows, expected, tmp_path,
                                                             capsys, monkeypatch):  # fmt: skip
    monkeypatch.chdir(tmp_path)
    path = tmp_path / "log.csv"
    path.write_text(_csv_text(rows, HEADERS.get(case)))
    code, lines, made = _run(["--task", "file", "--reference", str(path), *FAST, "--out",
                              "out"], tmp_path, capsys)  # fmt: skip
    assert code == 2 and len(lines) == 1, lines
    assert lines[0].startswith(f"error: {path}: "), lines[0]  # no "scenario 'panda_file':"
    for part in expected:
        assert part in lines[0], (part, lines[0])
    assert "'s joints" not in lines[0]
    assert not made  # no output folder, no runs/, no lock


def _columns(n=40, dt=0.01) -> dict:
    """A good joint file's columns: time and the seven joints, ``n`` samples ``dt`` apart."""
    t = np.arange(n) * dt
    q = truth(t)[0]
    return {"time": t, **{j: q[:, k] for k, j in enumerate(JOINTS)}}


def _npz_columns_of_two_lengths(path):
    cols = _columns()
    cols["panda_joint3"] = cols["panda_joint3"][:-1]
    np.savez(path, **cols)


def _npz_q_shorter_than_time(path):
    cols = _columns()
    np.savez(path, time=cols["time"], q=np.column_stack([cols[j] for j in JOINTS])[:30])


def _npy_renamed(path):
    cols = _columns()
    np.save(path.with_suffix(".npy"), np.column_stack(list(cols.values())))
    path.with_suffix(".npy").rename(path)


def _npz_truncated(path):
    np.savez(path, **_columns())
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def _npz_damaged_inside(path):
    """A compressed .npz with bytes of an array's deflated data overwritten (its directory
    intact): read, it fails its CRC or its inflation."""
    np.savez_compressed(path, **_columns(n=4000))
    data = bytearray(path.read_bytes())
    mid = len(data) // 3
    data[mid : mid + 64] = bytes(64)
    path.write_bytes(bytes(data))


def _npz_pickle(path):
    cols = _columns()
    cols["panda_joint1"] = np.array([{"q": x} for x in cols["panda_joint1"]], dtype=object)
    np.savez(path, **cols)  # np.savez pickles an object array; reading it would unpickle


def _npz_joint_names_not_strings(path):
    cols = _columns()
    np.savez(path, time=cols["time"], q=np.column_stack([cols[j] for j in JOINTS]),
             joints=np.arange(7))  # fmt: skip


# a comment written by a Windows tool in Latin-1, on the file's third line
_LINES = _csv_text(_good_rows()).splitlines(keepends=True)
_LATIN1 = "".join([*_LINES[:2], "# op\xe9rateur: A\n", *_LINES[2:]]).encode("latin-1")


def _csv_of(rows_text: str):
    return lambda p: p.with_suffix(".csv").write_text(rows_text)


OTHER_BAD = [
    ("empty file", lambda p: p.with_suffix(".csv").write_text(""), ".csv", ("the file is empty",)),
    # ---- bad .npz files (issue 19, item 5)
    ("npz columns of two lengths", lambda p: _npz_columns_of_two_lengths(p.with_suffix(".npz")),
     ".npz", ("'panda_joint3'", "has 39 samples where 'time' has 40")),
    ("npz q shorter than time", lambda p: _npz_q_shorter_than_time(p.with_suffix(".npz")), ".npz",
     ("'q'", "has 30 samples (rows) where 'time' has 40")),
    ("npy renamed to npz", lambda p: _npy_renamed(p.with_suffix(".npz")), ".npz",
     ("is a .npy file (one array, as np.save writes it), not an .npz", "np.savez(path, time=")),
    ("npz truncated", lambda p: _npz_truncated(p.with_suffix(".npz")), ".npz",
     ("cannot read it as .npz, the zip is damaged or cut short",)),
    ("npz damaged inside", lambda p: _npz_damaged_inside(p.with_suffix(".npz")), ".npz",
     ("cannot read it as .npz, the zip is damaged or cut short",)),
    ("npz object array", lambda p: _npz_pickle(p.with_suffix(".npz")), ".npz",
     ("'panda_joint1'", "holds Python objects", "never is")),
    ("npz zero bytes", lambda p: p.with_suffix(".npz").write_bytes(b""), ".npz",
     ("the file is empty",)),
    ("npz that is text", lambda p: p.with_suffix(".npz").write_text("time,panda_joint1\n"), ".npz",
     ("is not an .npz file (a zip of .npy arrays",)),
    ("npz joint names not strings", lambda p: _npz_joint_names_not_strings(p.with_suffix(".npz")),
     ".npz", ("'joints'", "must be the 7 joints' names (strings, 1-D), got int64")),
    # ---- the same classes of fault in CSV
    ("csv not UTF-8", lambda p: p.with_suffix(".csv").write_bytes(_LATIN1), ".csv",
     (f"not UTF-8 text: byte {_LATIN1.index(0xE9)} (line 3) is 0xe9", "save it as UTF-8")),
    ("csv a huge number", _csv_of(_csv_text(_with(_good_rows(), 6, 2, "9" * 400))), ".csv",
     ("'panda_joint2'", "row 7 (line 8)", "inf is not a finite number")),
    ("csv 1e999", _csv_of(_csv_text(_with(_good_rows(), 3, 5, "1e999"))), ".csv",
     ("'panda_joint5'", "row 4 (line 5)", "not a finite number")),
    ("csv a NaN time", _csv_of(_csv_text(_with(_good_rows(), 2, 0, "nan"))), ".csv",
     ("'time'", "row 3 (line 4)", "nan is not a finite time")),
    ("csv a long word", _csv_of(_csv_text(_with(_good_rows(), 2, 1, "x" * 5000))), ".csv",
     ("'panda_joint1'", "row 3 (line 4)", "'xxxxxxxxx", "...' is not a number")),
    ("csv a column twice", _csv_of(_csv_text(_good_rows(), ["time", *JOINTS[:-1], JOINTS[2]])),
     ".csv", ("'panda_joint3'", "named more than once (the header's fields 4, 8)")),
    ("csv an empty column name", _csv_of(_csv_text(_good_rows(), ["time", *JOINTS[:-1], " "])),
     ".csv", ("the header's field 8 is empty",)),
    ("csv header only", _csv_of("time," + ",".join(JOINTS) + "\n# nothing logged\n"), ".csv",
     ("the file has a header and no samples",)),
    ("csv a folder", lambda p: p.with_suffix(".csv").mkdir(), ".csv", ("is a directory",)),
    ("csv one sample", _csv_of(_csv_text(_good_rows()[:1])), ".csv",
     ("the recorded samples span less than one control period",)),
    ("six columns for seven joints", lambda p: _npz_six(p.with_suffix(".npz")), ".npz",
     ("'q'", "has 6 columns", "7 joints")),
    ("unknown format", lambda p: p.with_suffix(".xlsx").write_text("x"), ".xlsx",
     ("unknown format '.xlsx'",)),
    ("acceleration beyond the limit", lambda p: _fast_acc(p.with_suffix(".csv")), ".csv",
     ("'panda_joint2'", "row ", "acceleration of", "beyond the joint's limit 7.5",
      "--time-scale")),
    ("time in milliseconds", lambda p: write_csv(p.with_suffix(".csv"), logged()[0] * 1e3,
                                                  logged()[1], offset=0.0), ".csv",
     ("'time'", "row 2 (line 3)", "looks like milliseconds")),
    ("time in nanoseconds", lambda p: write_csv(p.with_suffix(".csv"), logged()[0] * 1e9,
                                                logged()[1], offset=0.0), ".csv",
     ("'time'", "row 2 (line 3)", "nanoseconds")),
    ("a Cartesian file as a joint task", lambda p: p.with_suffix(".csv").write_text(
        "time,x,y,z\n" + "".join(f"{k * 0.01},0.3,0,0.5\n" for k in range(10))), ".csv",
     ("'x'", "ee_file")),
]  # fmt: skip


@pytest.mark.parametrize(("case", "make", "suffix", "expected"), OTHER_BAD,
                         ids=[b[0] for b in OTHER_BAD])  # fmt: skip
def test_other_bad_files_exit_2_naming_the_file_and_where(case, make, suffix, expected, tmp_path,
                                                          capsys, monkeypatch):  # fmt: skip
    monkeypatch.chdir(tmp_path)
    make(tmp_path / "log")
    path = (tmp_path / "log").with_suffix(suffix)
    code, lines, made = _run(["--task", "file", "--reference", str(path), *FAST, "--out",
                              "out"], tmp_path, capsys)  # fmt: skip
    assert code == 2 and len(lines) == 1, lines
    assert lines[0].startswith(f"error: {path}: "), lines[0]
    for part in expected:
        assert part in lines[0], (part, lines[0])
    assert not made


@pytest.mark.skipif(not _has_pyarrow(), reason="needs pyarrow")
@pytest.mark.parametrize(
    ("make", "expected"),
    [
        (lambda p: p.write_bytes(b"PAR1 not really"),
         r"^{p}: cannot read it as Parquet: .*(magic bytes|footer)"),
        (lambda p: _parquet(p, {"time": [0.0, 0.1], "panda_joint1": ["a", "b"]}),
         r"^{p}: column 'panda_joint1': must hold real numbers, got string$"),
        (lambda p: _parquet(p, {"time": [[0.0], [0.1]]}),
         r"^{p}: column 'time': must hold real numbers, got list<element: double>$"),
        (lambda p: _parquet(p, {"time": _timestamps()}),
         r"^{p}: column 'time': must hold real numbers, got timestamp\[ms\] \(a time stamp: "
         r"give the time in seconds"),
        (lambda p: _parquet(p, {"time": [0.0, 0.1], "panda_joint1": [0.0, 0.1]},
                            names=["time", "time"]),
         r"^{p}: column 'time': named more than once \(columns 1, 2\)$"),
    ],
    ids=["not-parquet", "strings", "lists", "time-stamps", "a-column-twice"],
)  # fmt: skip
def test_a_bad_parquet_file_names_its_path_and_column_once(make, expected, tmp_path):
    path = tmp_path / "log.parquet"
    make(path)
    with pytest.raises(ReferenceFileError, match=expected.format(p=re.escape(str(path)))) as err:
        read_table(path)
    assert str(err.value).count(str(path)) == 1, err.value
    assert str(err.value).count("column '") <= 1, err.value


def _parquet(path, columns, names=None):
    import pyarrow as pa
    import pyarrow.parquet as pq

    arrays = [pa.array(v) for v in columns.values()]
    pq.write_table(pa.Table.from_arrays(arrays, names=names or list(columns)), path)


def _timestamps():
    import pyarrow as pa

    return pa.array([0, 100], pa.timestamp("ms"))


def test_a_decimal_parquet_column_reads_as_numbers(tmp_path):
    if not _has_pyarrow():
        pytest.skip("needs pyarrow")
    from decimal import Decimal

    import pyarrow as pa

    _parquet(tmp_path / "d.parquet", {"time": pa.array([Decimal("0.00"), Decimal("0.25")],
                                                       pa.decimal128(5, 2))})  # fmt: skip
    np.testing.assert_array_equal(read_table(tmp_path / "d.parquet").columns["time"], [0, 0.25])


@pytest.mark.parametrize("suffix", [".csv", ".npz", ".parquet"])
def test_a_file_beyond_the_size_bound_is_refused_with_its_size(suffix, tmp_path, monkeypatch):
    from cobot_uk.trajectories import reference_file

    if suffix == ".parquet" and not _has_pyarrow():
        pytest.skip("needs pyarrow")
    cols = _columns(n=2000)
    path = tmp_path / f"log{suffix}"
    if suffix == ".csv":
        path.write_text(_csv_text([[f"{c[k]:.6f}" for c in cols.values()] for k in range(2000)]))
    elif suffix == ".npz":
        np.savez_compressed(path, **cols)  # small on disk: its arrays' size is what counts
    else:
        _parquet(path, {k: list(v) for k, v in cols.items()})
    read_table(path)  # under the bound: read
    monkeypatch.setattr(reference_file, "MAX_FILE_BYTES", 64 * 2**10)
    path.touch()  # another stat: read again, not from the cache
    with pytest.raises(ReferenceFileError, match=rf"^{re.escape(str(path))}: (it|its arrays|its "
                       r"table) holds? 0\.\d+ MiB; a reference file is read whole into memory, and "
                       r"holds at most 0\.0625 MiB"):  # fmt: skip
        read_table(path)


@pytest.mark.parametrize("suffix", [".csv", ".npz"])
def test_an_unreadable_file_is_bad_input_naming_it_once(suffix, tmp_path, monkeypatch):
    from cobot_uk.trajectories import reference_file

    path = tmp_path / f"log{suffix}"
    if suffix == ".csv":
        path.write_text(_csv_text(_good_rows()))
    else:
        np.savez(path, **_columns())

    def refused(file, *args, **kwargs):  # as for a file of another user's, read as root
        raise PermissionError(13, "Permission denied", str(file))

    monkeypatch.setattr(reference_file, "open", refused, raising=False)
    with pytest.raises(ReferenceFileError, match=rf"^{re.escape(str(path))}: cannot read it: "
                       r"Permission denied$"):  # fmt: skip
        read_table(path)


def test_the_shipped_bound_holds_a_long_logged_file():
    from cobot_uk.trajectories.reference_file import MAX_FILE_BYTES

    row = len(",".join(["123.456789"] * 15)) + 1  # time, 7 positions, 7 velocities as text
    assert MAX_FILE_BYTES / row > 1.5e6  # over an hour at 400 Hz, as the message says
    assert MAX_FILE_BYTES / (15 * 8) > 2e6


# ---- a header of many columns (issue 19, item 6)
class _Counted(str):
    """A column name that counts the comparisons and hashes made of it; past ``limit`` it fails
    the test at once (a quadratic check would make ~N^2)."""

    ops = 0
    limit = 0

    def _count(self):
        _Counted.ops += 1
        if _Counted.ops > _Counted.limit:
            raise AssertionError(f"more than {_Counted.limit} comparisons: not linear")

    def __eq__(self, other):
        self._count()
        return str.__eq__(self, other)

    def __hash__(self):
        self._count()
        return str.__hash__(self)


@pytest.mark.parametrize("columns", [20_000, 200_000])
@pytest.mark.parametrize("repeated", [False, True])
def test_the_header_is_checked_in_linear_time(columns, repeated, monkeypatch):
    from cobot_uk.trajectories.reference_file import _check_header

    names = ["time", *(f"c{k}" for k in range(columns - 1))] + ["c7"] * repeated
    header = [_Counted(n) for n in names]
    monkeypatch.setattr(_Counted, "ops", 0)
    monkeypatch.setattr(_Counted, "limit", 6 * len(header))  # a few per column
    if repeated:
        with pytest.raises(ReferenceFileError, match=rf"column 'c7': named more than once \(the "
                           rf"header's fields 9, {columns + 1}\)"):  # fmt: skip
            _check_header("log.csv", header)
    else:
        _check_header("log.csv", header)
    assert _Counted.ops <= 6 * len(header)


def test_a_file_of_200k_columns_is_read_and_refused_at_once(tmp_path):
    path = tmp_path / "wide.csv"
    names = ["time", *JOINTS, *(f"sensor{k}" for k in range(200_000))]
    rows = [",".join(["0.01" if k else "0", *["0.5"] * (len(names) - 1)]).replace(
        "0.01", str(k * 0.01), 1) for k in range(8)]  # fmt: skip
    path.write_text(",".join(names) + "\n" + "\n".join(rows) + "\n")
    table = read_table(path)
    assert len(table.columns) == len(names) and table.rows == 8
    with pytest.raises(ReferenceFileError, match=r"column 'sensor0': unknown column for the joints "
                       r"of 'panda' \(199999 more unknown columns after it\)"):  # fmt: skip
        joint_samples(table, JOINTS, "'panda'")
    path.write_text(path.read_text().replace("sensor199999", "sensor3"))
    with pytest.raises(ReferenceFileError, match=r"column 'sensor3': named more than once \(the "
                       rf"header's fields 12, {len(names)}\)"):  # fmt: skip
        read_table(path)


# ---- the cutoff against the file's sampling (issue 19, item 7)
@pytest.mark.parametrize(
    ("flags", "expected"),
    [
        (["--cutoff", "1e9"], ("the cutoff (--cutoff, task.cutoff_hz) = 1e+09 Hz is above the "
                               "samples' Nyquist frequency 50 Hz", "the samples' rate is 100 Hz",
                               "give at most 50 Hz, or 0")),
        (["--cutoff", "50.01"], ("50.01 Hz is above the samples' Nyquist frequency 50 Hz",)),
        (["--cutoff", "1e-9"], ("1e-09 Hz has a period of 1e+09 s, more than 10 times the "
                                "samples' span", "over 0.39 s", "give at least 0.2565 Hz")),
        (["--set", "task.resample_hz=1e9"], ("task.resample_hz = 1e+09 Hz puts more than 10 "
                                             "knots to a sample", "give at most 1000 Hz")),
    ],
    ids=["1e9", "just-above-nyquist", "1e-9", "resample-1e9"],
)  # fmt: skip
def test_a_cutoff_the_samples_cannot_carry_exits_2_with_their_rate(
    flags, expected, tmp_path, capsys, monkeypatch
):
    monkeypatch.chdir(tmp_path)
    path = tmp_path / "log.csv"
    path.write_text(_csv_text(_good_rows()))  # 40 samples 10 ms apart: 100 Hz
    for task in ("file", "ee_file"):
        if task == "ee_file":
            path.write_text("time,x,y,z\n" + "".join(f"{k * 0.01:.2f},0.3,0,0.5\n"
                                                     for k in range(40)))  # fmt: skip
        code, lines, made = _run(["--task", task, "--reference", str(path), *flags, *FAST,
                                  "--out", "out"], tmp_path, capsys)  # fmt: skip
        assert code == 2 and len(lines) == 1 and not made, lines
        assert lines[0].startswith(f"error: {path}: "), lines[0]
        for part in expected:
            assert part in lines[0], (part, lines[0])


def test_a_scenarios_cutoff_is_bounded_too_and_the_bound_itself_is_carried(tmp_path):
    path = tmp_path / "log.csv"
    path.write_text(_csv_text(_good_rows()))
    (tmp_path / "s.toml").write_text('[robot]\nname = "panda"\n[task]\nkind = "file"\n'
                                     'reference = "log.csv"\ncutoff_hz = 1e6\n')  # fmt: skip
    scenario = load_scenario(tmp_path / "s.toml")
    with pytest.raises(ReferenceFileError, match=r"1e\+06 Hz is above the samples' Nyquist "
                       r"frequency 50 Hz \(the samples' rate is 100 Hz"):  # fmt: skip
        build_simulation(scenario, "pid")
    from cobot_uk.scenario.recorded import joint_reference

    for cutoff in (50.0, 0.2565):  # at the bounds the message gives: fitted
        traj = joint_reference(replace(scenario.task, cutoff_hz=cutoff), PANDA)
        assert traj.span == pytest.approx(0.39)


def test_the_library_fit_still_takes_samples_sparser_than_the_cutoff():
    t = np.linspace(0.0, 30.0, 7)  # 0.2 Hz samples, the default 4 Hz cutoff: the penalty
    fit = fit_spline(t, np.sin(t)[:, None], cutoff_hz=4.0)  # bridges them (no file, no check)
    assert np.all(np.isfinite(fit.coef))


def test_a_speed_beyond_the_limit_after_the_time_scale_names_the_row(tmp_path, capsys,
                                                                     monkeypatch):  # fmt: skip
    monkeypatch.chdir(tmp_path)
    t, q, qd = logged(duration=4.0)
    path = write_csv(tmp_path / "log.csv", t, q, qd)
    code, lines, made = _run(["--task", "file", "--reference", str(path), "--time-scale", "0.1",
                              *FAST, "--out", "out"], tmp_path, capsys)  # fmt: skip
    assert code == 2 and not made
    m = re.search(r"column '(panda_joint\d)', row (\d+) \(line (\d+)\): a speed of ([\d.]+) "
                  r"rad/s \(time scale 0.1\) at t = ([\d.]+) s", lines[0])  # fmt: skip
    assert m, lines[0]
    joint, row, speed, when = m.group(1), int(m.group(2)), float(m.group(4)), float(m.group(5))
    assert int(m.group(3)) == row + 1
    j = JOINTS.index(joint)
    # the row is the sample at or before that moment
    assert t[row - 1] - t[0] <= when / 0.1 + 1e-9 < t[row] - t[0] + 1e-9
    assert speed > (2.175 if j < 4 else 2.61)
    assert "--time-scale" in lines[0]


def test_with_exact_interpolation_the_limit_error_also_suggests_smoothing(tmp_path, capsys,
                                                                          monkeypatch):  # fmt: skip
    monkeypatch.chdir(tmp_path)
    t, q, _ = logged(noise=1e-3)
    path = write_csv(tmp_path / "log.csv", t, q)
    code, lines, made = _run(["--task", "file", "--reference", str(path), "--cutoff", "0",
                              *FAST, "--out", "out"], tmp_path, capsys)  # fmt: skip
    assert code == 2 and not made, lines
    assert "--time-scale" in lines[0] and "--cutoff" in lines[0], lines[0]


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("time,x,y,z\n" + "".join(f"{k * 0.01},300,0,500\n" for k in range(10)),
         ("'x'", "row 1", "looks like millimetres")),
        ("time,x,y,z,qw,qx,qy,qz\n" + "".join(f"{k * 0.01},0.3,0,0.5,0,0.5,0,0\n"
                                              for k in range(10)),
         ("'qw'", "row 1", "unit quaternion")),
        ("time,x,y\n" + "".join(f"{k * 0.01},0.3,0\n" for k in range(10)), ("'z'", "missing")),
        ("time,x,y,z,qw,qx\n" + "".join(f"{k * 0.01},0.3,0,0.5,1,0\n" for k in range(10)),
         ("'qy'", "the quaternion's components qw, qx, qy, qz are given for every component or "
                  "for none")),
        ("time,panda_joint1\n0,0\n0.1,0\n", ("x, y, z", "task kind 'file'")),
    ],
)  # fmt: skip
def test_bad_end_effector_files_exit_2_naming_the_column_and_row(text, expected, tmp_path,
                                                                 capsys, monkeypatch):  # fmt: skip
    monkeypatch.chdir(tmp_path)
    path = tmp_path / "tcp.csv"
    path.write_text(text)
    code, lines, made = _run(["--task", "ee_file", "--reference", str(path), *FAST, "--out",
                              "out"], tmp_path, capsys)  # fmt: skip
    assert code == 2 and len(lines) == 1 and not made, lines
    assert lines[0].startswith(f"error: {path}: "), lines[0]
    for part in expected:
        assert part in lines[0], (part, lines[0])


def _ee_text(x, quaternion=None) -> str:
    head = "time,x,y,z" + (",qw,qx,qy,qz" if quaternion else "")
    rows = [f"{k * 0.01:.3f},{xk:.5f},0,0.4868" + (f",{quaternion}" if quaternion else "")
            for k, xk in enumerate(x)]  # fmt: skip
    return "\n".join([head, *rows]) + "\n"


@pytest.mark.parametrize(
    ("text", "expected"),
    [  # out of reach from row 31 on; a quaternion (x, y, z, w) = (1, 0, 0, 0) labelled qw, ...
        (_ee_text(0.3069 + np.clip((np.arange(100) - 30) / 50, 0, 1) * 0.9),
         ("following the path needs", "metres", "base (world) frame")),
        (_ee_text(np.full(100, 0.3069), "1,0,0,0"),
         ("row 1 (line 2)", "following the path needs", "qw, qx, qy, qz")),
    ],
)  # fmt: skip
def test_a_path_the_arm_cannot_follow_names_the_file_and_row(text, expected, tmp_path, capsys,
                                                             monkeypatch):  # fmt: skip
    monkeypatch.chdir(tmp_path)
    path = tmp_path / "tcp.csv"
    path.write_text(text)
    code, lines, made = _run(["--task", "ee_file", "--reference", str(path), *FAST, "--out",
                              "out"], tmp_path, capsys)  # fmt: skip
    assert code == 2 and len(lines) == 1 and not made, lines
    assert lines[0].startswith(f"error: {path}: "), lines[0]
    for part in expected:
        assert part in lines[0], (part, lines[0])
    assert "size, centre or plane" not in lines[0]
    assert int(re.search(r"row (\d+)", lines[0]).group(1)) >= (31 if "qw" not in text else 1)


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["--task", "file"], "--task file needs --reference PATH"),
        (["--task", "sine", "--time-scale", "2"], "--time-scale applies to recorded tasks"),
        (["--task", "sine", "--reference", "x.csv"], "--reference applies to recorded tasks"),
        (["--task", "file", "--reference", "nothere.csv"], "nothere.csv: no such reference file"),
        (["--task", "ee_file", "--reference", "x.csv", "--size", "0.1"], "applies to the "),
        (["--task", "file", "--reference", "x.csv", "--time-scale", "0"], "--time-scale must be"),
    ],
)
def test_bad_recorded_flags_exit_2(argv, expected, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    write_csv(tmp_path / "x.csv", *logged()[:2])
    code, lines, made = _run([*argv, *FAST, "--out", "out"], tmp_path, capsys)
    assert code == 2 and not made
    assert expected in lines[0], lines


def test_a_file_in_degrees_runs_with_angle_unit_deg_and_is_refused_without(tmp_path, capsys,
                                                                          monkeypatch):  # fmt: skip
    monkeypatch.chdir(tmp_path)
    t, q, qd = logged(duration=1.0)
    path = write_csv(tmp_path / "deg.csv", t, np.rad2deg(q), np.rad2deg(qd))
    argv = ["--task", "file", "--reference", str(path), *FAST]
    code, lines, made = _run([*argv, "--out", "refused"], tmp_path, capsys)
    assert code == 2 and not made, lines
    for part in (str(path), "row 1 (line 2)", "looks like degrees", "--angle-unit deg",
                 "task.angle_unit = 'deg'"):  # fmt: skip
        assert part in lines[0], (part, lines[0])
    assert main([*argv, "--angle-unit", "deg", "--out", "out"]) == 0
    capsys.readouterr()
    scenario = json.loads((tmp_path / "out" / "scenario.json").read_text())
    assert scenario["task"]["angle_unit"] == "deg"
    ref = json.loads((tmp_path / "out" / "reference.json").read_text())  # read as radians
    assert ref["joints"]["panda_joint1"]["speed"] == pytest.approx(np.abs(qd[:, 0]).max(),
                                                                    rel=0.05)  # fmt: skip


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["--task", "file", "--angle-unit", "grad"], "--angle-unit must be rad or deg"),
        (["--task", "file", "--angle-unit", "DEG"], "--angle-unit must be rad or deg"),
        (["--task", "ee_file", "--angle-unit", "deg"], "--angle-unit applies to a joint file"),
        (["--task", "sine", "--angle-unit", "deg"], "--angle-unit applies to a joint file"),
    ],
)
def test_a_bad_angle_unit_flag_exits_2(argv, expected, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    write_csv(tmp_path / "x.csv", *logged()[:2])
    if "sine" not in argv:
        argv = [*argv, "--reference", "x.csv"]
    code, lines, made = _run([*argv, *FAST, "--out", "out"], tmp_path, capsys)
    assert code == 2 and not made
    assert expected in "\n".join(lines), lines


def test_the_scenario_fields_are_checked():
    with pytest.raises(InvalidParameterError, match=r"task\.reference .* goes with task\.kind"):
        TaskSpec(kind="file")
    with pytest.raises(InvalidParameterError, match=r"task\.reference .* goes with task\.kind"):
        TaskSpec(kind="sine", reference="x.csv")
    with pytest.raises(InvalidParameterError, match=r"task\.time_scale must be > 0"):
        TaskSpec(kind="file", reference="x.csv", time_scale=0)
    with pytest.raises(InvalidParameterError, match=r"task\.angle_unit must be 'rad' or 'deg'"):
        TaskSpec(kind="file", reference="x.csv", angle_unit="grad")
    with pytest.raises(InvalidParameterError, match=r"task\.cutoff_hz must be >= 0"):
        TaskSpec(kind="file", reference="x.csv", cutoff_hz=-1)


# ---------------------------------------------------------------- closed loop
@pytest.fixture(scope="module")
def logged_scenario(tmp_path_factory):
    folder = tmp_path_factory.mktemp("logged")
    t, q, qd = logged(duration=4.0)
    write_csv(folder / "log.csv", t, q, qd)
    sine = (ROOT / "scenarios" / "panda_sine.toml").read_text()
    text = sine.replace('kind = "sine"', 'kind = "file"\nreference = "log.csv"')
    text = re.sub(r"(?m)^(amplitude_deg|period_s|duration_s) = .*\n", "", text)
    (folder / "logged.toml").write_text(text)
    return load_scenario(folder / "logged.toml")


def test_the_duration_is_the_files_span_in_whole_control_periods(logged_scenario):
    t, _, _ = logged(duration=4.0)
    dt = logged_scenario.simulation.dt
    assert logged_scenario.task.duration_s == pytest.approx(math.floor((t[-1] - t[0]) / dt) * dt)


@pytest.mark.parametrize("controller", ["uk-arc", "pid"])
def test_a_logged_panda_trajectory_is_tracked_closely(logged_scenario, controller):
    sim = build_simulation(logged_scenario, controller)
    np.testing.assert_allclose(sim.q0, sim.task.trajectory.evaluate(0.0).q)  # its first sample
    result = sim.run(logged_scenario.task.duration_s)
    m = tracking_metrics(result)
    assert result.completed
    assert m.rms_error < 0.05 and m.max_error < 0.5, (m.rms_error, m.max_error)  # [deg]
    q_true, _ = truth(result.time)  # and the arm follows the motion, not the noise
    assert np.abs(result.q - q_true).max() < np.deg2rad(0.5)


def test_the_initial_offset_starts_away_and_is_corrected(logged_scenario):
    scenario = replace(logged_scenario, task=replace(logged_scenario.task, initial_offset_deg=3.0))
    sim = build_simulation(scenario, "uk-arc")
    np.testing.assert_allclose(sim.q0 - sim.task.trajectory.evaluate(0.0).q, np.deg2rad(3.0))
    result = sim.run(1.5)
    error = np.abs(result.q - result.q_ref)
    assert np.rad2deg(error[0]).max() == pytest.approx(3.0, abs=0.05)
    assert np.rad2deg(error[-200:]).max() < 0.1


def test_the_report_gives_peaks_against_the_limits_and_scales_with_time(logged_scenario):
    robot = resolve_robot(logged_scenario)
    one = reference_report(logged_scenario, robot)
    slow = replace(logged_scenario, task=replace(logged_scenario.task, time_scale=2.0,
                                                 duration_s=None))  # fmt: skip
    two = reference_report(slow, robot)
    assert two.duration_s == pytest.approx(2 * one.duration_s)
    _, qd_true = truth(np.linspace(0, 4, 4001))
    for a, b, peak in zip(one.joints, two.joints, np.abs(qd_true).max(axis=0), strict=True):
        assert a.speed == pytest.approx(peak, rel=0.02)
        assert b.speed == pytest.approx(a.speed / 2, rel=1e-3)  # peaks on a 2 ms grid
        assert b.acceleration == pytest.approx(a.acceleration / 4, rel=1e-3)
        assert a.speed_limit in (2.175, 2.61) and a.torque_limit in (87.0, 12.0)
        assert 0 < a.torque < a.torque_limit
    # holding the arm costs torque, so the slow play needs less but not a quarter
    assert two.joints[1].torque < one.joints[1].torque < 4 * two.joints[1].torque


def test_the_report_of_a_huge_time_scale_is_sampled_in_the_files_time(logged_scenario):
    # 4 s played 1e9 times slower: sampled every 2 ms of the run it would be 2e12 points
    robot = resolve_robot(logged_scenario)
    one = reference_report(logged_scenario, robot)
    task = replace(logged_scenario.task, time_scale=1e9, duration_s=0.05, hold_last=False)
    slow = reference_report(replace(logged_scenario, task=task), robot)
    assert slow.duration_s == pytest.approx(1e9 * one.duration_s)
    for a, b in zip(one.joints, slow.joints, strict=True):
        assert b.speed == pytest.approx(a.speed / 1e9, rel=1e-6)
        assert b.acceleration == pytest.approx(a.acceleration / 1e18, rel=1e-6)


def test_a_run_from_a_file_on_the_command_line(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    t, q, qd = logged(duration=2.0)
    path = write_csv(tmp_path / "log.csv", t, q, qd)
    code = main(["--task", "file", "--reference", str(path), "--time-scale", "1.5", *FAST,
                 "--out", "out"])  # fmt: skip
    out = capsys.readouterr().out
    assert code == 0
    assert f"reference {path}: {len(t)} samples" in out and "time scale 1.5" in out
    assert re.search(r"panda_joint1 +[\d.]+ / 2\.175", out)
    doc = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert doc["task"] == "file" and doc["duration_s"] == pytest.approx(
        math.floor((t[-1] - t[0]) * 1.5 / 1e-3) * 1e-3)  # fmt: skip
    ref = json.loads((tmp_path / "out" / "reference.json").read_text())
    assert ref["time_scale"] == 1.5 and set(ref["joints"]) == set(JOINTS)


def test_time_scale_and_initial_offset_on_an_end_effector_path(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    k = np.arange(121)  # 1.2 s: 3 cm along x and back down 2 cm in z, the flange pointing down
    s = (1 - np.cos(np.pi * k / 120)) / 2
    rows = [f"{0.01 * i:.3f},{0.3069 + 0.03 * si:.6f},0,{0.4868 - 0.02 * si:.6f},0,1,0,0"
            for i, si in zip(k, s, strict=True)]  # fmt: skip
    path = tmp_path / "tcp.csv"
    path.write_text("\n".join(["time,x,y,z,qw,qx,qy,qz", *rows]) + "\n")
    runs = {}
    for scale, offset in ((1.0, None), (2.0, 1.0)):
        argv = ["--task", "ee_file", "--reference", str(path), "--time-scale", f"{scale:g}",
                *(["--initial-offset", f"{offset:g}"] if offset else []), *FAST,
                "--out", f"out{scale:g}"]  # fmt: skip
        assert main(argv) == 0
        capsys.readouterr()
        out = tmp_path / f"out{scale:g}"
        metrics = json.loads((out / "metrics.json").read_text())
        dt = metrics["dt"]
        assert metrics["duration_s"] == pytest.approx(math.floor(1.2 * scale / dt + 1e-9) * dt)
        log = np.genfromtxt(out / "logs" / "pid.csv", delimiter=",", names=True)
        assert log["times"][-1] == pytest.approx(metrics["duration_s"], abs=1.5 * dt)  # time[s]
        first = np.array([log[f"q{j}rad"][0] - log[f"q_ref{j}rad"][0] for j in JOINTS])
        runs[scale] = (json.loads((out / "reference.json").read_text()), first)
    (one, start_one), (two, start_two) = runs[1.0], runs[2.0]
    assert two["time_scale"] == 2.0 and two["duration_s"] == pytest.approx(2 * one["duration_s"])
    np.testing.assert_allclose(start_one, 0.0, atol=1e-9)  # the first sample's IK posture
    np.testing.assert_allclose(np.rad2deg(start_two), 1.0, atol=1e-6)  # 1 deg off, each joint
    for joint in JOINTS:  # the inverse kinematics' joint motion, played twice as slowly
        a, b = one["joints"][joint], two["joints"][joint]
        assert b["speed"] == pytest.approx(a["speed"] / 2, rel=0.02, abs=1e-4), joint
        assert b["acceleration"] == pytest.approx(a["acceleration"] / 4, rel=0.05, abs=1e-3)


# ---------------------------------------------------------------- shipped files
SHIPPED = sorted((ROOT / "scenarios" / "recorded").glob("*.toml"))


@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_the_shipped_recorded_scenarios_load_build_and_run(path):
    scenario = load_scenario(path)
    assert scenario.task.recorded
    for name in scenario.controllers:
        assert build_simulation(scenario, name).run(0.02).completed


def test_the_logged_scenario_has_the_arms_joint_task_gains():
    logged = load_scenario(ROOT / "scenarios" / "recorded" / "panda_logged.toml")
    sine = load_scenario(ROOT / "scenarios" / "panda_sine.toml")
    assert logged.controllers == sine.controllers


def test_the_shipped_end_effector_path_is_followed():
    scenario = load_scenario(ROOT / "scenarios" / "recorded" / "panda_tcp.toml")
    path, orientation = ee_reference(scenario.task)
    assert orientation is not None and path.n == 3
    sim = build_simulation(scenario, "uk-arc")
    result = sim.run(3.0)  # down, then across while turning
    m = tracking_metrics(result)
    assert result.completed and m.rms_error < 3.0, m.rms_error  # [mm]
    assert m.extra["orientation_max_deg"] < 1.0


def test_a_bad_reference_in_a_scenario_file_names_both_files(tmp_path):
    (tmp_path / "log.csv").write_text(_csv_text(_with(_good_rows(), 3, 0, "0.0")))
    (tmp_path / "s.toml").write_text('[robot]\nname = "panda"\n[task]\nkind = "file"\n'
                                     'reference = "log.csv"\n')  # fmt: skip
    with pytest.raises(CobotUKError, match=r"s\.toml: .*log\.csv: column 'time', row 4"):
        load_scenario(tmp_path / "s.toml")


@pytest.mark.parametrize(("row", "col", "value"), [(3, 0, "0.0"), (12, 3, "nan")])
def test_a_bad_reference_named_by_a_scenario_starts_with_its_path(row, col, value, tmp_path,
                                                                  capsys, monkeypatch):  # fmt: skip
    # read while loading (the time column) or while building (the joints): the same prefix
    monkeypatch.chdir(tmp_path)
    (tmp_path / "log.csv").write_text(_csv_text(_with(_good_rows(), row, col, value)))
    (tmp_path / "s.toml").write_text('[robot]\nname = "panda"\n[task]\nkind = "file"\n'
                                     'reference = "log.csv"\n')  # fmt: skip
    code, lines, made = _run(["--scenario", "s.toml", *FAST, "--out", "out"], tmp_path, capsys)
    assert code == 2 and len(lines) == 1 and not made, lines
    assert lines[0].startswith("error: s.toml: "), lines[0]
    assert f"log.csv: column '{(['time', *JOINTS])[col]}', row {row + 1}" in lines[0], lines[0]
