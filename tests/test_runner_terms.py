"""The closed-loop runner's bookkeeping: progress reports, the controller's diagnostics in the
log, the effective gains, its defaults and checks, and the divergence message."""

import numpy as np
import pytest

from cobot_uk.controllers.computed_torque import ComputedTorqueController
from cobot_uk.errors import InvalidParameterError, SimulationDivergedError
from cobot_uk.scenario import PlantSpec, Scenario, TaskSpec, build_simulation
from cobot_uk.simulation import Simulation

TASK = TaskSpec(kind="sine", amplitude_deg=20.0, period_s=2.0, duration_s=0.3)


def _sim(controller="ctc", **plant):
    return build_simulation(Scenario(task=TASK, plant=PlantSpec(**plant)), controller)


@pytest.mark.parametrize(("steps", "every"), [(50, 1), (198, 1), (200, 2), (250, 2), (300, 3)])
def test_progress_is_reported_every_hundredth_of_the_run(steps, every):
    seen = []
    _sim().run(steps * 1e-3, progress=seen.append)
    assert seen == [k / steps for k in range(0, steps, every)] + [1.0]


def test_controller_diagnostics_are_logged_every_step():
    sim = _sim("uk-arc", ideal_sensors=True)
    r = sim.run(0.05)
    kappa = sim.task.kappa[0]
    rho = (r.qdot - r.qdot_ref) + kappa * (r.q - r.q_ref)
    np.testing.assert_allclose(r.diagnostics["rho"], rho, rtol=1e-9, atol=1e-12)
    assert np.all(np.diff(r.diagnostics["iota"][:, 0]) != 0)


def test_effective_gains_add_kappa_for_constraint_followers():
    sim = _sim("uk-arc")
    gains = sim.effective_gains()
    assert gains["kappa"] == TASK.kappa and isinstance(gains["kappa"], float)
    sim.task.kappa = np.array([3.0, 4.0])
    assert sim.effective_gains()["kappa"] == [3.0, 4.0]
    sim.task.kappa = np.array([4.0, 3.0])
    assert sim.effective_gains()["kappa"] == [4.0, 3.0]
    sim.task.kappa = np.array([5.0, 5.0])
    assert sim.effective_gains()["kappa"] == 5.0
    assert "kappa" not in _sim("ctc").effective_gains()


def _parts(sim, **kw):
    args = dict(
        robot_name=sim.robot_name, joint_names=sim.joint_names, plant=sim.plant,
        actuator=sim.actuator, model=sim.model, controller=sim.controller, task=sim.task,
        q0=sim.q0,
    )  # fmt: skip
    args.update(kw)
    return Simulation(**args)


def test_defaults_and_the_period_check():
    sim = _parts(_sim())
    assert sim.dt == 1e-3 and sim.max_speed == 50.0
    assert sim.sensors.ideal  # no sensor model given: the true state
    np.testing.assert_array_equal(sim.qdot0, [0.0])
    with pytest.raises(InvalidParameterError, match=r"must equal the control period dt = 0\.002"):
        _parts(_sim(), dt=2e-3)
    _parts(_sim(), dt=1e-3 + 1e-13)  # within the tolerance


class Runaway(ComputedTorqueController):
    name = "runaway"

    def compute(self, state, t, task):
        self._tau[:] = 50.0
        return self._tau


def test_divergence_messages_name_the_state():
    sim = _sim()
    sim.controller = Runaway(sim.controller.context)
    sim.max_speed = 0.2
    with pytest.raises(SimulationDivergedError) as info:
        sim.run(1.0)
    assert "diverged at t = " in str(info.value) and "reached" in str(info.value)
    assert "max_speed 0.2" in str(info.value)
