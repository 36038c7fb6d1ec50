"""The encoder model: quantisation on an offset count grid, a first-order velocity filter."""

import math
from dataclasses import replace

import numpy as np
import pytest

from cobot_uk.actuators.params import EncoderParams
from cobot_uk.errors import InvalidParameterError
from cobot_uk.sensors import Encoders

DT = 1e-3


def _quantum(module):
    return 2.0 * math.pi / (2.0**module.encoder.bits * module.reducer.ratio)


def _positions(rng, n=200):
    return rng.uniform(-3.0, 3.0, n)


def test_quantum_is_one_motor_count_at_the_joint(module):
    coarse = replace(module, encoder=EncoderParams(bits=10))
    enc = Encoders([module, coarse], DT)
    np.testing.assert_array_equal(enc.quantum, [_quantum(module), _quantum(coarse)])
    assert enc.quantum[1] == 2.0 * math.pi / (1024 * module.reducer.ratio)
    np.testing.assert_array_equal(enc.velocity_resolution, enc.quantum / DT)


def test_measured_position_is_the_nearest_count(module, rng):
    enc = Encoders([module], DT, velocity_filter=False)
    quantum = _quantum(module)
    for q in _positions(rng):
        enc.reset(np.array([q]), np.zeros(1))
        qm = enc.measure(np.array([q]), np.zeros(1))[0][0]
        counts = qm / quantum
        assert counts == pytest.approx(round(counts), abs=1e-6)  # on the grid
        assert abs(qm - q) <= 0.5 * quantum * (1 + 1e-9)  # the nearest count
        assert qm == round(q / quantum) * quantum


@pytest.mark.parametrize("frac", [0.25, 0.7])
def test_offset_shifts_the_count_grid(module, rng, frac):
    """Measured position plus the offset is a whole number of counts; the grid moved."""
    quantum = _quantum(module)
    enc = Encoders([module], DT, offset=frac)
    assert enc.offset[0] == pytest.approx(frac * quantum, rel=1e-15)
    moved = 0
    for q in _positions(rng):
        enc.reset(np.array([q]), np.zeros(1))
        qm = enc.measure(np.array([q]), np.zeros(1))[0][0]
        assert qm == (round((q + frac * quantum) / quantum) * quantum) - frac * quantum
        assert abs(qm - q) <= 0.5 * quantum * (1 + 1e-9)
        moved += qm != round(q / quantum) * quantum
    assert moved > 50  # the offset grid is not the plain one


def test_offset_per_joint_and_its_range(module):
    enc = Encoders([module, module], DT, offset=[0.0, 0.5])
    np.testing.assert_array_equal(enc.offset, [0.0, 0.5 * _quantum(module)])
    for bad in (1.0, -0.1, [0.2, 1.5]):
        with pytest.raises(InvalidParameterError, match=r"encoder offset must be in \[0, 1\)"):
            Encoders([module, module], DT, offset=bad)


def test_no_quantisation_gives_the_exact_position(module, rng):
    enc = Encoders([module], DT, quantise=False, offset=0.4)
    for q in _positions(rng, 20):
        assert enc.measure(np.array([q]), np.zeros(1))[0][0] == q


def test_velocity_follows_the_first_order_filter_recurrence(module, rng):
    """qdot_k = alpha qdot_k-1 + (1 - alpha) (qm_k - qm_k-1) / dt, alpha = exp(-2 pi f dt)."""
    f = 120.0
    mod = replace(module, encoder=EncoderParams(bits=17, velocity_filter_hz=f))
    enc = Encoders([mod], DT, offset=0.3)
    alpha = math.exp(-2.0 * math.pi * f * DT)
    np.testing.assert_allclose(enc.alpha, alpha, rtol=1e-15)
    quantum, off = _quantum(mod), 0.3 * _quantum(mod)
    grid = lambda q: round((q + off) / quantum) * quantum - off  # noqa: E731
    t = np.arange(60) * DT
    q_true = 0.4 * np.sin(9.0 * t) + 0.1
    enc.reset(np.array([q_true[0]]), np.array([0.7]))
    prev, vel = grid(q_true[0]), 0.7
    for q in q_true[1:]:
        qm, qdot = enc.measure(np.array([q]), np.zeros(1))
        vel = alpha * vel + (1.0 - alpha) * (grid(q) - prev) / DT
        prev = grid(q)
        assert qm[0] == pytest.approx(prev, abs=1e-15)
        assert qdot[0] == pytest.approx(vel, rel=1e-12, abs=1e-12)
    # the estimate lags the true speed (a filter), but follows it
    assert qdot[0] == pytest.approx(3.6 * math.cos(9.0 * t[-1]), abs=0.2)


def test_filter_cutoff_sets_the_lag(module):
    """A ramp of slope w: the filtered estimate reaches (1 - alpha^k) w after k samples."""
    for f in (50.0, 200.0):
        mod = replace(module, encoder=EncoderParams(velocity_filter_hz=f))
        enc = Encoders([mod], DT, quantise=False)
        enc.reset(np.zeros(1), np.zeros(1))
        for k in range(1, 6):
            qdot = enc.measure(np.array([2.0 * k * DT]), np.zeros(1))[1][0]
        alpha = math.exp(-2.0 * math.pi * f * DT)
        assert qdot == pytest.approx(2.0 * (1.0 - alpha**5), rel=1e-9)


def test_without_filter_velocity_is_the_raw_difference(module, rng):
    enc = Encoders([module], DT, velocity_filter=False, quantise=False)
    assert enc.alpha[0] == 0.0
    enc.reset(np.array([0.2]), np.array([5.0]))
    prev = 0.2
    for q in 0.2 + np.cumsum(rng.normal(scale=1e-3, size=20)):
        qdot = enc.measure(np.array([q]), np.zeros(1))[1][0]
        assert qdot == pytest.approx((q - prev) / DT, rel=1e-12)
        prev = q


def test_raw_velocity_comes_in_steps_of_the_resolution(module):
    enc = Encoders([module], DT, velocity_filter=False)
    enc.reset(np.zeros(1), np.zeros(1))
    speeds = []
    for k in range(1, 50):
        speeds.append(enc.measure(np.array([0.0123 * k * DT]), np.zeros(1))[1][0])
    steps = np.array(speeds) / enc.velocity_resolution[0]
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-6)
    assert len(set(np.round(steps))) >= 2  # the slow ramp shows as 0 / 1 count steps


def test_reset_sets_the_initial_estimate_and_the_previous_count(module):
    enc = Encoders([module], DT)
    enc.reset(np.array([0.5]), np.array([1.5]))
    assert enc.qdot[0] == 1.5
    qm, qdot = enc.measure(np.array([0.5]), np.zeros(1))
    # same position as at reset: the difference is 0 and the estimate decays by alpha
    assert qdot[0] == pytest.approx(enc.alpha[0] * 1.5, rel=1e-12)
    assert qm[0] == round(0.5 / enc.quantum[0]) * enc.quantum[0]


def test_ideal_sensing_returns_the_true_state(module, rng):
    enc = Encoders([module, module], DT, ideal=True, offset=0.5)
    enc.reset(np.zeros(2), np.zeros(2))
    for _ in range(5):
        q, qdot = rng.normal(size=2), rng.normal(size=2)
        qm, qdm = enc.measure(q, qdot)
        np.testing.assert_array_equal(qm, q)
        np.testing.assert_array_equal(qdm, qdot)


def test_joints_are_sensed_independently(module):
    coarse = replace(module, encoder=EncoderParams(bits=8, velocity_filter_hz=100.0))
    enc = Encoders([module, coarse], DT)
    q = np.array([0.123456, 0.123456])
    enc.reset(q, np.zeros(2))
    qm = enc.measure(q, np.zeros(2))[0]
    assert qm[0] == round(q[0] / enc.quantum[0]) * enc.quantum[0]
    assert qm[1] == round(q[1] / enc.quantum[1]) * enc.quantum[1]
    assert qm[0] != qm[1]
    assert enc.alpha[0] != enc.alpha[1]


def test_bad_encoder_parameters():
    with pytest.raises(InvalidParameterError, match=r"encoder\.bits must be <= 40"):
        EncoderParams(bits=41)
    with pytest.raises(InvalidParameterError, match="velocity_filter_hz"):
        EncoderParams(velocity_filter_hz=0.0)
