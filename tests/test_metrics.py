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
