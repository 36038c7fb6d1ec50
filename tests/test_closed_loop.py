"""Long closed-loop runs of the single joint (marked slow)."""

import numpy as np
import pytest

from cobot_uk.analysis.metrics import tracking_metrics
from cobot_uk.controllers import CONTROLLERS
from cobot_uk.scenario import build_simulation, load_scenario
from tests.test_scenario import SCENARIOS

SINE = next(p for p in SCENARIOS if p.stem == "joint_module_sine")


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(CONTROLLERS))
def test_paper_sine_runs_within_the_actuator_limits(name):
    """10 s, 20 deg initial offset, unknown 0.5 kg load, Stribeck friction."""
    scenario = load_scenario(SINE)
    sim = build_simulation(scenario, name)
    r = sim.run(scenario.task.duration_s)
    module = sim.actuator.modules[0]
    assert r.completed and r.steps == 10000
    assert np.all(np.abs(r.current) <= module.motor.i_max * (1 + 1e-9))
    assert np.all(np.abs(r.tau) <= module.torque_limit * (1 + 1e-9))
    assert np.all(np.abs(r.voltage) <= module.motor.v_max * (1 + 1e-12))
    if "iota" in r.diagnostics and name == "uk-arc":
        iota = r.diagnostics["iota"]
        assert np.all(iota > 0) and np.all(np.isfinite(iota))
        assert iota.max() < 100.0  # bounded (Theorem 2), far below any blow-up
    m = tracking_metrics(r)
    if name != "uk-p1":  # p1 alone does not remove the offset (tests of issue 3)
        assert m.steady_error < 2.0, m
