"""The closed loop: divergence stops with an error and keeps the log; no NaN passes."""

import numpy as np
import pytest

from cobot_uk.controllers.computed_torque import ComputedTorqueController
from cobot_uk.errors import ControllerError, InvalidParameterError, SimulationDivergedError
from cobot_uk.scenario import build_simulation
from cobot_uk.scenario.defaults import default_scenario
from cobot_uk.simulation.runner import SimulationInterruptedError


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


# ---- a controller's own code failing: a failed run, its log kept ---------------------------


class _Raises(ComputedTorqueController):
    """Computed torque whose ``method`` raises ``error`` from t = 0.05 s on (reset: at once)."""

    name = "raises"
    method, error = "compute", ValueError("the law broke")

    def reset(self):
        super().reset()
        if self.method == "reset":
            raise self.error

    def compute(self, state, t, task):
        if self.method == "compute" and t >= 0.05:
            raise self.error
        return super().compute(state, t, task)


def _own(cls, compiled: bool, **attrs):
    sim = build_simulation(default_scenario("joint_module", "sine"), "ctc")
    sim.controller = type(cls.__name__, (cls,), attrs)(sim.controller.context)
    sim.compiled = compiled
    return sim


@pytest.mark.parametrize("compiled", [True, False], ids=["compiled-path", "python-path"])
@pytest.mark.parametrize(
    ("method", "error", "steps", "shown"),
    [
        ("compute", ValueError("the law broke"), 50, "ValueError: the law broke"),
        ("compute", SystemExit(0), 50, "SystemExit: 0"),
        ("compute", MemoryError("Unable to allocate 72.8 TiB"), 50, "MemoryError: Unable"),
        ("compute", GeneratorExit(), 50, "GeneratorExit: (no message)"),
        ("reset", RuntimeError("no state\nto reset"), 0, "RuntimeError: no state to reset"),
    ],
    ids=["ValueError", "SystemExit-0", "MemoryError", "GeneratorExit", "reset"],
)
def test_a_controller_that_raises_stops_the_run_as_a_divergence_does(method, error, steps,
                                                                     shown, compiled):  # fmt: skip
    sim = _own(_Raises, compiled, method=method, error=error)
    with pytest.raises(ControllerError) as info:
        sim.run(0.2)
    exc, log = info.value, info.value.result
    message = str(exc)
    assert f"controller 'raises' on 'joint_module' failed at t = {steps / 1000:.4f} s" in message
    assert f"(step {steps}): its {method} raised {shown}" in message
    assert "\n" not in message  # one line, whatever the exception's text
    assert exc.where.startswith(f"{__file__}:") and exc.where.endswith(f"in {method}")
    assert type(error).__name__ in exc.traceback and "Traceback" in exc.traceback
    assert log.steps == steps and not log.completed and log.message == message
    assert np.isfinite(log.q).all() and np.isfinite(log.tau_cmd).all()


def test_the_package_s_own_errors_raised_by_a_users_compute_fail_the_run_and_ctrl_c_passes():
    # a user's code raising one of the package's errors is its run failing (exit 1), not bad
    # input: told by where it was raised, the class here being made by type() in a function
    sim = _own(_Raises, False, error=InvalidParameterError("a gain of its own is wrong"))
    with pytest.raises(ControllerError, match="InvalidParameterError: a gain of its own") as err:
        sim.run(0.2)
    assert err.value.result.steps == 50
    sim = _own(_Raises, False, error=KeyboardInterrupt())
    with pytest.raises(SimulationInterruptedError) as info:
        sim.run(0.2)
    assert info.value.result.steps == 50


class _Returns(ComputedTorqueController):
    """Computed torque whose compute returns ``make(tau)`` in place of its command."""

    name = "returns"

    @staticmethod
    def make(tau):
        return tau

    def compute(self, state, t, task):
        return type(self).make(super().compute(state, t, task))


@pytest.mark.parametrize("compiled", [True, False], ids=["compiled-path", "python-path"])
@pytest.mark.parametrize(
    ("make", "problem"),
    [
        (lambda tau: list(tau), "a list of 1 (np.asarray(..., dtype=float) makes an array"),
        (lambda tau: tuple(tau), "a tuple of 1"),
        (lambda tau: float(tau[0]), "a single number (float "),
        (lambda tau: np.float64(tau[0]), "a single number (float64 "),
        (lambda tau: None, "None"),
        (lambda tau: tau + 0j, "an array of complex numbers"),
        (lambda tau: tau.reshape(1, 1), "an array of shape (1, 1)"),
        (lambda tau: np.zeros(2), "an array of shape (2,)"),
        (lambda tau: np.array([True]), "an array of dtype bool"),
        (lambda tau: tau.astype(object), "an array of dtype object"),
        (lambda tau: "1.0", "a builtins.str"),
    ],
    ids=[
        "list",
        "tuple",
        "float",
        "numpy-scalar",
        "None",
        "complex",
        "n-by-1",
        "too-long",
        "bool",
        "object",
        "str",
    ],
)
def test_a_command_that_is_not_a_torque_vector_stops_the_run_saying_what_was_expected(
    make, problem, compiled
):
    sim = _own(_Returns, compiled, make=staticmethod(make))
    with pytest.raises(ControllerError) as info:
        sim.run(0.2)
    message = str(info.value)
    assert "failed at t = 0.0000 s (step 0): its compute returned " + problem in message
    assert message.endswith("a joint torque command is a NumPy array of 1 real number [N m], "
                            "shape (1,)")  # fmt: skip
    assert info.value.result.steps == 0 and sim.last_path == "python"


@pytest.mark.parametrize("dtype", [np.float32, np.int64])
def test_a_real_command_of_another_dtype_is_taken_as_float64(dtype):
    sim = _own(_Returns, False, make=staticmethod(lambda tau: tau.astype(dtype)))
    result = sim.run(0.1)
    assert result.completed and result.steps == 100 and result.tau_cmd.dtype == np.float64


class _ResetFails(ComputedTorqueController):
    name = "reset-fails"

    def reset(self):
        raise RuntimeError("no state to reset")


def test_a_shipped_controller_keeps_the_compiled_path_and_its_reset_is_checked():
    sim = build_simulation(default_scenario("joint_module", "sine"), "ctc")
    assert sim.run(0.05).completed and sim.last_path == "compiled"
    # a class of one's own that redefines only reset runs compiled; its reset is checked
    sim = _own(_ResetFails, True)
    assert sim.path()[0] == "compiled"
    with pytest.raises(ControllerError, match=r"\(step 0\): its reset raised RuntimeError"):
        sim.run(0.05)


def test_a_run_beyond_the_log_limit_is_refused_naming_the_scenarios_fields():
    # the run's own check (its diagnostics' columns included), as run_arm and campaigns call it
    sim = build_simulation(default_scenario("joint_module", "sine"), "uk-arc")
    with pytest.raises(InvalidParameterError) as info:
        sim.check_memory(1e7)
    message = str(info.value)
    assert "shorten the run (task.duration_s, --duration) or raise simulation.max_log_gb" in message
    assert "max_log_bytes" not in message
