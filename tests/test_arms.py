"""The arms: one URDF, two back-ends that agree; modules sized per joint; bad input."""

from dataclasses import replace

import numpy as np
import pytest

from cobot_uk.actuators import make_friction
from cobot_uk.dynamics import NominalModel
from cobot_uk.errors import InvalidParameterError, ModelError, UnknownNameError
from cobot_uk.robots import load_robot
from cobot_uk.robots import urdf as urdf_tools
from cobot_uk.robots.arms import module_for_limit
from cobot_uk.scenario import PlantSpec, RobotSpec, build_simulation
from cobot_uk.scenario.build import link_mass_scales, truth_urdf
from cobot_uk.scenario.defaults import default_scenario
from cobot_uk.simulation.plant import MujocoPlant, build_mujoco

ARMS = ("panda", "ur5")


def _with_plant(robot, **plant):
    return replace(default_scenario(robot, "sine"), plant=PlantSpec(**plant))


@pytest.fixture(scope="module", params=ARMS)
def arm(request):
    return load_robot(request.param)


def test_dof_and_joint_order(arm):
    assert arm.n == {"panda": 7, "ur5": 6}[arm.name]
    sim = build_simulation(default_scenario(arm.name, "sine"), "ctc")
    # the same joint, in the same order, at the addresses both back-ends use
    names_mj = [sim.plant.model.joint(int(i)).name for i in range(sim.plant.model.njnt)]
    assert tuple(names_mj) == arm.joint_names
    assert tuple(sim.model.pin_model.names[1:]) == arm.joint_names
    np.testing.assert_array_equal(sim.plant.dadr, np.arange(arm.n))


def test_pinocchio_and_mujoco_agree_with_payload_and_deviations(arm):
    """M (with reflected rotor inertia) and C qdot + G equal to 1e-9 at random states."""
    scenario = _with_plant(arm.name, payload_kg=2.5, mass_spread=0.2, seed=3)
    urdf = truth_urdf(scenario, arm)
    fr = make_friction("coulomb_viscous", [m.friction for m in arm.modules])
    model = NominalModel(urdf, arm.joint_names, arm.reflected_inertia, arm.reflected_damping, fr)
    plant = MujocoPlant(
        build_mujoco(urdf, arm.joint_names, arm.reflected_inertia, arm.reflected_damping, 1e-3),
        arm.joint_names,
        fr,
    )
    rng = np.random.default_rng(0)
    lo = np.maximum(arm.lower, -np.pi)
    hi = np.minimum(arm.upper, np.pi)
    for _ in range(20):
        q, qd = rng.uniform(lo, hi), rng.uniform(-2, 2, arm.n)
        plant.reset(q, qd)
        s = model.update(q, qd)
        np.testing.assert_allclose(s.M, plant.inertia(), atol=1e-9, rtol=0)
        np.testing.assert_allclose(s.h, plant.data.qfrc_bias, atol=1e-9, rtol=0)
        assert np.all(np.linalg.eigvalsh(s.M) > 0)
    # the armature is the module's reflected rotor inertia, in both back-ends
    np.testing.assert_allclose(plant.model.dof_armature, arm.reflected_inertia)
    np.testing.assert_allclose(model.pin_model.armature, arm.reflected_inertia)


def test_payload_and_deviations_change_the_truth_only(arm):
    scenario = _with_plant(arm.name, payload_kg=3.0, mass_spread=0.1, seed=1)
    sim = build_simulation(scenario, "ctc")
    q = arm.home
    sim.plant.reset(q)
    true_M = sim.plant.inertia()
    nominal_M = sim.model.update(q, np.zeros(arm.n)).M
    assert not np.allclose(true_M, nominal_M, atol=1e-3)
    scales = link_mass_scales(scenario, arm)
    assert all(0.9 <= s <= 1.1 for s in scales.values()) and len(set(scales.values())) > 1
    other = link_mass_scales(_with_plant(arm.name, mass_spread=0.1, seed=2), arm)
    assert other != scales  # the seed decides


def test_modules_are_sized_per_joint(arm):
    limits = {"panda": [87.0] * 4 + [12.0] * 3, "ur5": [150.0] * 3 + [28.0] * 3}[arm.name]
    np.testing.assert_allclose(arm.torque_limit, limits)
    inertia = arm.reflected_inertia
    assert inertia[0] > inertia[-1]  # larger modules at the shoulder than at the wrist


def test_module_cannot_exceed_its_rating():
    panda = load_robot("panda")
    with pytest.raises(ModelError, match="cannot deliver 500 N m"):
        module_for_limit(panda.modules[0], 500.0, "panda_joint1")


def test_fingers_are_fixed():
    panda = load_robot("panda")
    assert "panda_finger_joint1" not in urdf_tools.movable_joints(panda.urdf)


@pytest.mark.parametrize("task", ["sine", "step", "p2p"])
def test_default_tasks_stay_within_the_joint_limits_and_run(arm, task):
    sim = build_simulation(default_scenario(arm.name, task), "uk-arc")
    r = sim.run(0.3)
    assert r.completed and np.all(np.isfinite(r.q))
    samples = sim.task.trajectory.sample(np.linspace(0, 10, 200)).q
    assert np.all(samples >= arm.lower) and np.all(samples <= arm.upper)


def test_unknown_robot_and_home_outside_limits():
    with pytest.raises(
        UnknownNameError, match="unknown robot 'kuka'; available: joint_module, panda, ur5"
    ):
        load_robot("kuka")
    bad_home = replace(
        default_scenario("panda", "sine"), robot=RobotSpec("panda", home=(0, 0, 0, 0.5, 0, 1.5, 0))
    )
    with pytest.raises(InvalidParameterError, match=r"home posture .*panda_joint4=0.5 \(allowed"):
        build_simulation(bad_home, "pid")
    with pytest.raises(UnknownNameError, match=r"unknown robot\.frame 'hand'; available: .*link8"):
        build_simulation(
            replace(default_scenario("panda", "sine"), robot=RobotSpec("panda", frame="hand")),
            "pid",
        )
