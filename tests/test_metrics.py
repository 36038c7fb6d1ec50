import numpy as np
import pytest

from cobot_uk.analysis.metrics import metrics_document, tracking_metrics
from cobot_uk.simulation.result import RunResult


def _result(error_rad, current, dt=0.01):
    steps, n = error_rad.shape
    r = RunResult.allocate("x", "r", tuple(f"j{i}" for i in range(n)), dt, steps, {})
    r.q_ref[:] = error_rad
    r.current[:] = current
    return r


def test_known_values():
    steps = 100
    e = np.zeros((steps, 1))
    e[:50] = np.deg2rad(2.0)
    e[50:] = np.deg2rad(-1.0)
    i = np.tile([[1.0], [-1.0]], (50, 1))  # switches every step
    m = tracking_metrics(_result(e, i))
    assert m.rms_error == pytest.approx(np.sqrt((4 + 1) / 2))
    assert m.max_error == pytest.approx(2.0)
    assert m.steady_error == pytest.approx(1.0)
    assert m.rms_current_A == pytest.approx(1.0)
    assert m.current_tv_A_per_s == pytest.approx(99 * 2.0 / 1.0)


def test_step_metrics():
    t = np.arange(0, 2, 0.001)
    q = 1.0 - np.exp(-5 * t)
    r = _result(np.zeros((len(t), 1)), np.zeros((len(t), 1)), dt=0.001)
    r.q[:, 0] = q
    r.q_ref[:, 0] = 1.0
    s = tracking_metrics(r, step=(np.zeros(1), np.ones(1))).step
    assert s.rise_time_s == pytest.approx(np.log(9) / 5, abs=2e-3)
    assert s.settling_time_s == pytest.approx(np.log(50) / 5, abs=2e-3)
    assert s.overshoot_pct == 0.0


def test_document_schema():
    m = tracking_metrics(_result(np.zeros((10, 2)), np.zeros((10, 2))))
    doc = metrics_document("joint_module", "sine", {"pid": m})
    assert set(doc) >= {"robot", "task", "unit", "controllers"}
    assert set(doc["controllers"]["pid"]) >= {
        "rms_error", "max_error", "steady_error", "rms_current_A", "current_tv_A_per_s",
    }  # fmt: skip


def test_steady_error_is_the_last_quarter():
    """100 steps: the window starts at step 75, so a spike at step 74 is left out."""
    e = np.zeros((100, 1))
    e[74] = np.deg2rad(5.0)  # just before the window
    e[75] = np.deg2rad(-3.0)  # its first step
    e[99] = np.deg2rad(1.0)
    m = tracking_metrics(_result(e, np.zeros((100, 1))))
    assert m.steady_error == pytest.approx(3.0)
    assert m.max_error == pytest.approx(5.0)
    e[75] = 0.0
    assert tracking_metrics(_result(e, np.zeros((100, 1)))).steady_error == pytest.approx(1.0)
    # an error only in the first three quarters leaves the steady error at 0
    e[:] = 0.0
    e[:75] = np.deg2rad(2.0)
    assert tracking_metrics(_result(e, np.zeros((100, 1)))).steady_error == 0.0


def test_per_joint_values_units_and_current_variation_per_second():
    e = np.zeros((40, 2))
    e[:, 0] = np.deg2rad(1.0)
    e[:20, 1] = np.deg2rad(-4.0)
    i = np.zeros((40, 2))
    i[::2, 0] = 0.5  # |di| = 0.5 on each of the 39 steps
    i[:, 1] = np.linspace(0.0, 3.9, 40)  # |di| = 0.1 on each step
    m = tracking_metrics(_result(e, i, dt=0.005))
    assert m.per_joint_rms_error == pytest.approx((1.0, np.sqrt(8.0)))
    assert m.per_joint_max_error == pytest.approx((1.0, 4.0))
    assert m.duration_s == pytest.approx(0.2)
    assert m.current_tv_A_per_s == pytest.approx((39 * 0.5 + 39 * 0.1) / 2 / 0.2)
    assert m.rms_current_A == pytest.approx(np.sqrt(np.mean(i**2)))
    assert m.completed
    rad = tracking_metrics(_result(e, i, dt=0.005), unit="rad")
    assert rad.max_error == pytest.approx(np.deg2rad(4.0))
    assert rad.rms_error == pytest.approx(np.deg2rad(m.rms_error))


def test_step_metrics_overshoot_settling_and_direction():
    t = np.arange(0, 1.0, 0.001)
    target = np.deg2rad(-30.0)  # a step downwards
    frac = np.where(t < 0.2, t / 0.2, 1.0 + 0.1 * np.exp(-20 * (t - 0.2)))  # 10 % overshoot
    r = _result(np.zeros((len(t), 1)), np.zeros((len(t), 1)), dt=0.001)
    r.q[:, 0] = frac * target
    s = tracking_metrics(r, step=(np.zeros(1), np.array([target]))).step
    assert s.overshoot_pct == pytest.approx(10.0, rel=1e-3)
    assert s.rise_time_s == pytest.approx(0.9 * 0.2 - 0.1 * 0.2, abs=2e-3)
    # last time outside the 2 % band: 0.1 exp(-20 (t - 0.2)) = 0.02
    assert s.settling_time_s == pytest.approx(0.2 + np.log(5) / 20, abs=2e-3)


def test_step_metrics_edge_cases():
    t = np.arange(0, 0.5, 0.001)
    r = _result(np.zeros((len(t), 2)), np.zeros((len(t), 2)), dt=0.001)
    r.q[:, 0] = 0.5 * t  # never reaches 90 % of the step of 1 rad, never settles
    s = tracking_metrics(r, step=(np.zeros(2), np.array([1.0, 0.0]))).step  # joint 2 holds
    assert s.rise_time_s == np.inf and s.settling_time_s == np.inf
    r.q[:, 0] = 1.0  # already there from the first sample
    s = tracking_metrics(r, step=(np.zeros(2), np.array([1.0, 0.0]))).step
    assert s.settling_time_s == 0.0 and s.rise_time_s == 0.0 and s.overshoot_pct == 0.0
    none = tracking_metrics(r, step=(np.zeros(2), np.zeros(2))).step  # no joint moves
    assert (none.rise_time_s, none.settling_time_s, none.overshoot_pct) == (0.0, 0.0, 0.0)
    assert tracking_metrics(r).step is None


def test_settling_time_is_the_first_sample_after_the_last_excursion():
    t = np.arange(0, 0.01, 0.001)
    r = _result(np.zeros((10, 1)), np.zeros((10, 1)), dt=0.001)
    r.q[:, 0] = [0.0, 0.5, 0.9, 1.1, 0.99, 1.01, 1.0, 1.0, 1.0, 1.0]
    s = tracking_metrics(r, step=(np.zeros(1), np.ones(1))).step
    assert s.settling_time_s == pytest.approx(t[4])
    assert s.rise_time_s == pytest.approx(t[2] - t[1])
    assert s.overshoot_pct == pytest.approx(10.0)


def test_non_finite_errors_become_nan_and_to_dict_flattens():
    e = np.zeros((10, 1))
    e[3] = np.inf
    m = tracking_metrics(_result(e, np.zeros((10, 1))))
    assert np.isnan(m.rms_error) and np.isnan(m.max_error)
    t = np.arange(0, 0.1, 0.001)
    r = _result(np.zeros((100, 1)), np.ones((100, 1)), dt=0.001)
    r.q[:, 0] = 1.0 - np.exp(-50 * t)
    d = tracking_metrics(r, step=(np.zeros(1), np.ones(1))).to_dict()
    assert {"rise_time_s", "settling_time_s", "overshoot_pct", "per_joint_rms_error"} <= set(d)
    assert "step" not in d and "extra" not in d
    assert d["rms_current_A"] == pytest.approx(1.0)


def test_single_step_run():
    one = tracking_metrics(_result(np.full((1, 1), np.deg2rad(2.0)), np.ones((1, 1))))
    assert one.steady_error == pytest.approx(2.0) and one.current_tv_A_per_s == 0.0


def test_json_default_converts_numpy_and_dataclasses():
    import json

    from cobot_uk.analysis.metrics import StepMetrics, json_default

    doc = {"a": np.arange(3), "b": np.float64(1.5), "c": np.int64(2), "d": np.bool_(True)}
    doc["e"] = StepMetrics(1.0, 2.0, 3.0)
    text = json.dumps(doc, default=json_default)
    assert json.loads(text) == {
        "a": [0, 1, 2], "b": 1.5, "c": 2, "d": True,
        "e": {"rise_time_s": 1.0, "settling_time_s": 2.0, "overshoot_pct": 3.0},
    }  # fmt: skip
    assert json_default((1, 2)) == [1, 2]
    with pytest.raises(TypeError, match="not JSON serialisable: object"):
        json_default(object())
    doc = metrics_document("r", "sine", {}, unit="rad", seed=3)
    assert doc["unit"] == "rad" and doc["seed"] == 3 and doc["controllers"] == {}


def test_a_joint_that_does_not_move_is_left_out_of_the_step_metrics():
    t = np.arange(0, 0.5, 0.001)
    r = _result(np.zeros((len(t), 2)), np.zeros((len(t), 2)), dt=0.001)
    r.q[:, 1] = 0.5 * t  # joint 2 never reaches 90 % of its step; joint 1 has none
    s = tracking_metrics(r, step=(np.zeros(2), np.array([0.0, 1.0]))).step
    assert s.rise_time_s == np.inf and s.settling_time_s == np.inf


def test_two_step_run_has_a_current_variation():
    m = tracking_metrics(_result(np.zeros((2, 1)), np.array([[0.0], [0.3]]), dt=0.01))
    assert m.current_tv_A_per_s == pytest.approx(0.3 / 0.02)


def test_metrics_are_frozen_values_with_defaults():
    from dataclasses import FrozenInstanceError

    from cobot_uk.analysis.metrics import StepMetrics, TrackingMetrics

    m = TrackingMetrics(1.0, 2.0, 3.0, 4.0, 5.0, (1.0,), (2.0,))
    assert m.completed is True and m.duration_s == 0.0 and m.step is None and m.extra == {}
    with pytest.raises(FrozenInstanceError):
        m.rms_error = 0.0
    with pytest.raises(FrozenInstanceError):
        StepMetrics(1.0, 2.0, 3.0).overshoot_pct = 0.0


def test_step_metrics_from_a_non_zero_start_with_exact_thresholds():
    """A step from 2 to 12 rad; the samples at exactly 10 % and 90 % count as reached."""
    q = np.array([2.0, 3.0, 7.0, 11.0, 13.0, 11.9, 12.1, 12.0, 12.0, 12.0])
    assert (q[1] - 2.0) / 10.0 == 0.1 and (q[3] - 2.0) / 10.0 == 0.9  # exact ties
    r = _result(np.zeros((10, 1)), np.zeros((10, 1)), dt=0.001)
    r.q[:, 0] = q
    s = tracking_metrics(r, step=(np.array([2.0]), np.array([12.0]))).step
    for value in (s.rise_time_s, s.settling_time_s, s.overshoot_pct):
        assert isinstance(value, float)
    assert s.rise_time_s == pytest.approx(0.003 - 0.001)
    assert s.settling_time_s == pytest.approx(0.005)  # last excursion (1.1) at sample 4
    assert s.overshoot_pct == pytest.approx(10.0)


def test_an_end_effector_run_stopped_before_its_first_step_has_nan_metrics_not_an_error():
    """A task-space run that diverges at step 0 (the start beyond max_task_error) keeps no row;
    its metrics are NaN (null in metrics.json), per row as well."""
    import math

    from cobot_uk.analysis.metrics import tracking_metrics
    from cobot_uk.scenario import build_simulation
    from cobot_uk.scenario.defaults import default_scenario

    sim = build_simulation(default_scenario("panda", "circle"), "uk-arc")
    empty = sim.run(0.01).truncated(0, "stopped at step 0")
    m = tracking_metrics(empty)
    assert not m.completed and m.duration_s == 0.0
    assert math.isnan(m.rms_error) and math.isnan(m.max_error)
    assert len(m.per_joint_max_error) == len(empty.task.units)
    assert all(math.isnan(x) for x in m.per_joint_rms_error + m.per_joint_max_error)
