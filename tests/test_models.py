"""Pinocchio (controller) and MuJoCo (plant) built from one URDF agree."""

import numpy as np
import pytest

from cobot_uk.actuators import make_friction
from cobot_uk.dynamics import NominalModel
from cobot_uk.errors import ModelError
from cobot_uk.robots import load_robot
from cobot_uk.robots import urdf as urdf_tools
from cobot_uk.simulation.plant import MujocoPlant, build_mujoco
from tests.conftest import three_link_urdf


def _pair(urdf, names, armature, damping):
    friction = make_friction(
        "coulomb_viscous", [load_robot("joint_module").modules[0].friction] * len(names)
    )
    model = NominalModel(urdf, names, armature, damping, friction)
    plant = MujocoPlant(build_mujoco(urdf, names, armature, damping, 1e-3), names, friction)
    return model, plant


def _check_agreement(model, plant, rng, bound=3.0, trials=20):
    n = model.n
    for _ in range(trials):
        q = rng.uniform(-bound, bound, n)
        qd = rng.uniform(-3, 3, n)
        plant.reset(q, qd)
        state = model.update(q, qd)
        np.testing.assert_allclose(state.M, plant.inertia(), atol=1e-9, rtol=0)
        np.testing.assert_allclose(state.h, plant.data.qfrc_bias[plant.dadr], atol=1e-9, rtol=0)
        # M symmetric positive definite
        np.testing.assert_allclose(state.M, state.M.T, atol=0)
        assert np.all(np.linalg.eigvalsh(state.M) > 0)


@pytest.mark.parametrize("payload", [0.0, 1.0])
@pytest.mark.parametrize("mass_scale", [1.0, 1.3])
def test_single_joint_pinocchio_matches_mujoco(joint_robot, rng, payload, mass_scale):
    r = joint_robot
    urdf = urdf_tools.add_payload(
        urdf_tools.scale_inertials(r.urdf, mass_scale), r.flange_link, payload, r.payload_offset
    )
    model, plant = _pair(urdf, r.joint_names, r.reflected_inertia, r.reflected_damping)
    _check_agreement(model, plant, rng)


def test_single_joint_gravity_and_inertia_by_hand(joint_robot):
    r = joint_robot
    urdf = urdf_tools.add_payload(r.urdf, r.flange_link, 1.0, r.payload_offset)
    model, _ = _pair(urdf, r.joint_names, r.reflected_inertia, r.reflected_damping)
    s = model.update(np.zeros(1), np.zeros(1))
    # rod 0.5 kg x 0.3 m about its end + 1 kg sphere (r = 0.03 m) at 0.3 m + reflected rotor
    rod = 0.5 * (3 * 0.02**2 + 0.3**2) / 12 + 0.5 * 0.15**2
    tip = 1.0 * 0.3**2 + 0.4 * 1.0 * 0.03**2
    assert s.M[0, 0] == pytest.approx(rod + tip + r.reflected_inertia[0])
    assert s.h[0] == pytest.approx(9.81 * (0.5 * 0.15 + 1.0 * 0.3))  # q = 0: link horizontal
    s = model.update(np.array([np.pi / 2]), np.zeros(1))
    assert abs(s.h[0]) < 1e-12  # link vertical: no gravity torque


def test_three_link_arm_matches_with_armature(rng):
    names = ("j1", "j2", "j3")
    model, plant = _pair(three_link_urdf(), names, [0.3, 0.2, 0.1], [0.1, 0.1, 0.1])
    _check_agreement(model, plant, rng)


def test_unknown_joint_is_a_model_error(joint_robot):
    r = joint_robot
    with pytest.raises(ModelError, match="joint 'nope' is not in the Pinocchio model"):
        _pair(r.urdf, ("nope",), [0.1], [0.0])


def test_bad_urdf_is_a_model_error():
    with pytest.raises(ModelError, match="not valid XML"):
        urdf_tools.add_payload("<robot", "link", 1.0)


def test_the_state_splits_gravity_from_the_velocity_terms():
    """G is h at rest; Cqdot = h - G grows with the speed squared (and is zero at rest)."""
    from cobot_uk.scenario import build_simulation
    from cobot_uk.scenario.defaults import default_scenario

    sim = build_simulation(default_scenario("panda", "sine"), "pid")
    q = sim.q0 + 0.2
    rest = sim.model.update(q, np.zeros(7))
    np.testing.assert_allclose(rest.G, rest.h, atol=1e-12)
    np.testing.assert_allclose(rest.Cqdot, 0.0, atol=1e-12)
    G = rest.G.copy()
    c1 = sim.model.update(q, np.full(7, 0.5)).Cqdot
    c2 = sim.model.update(q, np.full(7, 1.0)).Cqdot
    np.testing.assert_allclose(sim.model.state.G, G, atol=1e-12)
    np.testing.assert_allclose(c2, 4.0 * c1, rtol=1e-9)
