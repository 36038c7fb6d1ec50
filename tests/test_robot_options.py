"""Options of the registered robots and the every-step check of a task's shapes."""

import numpy as np
import pytest

from cobot_uk.constraints import Constraint, ConstraintTerms
from cobot_uk.errors import CobotUKError, ControllerError, InvalidParameterError, ScenarioError
from cobot_uk.scenario import build_simulation, scenario_from_mapping


def _sc(robot, **sim):
    return scenario_from_mapping(
        {"robot": robot, "task": {"amplitude_deg": 5.0}, "simulation": sim}
    )


def test_an_arms_modules_can_be_chosen_in_the_scenario():
    default = build_simulation(_sc({"name": "ur5"}), "pid")
    sim = build_simulation(_sc({"name": "ur5", "options": {"modules": ["large"] * 6}}), "pid")
    names = [m.name for m in sim.actuator.modules]
    assert names == ["large"] * 6 and [m.name for m in default.actuator.modules][3] != "large"
    # the current limit is still set from the URDF's effort limit: the torque limits stay
    np.testing.assert_allclose(sim.actuator.torque_limit, default.actuator.torque_limit)
    wrist = [s.model.pin_model.armature[3] for s in (sim, default)]
    assert wrist[0] > wrist[1]  # a larger rotor in the wrist, in the model too


@pytest.mark.parametrize(
    ("robot", "error", "message"),
    [
        ({"name": "panda", "options": {"module": {}}}, ScenarioError,
         r"unknown key\(s\) 'module' in robot.options of 'panda'; allowed: modules, modules_file"),
        ({"name": "panda", "options": {"modules": ["large"] * 6}}, CobotUKError,
         r"panda: 7 joints \(panda_joint1, .*\) but 6 modules"),
        ({"name": "panda", "options": {"modules": ["huge"] * 7}}, CobotUKError,
         "unknown joint module 'huge'; available: large, small, tbm6025_csf17"),
        ({"name": "joint_module", "options": {"module": {"reducer": {"ratio": 50}}}},
         InvalidParameterError, r"robot.options.module must be a module name .*\[plant.modules\]"),
        ({"name": "panda", "modules": "large"}, CobotUKError, "robot.modules goes with robot.urdf"),
    ],
)  # fmt: skip
def test_bad_robot_options_name_the_key(robot, error, message):
    with pytest.raises(error, match=message):
        build_simulation(_sc(robot), "pid")


class _Shrinks(Constraint):
    """Joint tracking at rest whose A loses a column after 5 evaluations (a bug to catch)."""

    def __init__(self, n):
        self.m = self.n = n
        self.calls = 0
        self.b, self.c = np.zeros(n), np.zeros(n)

    def evaluate(self, state, t):
        self.calls += 1
        A = np.eye(self.n) if self.calls <= 5 else np.eye(self.n)[:, :-1]
        return ConstraintTerms(A, self.b, self.c)


def test_the_every_step_check_catches_a_task_that_goes_wrong_later():
    sc = _sc({"name": "joint_module"}, check_task_every_step=True)
    with pytest.raises(InvalidParameterError, match=r"expected A of shape \(1, 1\), got \(1, 0\)"):
        build_simulation(sc, "uk-arc", task=_Shrinks(1)).run(0.02)
    with pytest.raises(ScenarioError, match="check_task_every_step must be true or false"):
        _sc({"name": "joint_module"}, check_task_every_step="yes")
    # without it only the first step is checked and the bad shape reaches the controller,
    # whose compute fails on it (a failed run: the controller's error, the ValueError its cause)
    with pytest.raises(ControllerError, match="its compute raised ValueError") as info:
        build_simulation(_sc({"name": "joint_module"}), "uk-arc", task=_Shrinks(1)).run(0.02)
    assert "expected A of shape" not in str(info.value)
    assert isinstance(info.value.__cause__, ValueError) and info.value.result.steps == 1


def test_frames_of_a_one_joint_robot_have_a_6_by_1_jacobian():
    from cobot_uk.dynamics.model import KinematicModel
    from cobot_uk.robots import load_robot

    robot = load_robot("joint_module")
    kin = KinematicModel(robot.urdf, robot.joint_names, ("link",))
    f = kin.update(np.array([0.3]), np.array([2.0]), 0.0).frame("link")
    assert f.J.shape == (6, 1)
    np.testing.assert_allclose(f.J[:, 0], [0, 0, 0, 0, -1, 0], atol=1e-12)  # about -y, at the axis
    np.testing.assert_allclose(f.Jdot_qdot, 0.0, atol=1e-12)
