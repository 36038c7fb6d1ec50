"""The closed loop: divergence stops with an error and keeps the log; no NaN passes."""

import numpy as np
import pytest

from cobot_uk.controllers.computed_torque import ComputedTorqueController
from cobot_uk.errors import SimulationDivergedError
from cobot_uk.scenario import build_simulation
from cobot_uk.scenario.defaults import default_scenario


class NaNAfter(ComputedTorqueController):
    name = "nan-after"

    def compute(self, state, t, task):
        tau = super().compute(state, t, task)
        if t >= 0.05:
            tau[:] = np.nan
        return tau


def test_nan_command_stops_the_run_and_keeps_the_log():
    sim = build_simulation(default_scenario("joint_module", "sine"), "ctc")
    sim.controller = NaNAfter(sim.controller.context)
    with pytest.raises(SimulationDivergedError, match="torque command became non-finite") as info:
        sim.run(1.0)
    log = info.value.result
    assert not log.completed and "t = 0.0500 s" in log.message and "[nan]" in log.message
    assert log.steps == 50  # every step that finished; the failed one is in the message
    assert np.all(np.isfinite(log.q)) and np.all(np.isfinite(log.tau_cmd))


class FullTorque(ComputedTorqueController):
    name = "full-torque"

    def compute(self, state, t, task):
        self._tau[:] = 50.0
        return self._tau


def test_zero_torque_is_held_by_static_friction():
    """0.5 kg tip load + link: gravity torque 1.84 N m < static friction 2.5 N m."""
    sim = build_simulation(default_scenario("joint_module", "sine"), "ctc")
    sim.controller = FullTorque(sim.controller.context)
    sim.controller.compute = lambda state, t, task: np.zeros(1)
    r = sim.run(1.0)
    assert np.abs(r.q - r.q[0]).max() < 1e-3


def test_runaway_speed_is_divergence(tmp_path):
    sim = build_simulation(default_scenario("joint_module", "sine"), "ctc")
    sim.controller = FullTorque(sim.controller.context)
    sim.max_speed = 0.5
    with pytest.raises(
        SimulationDivergedError, match=r"'joint1' reached .* \(max_speed 0.5\)"
    ) as info:
        sim.run(5.0)
    log = info.value.result
    assert 0.4 < np.abs(log.qdot[-1]).max() <= 0.5  # the last finished step, just below
    assert log.save_csv(tmp_path / "log.csv").stat().st_size > 0  # the partial log is writable


def test_log_records_what_the_actuator_delivered():
    sim = build_simulation(default_scenario("joint_module", "sine"), "uk-arc")
    r = sim.run(0.5)
    assert r.steps == 500
    assert np.all(np.abs(r.tau) <= sim.actuator.torque_limit + 1e-9)
    assert set(r.diagnostics) == {"rho", "iota", "p2", "p3", "Pi"}
    np.testing.assert_allclose(r.time[1] - r.time[0], 1e-3)
