"""Every effect of the plant's truth, pinned against a hand computation.

The single joint: a rod of 0.5 kg and 0.3 m (radius 0.02 m) about a horizontal axis, a tip
payload sphere of radius 0.03 m at 0.3 m, the joint module's reflected rotor inertia as armature.
"""

import math
from dataclasses import replace

import numpy as np
import pytest

from cobot_uk.controllers.computed_torque import ComputedTorqueController
from cobot_uk.errors import InvalidParameterError
from cobot_uk.scenario import (
    NominalSpec,
    PlantSpec,
    Scenario,
    SimulationSpec,
    TaskSpec,
    build_simulation,
)
from cobot_uk.scenario.build import link_mass_scales
from cobot_uk.simulation import Disturbance
from cobot_uk.simulation.plant import MujocoPlant

G = 9.81
MASS, LENGTH, RADIUS, PAYLOAD_RADIUS = 0.5, 0.3, 0.02, 0.03
TASK = TaskSpec(kind="sine", amplitude_deg=20.0, period_s=2.0, duration_s=0.2)


def _sim(controller="ctc", task=TASK, nominal=None, simulation=None, **plant):
    scenario = Scenario(
        task=task,
        plant=PlantSpec(**plant),
        nominal=nominal or NominalSpec(),
        simulation=simulation or SimulationSpec(),
    )
    return build_simulation(scenario, controller)


def _rod_inertia(mass):
    """Rod about the joint axis (perpendicular, through one end): parallel-axis theorem."""
    return mass * (3 * RADIUS**2 + LENGTH**2) / 12.0 + mass * (LENGTH / 2) ** 2


def _payload_inertia(mass):
    return 0.4 * mass * PAYLOAD_RADIUS**2 + mass * LENGTH**2


def _armature(module, scale=1.0):
    return module.reducer.ratio**2 * (module.motor.J_rotor + module.reducer.J_input) * scale


def _link_terms(plant, q=0.0):
    """(joint inertia without the armature, gravity torque) of the plant at q."""
    plant.reset(np.array([q]))
    return plant.inertia()[0, 0] - plant.model.dof_armature[0], plant.data.qfrc_bias[0]


def _seed_stream(seed, which):
    return np.random.default_rng(np.random.SeedSequence(seed).spawn(3)[which])


def _disturbance(d, t):
    if d.kind == "none" or t < d.start_s:
        return 0.0
    if d.kind == "sine":
        return math.sin(2 * math.pi * d.frequency_hz * (t - d.start_s) + math.radians(d.phase_deg))
    return 1.0


# --- the step of the plant ----------------------------------------------------------------------


@pytest.mark.parametrize(
    "dist",
    [
        Disturbance(),
        Disturbance(kind="sine", amplitude=0.7, frequency_hz=3.0, start_s=0.01, phase_deg=30.0),
        Disturbance(kind="step", amplitude=-1.1, start_s=0.02),
    ],
)
def test_plant_step_is_the_linearly_implicit_friction_law(dist):
    """One MuJoCo step is ``(M + h (b + s)) qddot = tau + d(t) - T_f(v0, qddot_prev) - G - b v0``
    with ``s = max(dT_f/dv, 0)``: the friction (the Stribeck law with its eq. 10 reversal term
    at the previous acceleration), the disturbance and the rotor damping ``b`` each enter once.
    """
    sim = _sim(payload_kg=0.3, friction_scale=1.3, disturbance=dist)
    p = sim.plant
    p.reset(np.array([0.2]))
    h, b = p.timestep, p.base_damping[0]
    reversal_seen = 0.0
    for k in range(60):
        v0, qdd_prev, t = p.qdot.copy(), p.qddot.copy(), p.time
        tau = np.array([3.0 + 4.0 * math.sin(30.0 * t)])
        f = p.friction.torque(v0, qdd_prev)[0]
        s = max(p.friction.slope(v0)[0], 0.0)
        reversal_seen = max(reversal_seen, abs(p.friction.reversal(v0, qdd_prev)[0]))
        p.step(tau)
        M, bias = p.inertia()[0, 0], p.data.qfrc_bias[0]  # at the state the step started from
        d = np.asarray(dist.amplitude, float).item() * _disturbance(dist, t)
        assert p.disturbance_torque[0] == pytest.approx(d, abs=1e-12), k
        lhs = (M + h * (b + s)) * p.qddot[0]
        assert lhs == pytest.approx(tau[0] + d - f - bias - b * v0[0], abs=1e-9), k
        # the friction logged is the one applied over the step
        assert p.friction_torque[0] == pytest.approx(f + s * (p.qdot[0] - v0[0]), abs=1e-12)
        assert p.qddot[0] == pytest.approx((p.qdot[0] - v0[0]) / h, rel=1e-12)
    assert reversal_seen > 1.0  # the reversal term was active [N m]


def test_plant_substeps_advance_the_control_period():
    sim = _sim(simulation=SimulationSpec(dt=1e-3, plant_substeps=4))
    p = sim.plant
    assert p.substeps == 4 and p.timestep == pytest.approx(2.5e-4)
    p.reset(np.array([0.0]))
    p.step(np.array([5.0]))
    assert p.time == pytest.approx(1e-3)


def test_plant_rejects_bad_arguments():
    sim = _sim()
    p = sim.plant
    with pytest.raises(InvalidParameterError, match="friction model has 2 joints"):
        MujocoPlant(p.model, p.joint_names, type(p.friction)(p.friction.params * 2))
    with pytest.raises(InvalidParameterError, match="phase_deg is 'random'"):
        MujocoPlant(
            p.model, p.joint_names, p.friction, Disturbance(kind="sine", phase_deg="random")
        )


# --- the disturbance --------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("amp", "freq", "phase", "start"), [(0.5, 0.5, 0.0, 0.0), (1.3, 4.0, 75.0, 0.03)]
)
def test_disturbance_torque_is_the_sine_at_the_logged_times(amp, freq, phase, start):
    dist = Disturbance(
        kind="sine", amplitude=amp, frequency_hz=freq, start_s=start, phase_deg=phase
    )
    p = _sim(disturbance=dist).plant
    p.reset(np.array([0.0]))
    seen = []
    for _ in range(100):
        t = p.time
        p.step(np.zeros(1))
        expected = amp * math.sin(2 * math.pi * freq * (t - start) + math.radians(phase))
        seen.append(p.disturbance_torque[0])
        assert p.disturbance_torque[0] == pytest.approx(expected if t >= start else 0.0, abs=1e-12)
    assert max(np.abs(seen)) > 0.1 * amp


def test_disturbance_profiles():
    assert Disturbance().scale(1.0) == 0.0
    assert Disturbance(kind="constant", amplitude=2.0).scale(0.0) == 1.0
    step = Disturbance(kind="step", amplitude=2.0, start_s=0.5)
    assert step.scale(0.4999) == 0.0 and step.scale(0.5) == 1.0 and step.scale(3.0) == 1.0
    sine = Disturbance(kind="sine", frequency_hz=2.0, start_s=0.1, phase_deg=90.0)
    assert sine.scale(0.05) == 0.0
    assert sine.scale(0.1) == pytest.approx(1.0)
    assert sine.scale(0.1 + 0.125) == pytest.approx(0.0, abs=1e-12)  # a quarter period on
    assert sine.scale(0.1 + 0.25) == pytest.approx(-1.0)


def test_disturbance_amplitudes_per_joint():
    np.testing.assert_array_equal(Disturbance(amplitude=0.3).amplitudes(3), [0.3, 0.3, 0.3])
    per = Disturbance(kind="constant", amplitude=[0.1, -0.2])
    np.testing.assert_array_equal(per.amplitudes(2), [0.1, -0.2])
    with pytest.raises(InvalidParameterError, match="must have 3 entries, got 2"):
        per.amplitudes(3)
    for bad, msg in (
        ({"kind": "square"}, "disturbance.kind must be one of"),
        ({"frequency_hz": 0.0}, "frequency_hz"),
        ({"start_s": -1.0}, "start_s"),
    ):
        with pytest.raises(InvalidParameterError, match=msg):
            Disturbance(**bad)
    assert Disturbance(phase_deg="random").random_phase
    assert not Disturbance(phase_deg=10.0).random_phase


def test_random_disturbance_phase_is_drawn_from_the_seed():
    dist = Disturbance(kind="sine", amplitude=1.0, phase_deg="random")
    for seed in (0, 7):
        p = _sim(disturbance=dist, seed=seed).plant
        assert p.disturbance.phase_deg == _seed_stream(seed, 2).uniform(0, 360)
    assert _sim(disturbance=dist, seed=0).plant.disturbance.phase_deg != pytest.approx(
        _sim(disturbance=dist, seed=7).plant.disturbance.phase_deg
    )


def test_disturbance_enters_the_closed_loop():
    """A constant 3 N m disturbance moves the joint off the undisturbed run's path."""
    free = _sim(friction="coulomb_viscous").run(0.2)
    pushed = _sim(
        friction="coulomb_viscous", disturbance=Disturbance(kind="constant", amplitude=3.0)
    ).run(0.2)
    assert np.abs(free.q - pushed.q).max() > 1e-4  # the disturbance is felt
    np.testing.assert_array_equal(free.q[0], pushed.q[0])


# --- friction -----------------------------------------------------------------------------------


@pytest.mark.parametrize("scale", [0.5, 2.0])
def test_friction_scale_scales_every_friction_coefficient(module, scale):
    truth = module.with_deviation(friction_scale=scale)
    f, f0 = truth.friction, module.friction
    assert (f.f_c, f.f_s, f.f_v) == (scale * f0.f_c, scale * f0.f_s, scale * f0.f_v)
    assert (f.qdot_s, f.l, f.k, f.b, f.smoothing) == (f0.qdot_s, f0.l, f0.k, f0.b, f0.smoothing)
    sim = _sim(friction_scale=scale)
    pf = sim.plant.friction
    assert (pf.f_c[0], pf.f_s[0], pf.f_v[0]) == (f.f_c, f.f_s, f.f_v)
    # the nominal model is told the unscaled friction
    assert sim.model.friction.f_c[0] == f0.f_c and sim.model.friction.f_v[0] == f0.f_v
    for v in (-0.3, 0.01, 0.2):  # the applied friction law scales with it
        assert pf.torque(np.array([v]))[0] == pytest.approx(
            scale * _sim().plant.friction.torque(np.array([v]))[0], rel=1e-12
        )


def test_nominal_friction_scale_and_kind(module):
    sim = _sim(nominal=NominalSpec(friction="coulomb_viscous", friction_scale=0.5))
    assert sim.model.friction.f_c[0] == 0.5 * module.friction.f_c
    assert sim.model.friction.f_v[0] == 0.5 * module.friction.f_v
    viscous = _sim(nominal=NominalSpec(friction="viscous")).model.friction
    assert viscous.f_c[0] == 0.0 and viscous.f_v[0] == module.friction.f_v
    smooth = _sim(nominal=NominalSpec(friction_smoothing=0.2)).model.friction
    assert smooth.smoothing[0] == 0.2


@pytest.mark.parametrize("flag", [True, False])
def test_velocity_reversal_flag_reaches_the_plant(flag):
    p = _sim(velocity_reversal=flag).plant
    assert p.friction.velocity_reversal is flag
    v, a = np.array([0.01]), np.array([5.0])
    with_term = p.friction.torque(v, a)[0]
    without = p.friction.torque(v, None)[0]
    assert bool(with_term != without) == flag


def test_plant_friction_kind():
    p = _sim(friction="coulomb_viscous").plant
    v = np.array([0.2])
    f = p.friction.params[0]
    assert p.friction.torque(v, np.array([3.0]))[0] == pytest.approx(
        f.f_v * 0.2 + f.f_c * math.tanh(0.2 / f.smoothing)
    )


# --- rigid-body deviations ----------------------------------------------------------------------


@pytest.mark.parametrize("scale", [0.5, 1.0, 2.0])
def test_mass_scale_scales_link_inertia_and_gravity(scale):
    p = _sim(mass_scale=scale).plant
    inertia, gravity = _link_terms(p, 0.0)
    assert inertia == pytest.approx(scale * _rod_inertia(MASS), rel=1e-9)
    assert gravity == pytest.approx(scale * MASS * G * LENGTH / 2, rel=1e-6)
    # the nominal model does not know it
    state = _sim(mass_scale=scale).model.update(np.zeros(1), np.zeros(1))
    assert state.h[0] == pytest.approx(MASS * G * LENGTH / 2, rel=1e-6)


@pytest.mark.parametrize("seed", [0, 3])
def test_mass_spread_draws_each_link_factor_from_the_seed(seed):
    scenario = Scenario(plant=PlantSpec(mass_scale=1.5, mass_spread=0.4, seed=seed))
    factor = 1.5 * (1.0 + _seed_stream(seed, 0).uniform(-0.4, 0.4, 1)[0])
    sim = build_simulation(scenario, "pid")
    assert link_mass_scales(scenario, _robot()) == {"link": pytest.approx(factor)}
    inertia, gravity = _link_terms(sim.plant)
    assert inertia == pytest.approx(factor * _rod_inertia(MASS), rel=1e-9)
    assert gravity == pytest.approx(factor * MASS * G * LENGTH / 2, rel=1e-6)


def _robot():
    from cobot_uk.robots import load_robot

    return load_robot("joint_module")


def test_payload_adds_tip_inertia_and_gravity():
    p = _sim(payload_kg=0.8).plant
    inertia, gravity = _link_terms(p, 0.0)
    assert inertia == pytest.approx(_rod_inertia(MASS) + _payload_inertia(0.8), rel=1e-9)
    assert gravity == pytest.approx((MASS * LENGTH / 2 + 0.8 * LENGTH) * G, rel=1e-6)
    # at q = pi/3 gravity acts through cos(q)
    _, g60 = _link_terms(p, math.pi / 3)
    assert g60 == pytest.approx(0.5 * gravity, rel=1e-6)


def test_nominal_payload_is_what_the_controller_is_told():
    sim = _sim(payload_kg=0.8, nominal=NominalSpec(payload_kg=0.3))
    state = sim.model.update(np.zeros(1), np.zeros(1))
    assert state.h[0] == pytest.approx((MASS * LENGTH / 2 + 0.3 * LENGTH) * G, rel=1e-6)
    arm = sim.model.pin_model.armature[0]
    assert state.M[0, 0] - arm == pytest.approx(_rod_inertia(MASS) + _payload_inertia(0.3))


@pytest.mark.parametrize("scale", [1.0, 1.4])
def test_rotor_inertia_scale_is_the_plant_armature(module, scale):
    sim = _sim(rotor_inertia_scale=scale)
    assert sim.plant.model.dof_armature[0] == pytest.approx(_armature(module, scale), rel=1e-12)
    assert sim.model.pin_model.armature[0] == pytest.approx(_armature(module), rel=1e-12)
    damping = module.reducer.ratio**2 * module.motor.B_rotor
    assert sim.plant.base_damping[0] == pytest.approx(damping, rel=1e-12)
    assert sim.model.damping[0] == pytest.approx(damping, rel=1e-12)
    truth = module.with_deviation(inertia_scale=scale)
    assert truth.motor.J_rotor == scale * module.motor.J_rotor
    assert truth.reducer.J_input == scale * module.reducer.J_input
    assert truth.reflected_inertia == pytest.approx(_armature(module, scale), rel=1e-12)


@pytest.mark.parametrize("scale", [0.8, 1.25])
def test_motor_constant_scale_changes_the_delivered_torque(module, scale):
    """The drive converts with the nominal k_t; the true motor delivers k_t_scale times it."""
    sim = _sim(k_t_scale=scale)
    act = sim.actuator
    assert act.drive_gain[0] == pytest.approx(module.joint_torque_constant, rel=1e-12)
    assert act.gain[0] == pytest.approx(scale * module.joint_torque_constant, rel=1e-12)
    for _ in range(30):
        out = act.step(np.array([10.0]), np.zeros(1))
    assert out.tau[0] == pytest.approx(10.0 * scale, rel=1e-6)
    assert out.i_q[0] == pytest.approx(10.0 / module.joint_torque_constant, rel=1e-6)
    assert module.with_deviation(k_t_scale=scale).motor.k_t == scale * module.motor.k_t


def test_module_deviation_rejects_non_positive_scales(module):
    for name in ("k_t_scale", "inertia_scale", "friction_scale"):
        with pytest.raises(InvalidParameterError, match=name):
            module.with_deviation(**{name: 0.0})


# --- sensing in the closed loop -----------------------------------------------------------------


class Spy(ComputedTorqueController):
    name = "spy"

    def reset(self):
        self.seen = []

    def compute(self, state, t, task):
        self.seen.append((t, state.q.copy(), state.qdot.copy()))
        return super().compute(state, t, task)


def _spy_run(duration=0.1, **plant):
    sim = _sim(**plant)
    sim.controller = Spy(sim.controller.context)
    calls = []
    step = sim.actuator.step
    sim.actuator.step = lambda tau, qdot: calls.append((tau.copy(), qdot.copy())) or step(tau, qdot)
    applied = []
    plant_step = sim.plant.step
    sim.plant.step = lambda tau: applied.append(tau.copy()) or plant_step(tau)
    r = sim.run(duration)
    return sim, r, calls, applied


def test_controller_sees_the_encoder_and_the_actuator_the_true_speed():
    sim, r, calls, applied = _spy_run(seed=5)
    enc = sim.sensors
    assert not enc.ideal and enc.quantise and enc.velocity_filter
    quantum = enc.quantum[0]
    offset = _seed_stream(5, 1).uniform(0.0, 1.0, 1)[0] * quantum
    assert enc.offset[0] == pytest.approx(offset, rel=1e-12)
    seen = sim.controller.seen
    assert len(seen) == r.steps
    for k, (t, q, _) in enumerate(seen):
        assert t == pytest.approx(k * sim.dt)
        assert q[0] == pytest.approx(round((r.q[k, 0] + offset) / quantum) * quantum - offset)
    qdot_seen = np.array([s[2][0] for s in seen])
    assert np.abs(qdot_seen - r.qdot[:, 0]).max() > 1e-3  # the filtered estimate
    # the motor turns at the true speed; the plant gets what the actuator delivered
    np.testing.assert_array_equal(np.array([c[1] for c in calls]), r.qdot)
    np.testing.assert_array_equal(np.array([c[0] for c in calls]), r.tau_cmd)
    np.testing.assert_array_equal(np.array(applied), r.tau)


def test_ideal_sensors_give_the_controller_the_true_state():
    sim, r, _, _ = _spy_run(ideal_sensors=True)
    assert sim.sensors.ideal
    np.testing.assert_array_equal(np.array([s[1] for s in sim.controller.seen]), r.q)
    np.testing.assert_array_equal(np.array([s[2] for s in sim.controller.seen]), r.qdot)


@pytest.mark.parametrize(("quantise", "filt"), [(False, True), (True, False)])
def test_encoder_switches_reach_the_sensors(quantise, filt):
    sim, r, _, _ = _spy_run(encoder_quantisation=quantise, velocity_filter=filt)
    assert sim.sensors.quantise is quantise and sim.sensors.velocity_filter is filt
    q_seen = np.array([s[1] for s in sim.controller.seen])
    if quantise:
        assert np.abs(q_seen - r.q).max() > 0
    else:
        np.testing.assert_array_equal(q_seen, r.q)
    assert bool(sim.sensors.alpha[0] == 0.0) == (not filt)


def test_run_log_holds_the_reference_and_the_applied_friction():
    sim, r, _, _ = _spy_run(duration=0.05)
    traj = sim.task.trajectory
    for k in (0, 10, 49):
        ref = traj.evaluate(k * sim.dt)
        assert r.q_ref[k, 0] == ref.q[0] and r.qdot_ref[k, 0] == ref.qdot[0]
    assert r.friction[-1, 0] == sim.plant.friction_torque[0]
    np.testing.assert_array_equal(r.time, np.arange(50) * 1e-3)
    assert np.all(r.current_ref != 0.0) and np.all(np.isfinite(r.voltage))


def test_link_mass_changes_the_torque_a_closed_loop_needs():
    """CTC on the nominal model, a 2x heavier link: the delivered torque differs by the gravity
    torque of the extra mass, to within what the tracking error and friction move."""
    hold = replace(TASK, amplitude_deg=0.0, kind="sine")
    base = _sim(task=hold, friction="coulomb_viscous", ideal_sensors=True).run(0.3)
    heavy = _sim(task=hold, friction="coulomb_viscous", ideal_sensors=True, mass_scale=2.0).run(0.3)
    assert abs(heavy.tau[-1, 0] - base.tau[-1, 0]) > 0.2


def test_disturbance_defaults_and_frozen():
    from dataclasses import FrozenInstanceError

    d = Disturbance()
    assert (d.kind, d.amplitude, d.frequency_hz, d.start_s, d.phase_deg) == (
        "none",
        0.0,
        1.0,
        0.0,
        0.0,
    )
    assert Disturbance(kind="sine").scale(0.25) == pytest.approx(1.0)  # 1 Hz, no phase
    np.testing.assert_array_equal(Disturbance(kind="constant").amplitudes(2), [0.0, 0.0])
    with pytest.raises(FrozenInstanceError):
        d.kind = "sine"
    with pytest.raises(InvalidParameterError, match="must have 2 entries, got 3"):
        Disturbance(amplitude=[1.0, 2.0, 3.0]).amplitudes(2)


# --- the MuJoCo model and its joints ------------------------------------------------------------


def _three_link(names=("j1", "j2", "j3")):
    from cobot_uk.simulation.plant import build_mujoco
    from tests.conftest import three_link_urdf

    return build_mujoco(three_link_urdf(), names, [0.1, 0.2, 0.3], [0.01, 0.02, 0.03], 1e-3)


def test_build_mujoco_sets_armature_damping_and_rejects_bad_input():
    from cobot_uk.errors import ModelError
    from cobot_uk.simulation.plant import build_mujoco
    from tests.conftest import three_link_urdf

    m = _three_link()
    np.testing.assert_allclose(m.dof_armature, [0.1, 0.2, 0.3])
    np.testing.assert_allclose(m.dof_damping, [0.01, 0.02, 0.03])
    assert m.opt.timestep == 1e-3
    with pytest.raises(ModelError, match=r"^joint 'jx' is not in the MuJoCo model$"):
        build_mujoco(three_link_urdf(), ("j1", "jx"), [0.1, 0.1], [0.0, 0.0], 1e-3)
    with pytest.raises(ModelError, match="MuJoCo could not build the URDF"):
        bad = (
            '<robot name="x"><link name="a"/><joint name="j1" type="revolute">'
            '<parent link="a"/><child link="nowhere"/></joint></robot>'
        )
        build_mujoco(bad, ("j1",), [0.1], [0.0], 1e-3)
    with pytest.raises(ModelError, match="MuJoCo could not build the URDF"):
        build_mujoco(three_link_urdf(), ("j1", "j2"), [0.1, 0.1, 0.1], [0.0, 0.0], 1e-3)


def test_joint_addresses_of_a_three_joint_arm():
    from cobot_uk.actuators import make_friction
    from cobot_uk.errors import ModelError
    from cobot_uk.simulation.plant import joint_addresses

    m = _three_link()
    qadr, dadr = joint_addresses(m, ("j1", "j2", "j3"))
    np.testing.assert_array_equal(qadr, [0, 1, 2])
    np.testing.assert_array_equal(dadr, [0, 1, 2])
    np.testing.assert_array_equal(joint_addresses(m, ("j3", "j1", "j2"))[1], [2, 0, 1])
    with pytest.raises(ModelError, match="joint 'nope' is not in the MuJoCo model"):
        joint_addresses(m, ("j1", "nope", "j3"))
    with pytest.raises(ModelError, match="MuJoCo model has 3 DoF but 2 joints named"):
        joint_addresses(m, ("j1", "j2"))
    with pytest.raises(ModelError, match="MuJoCo model has 3 DoF but 4 joints named"):
        joint_addresses(m, ("j1", "j2", "j3", "j1"))
    fr = make_friction("coulomb_viscous", [_sim().plant.friction.params[0]] * 2)
    with pytest.raises(InvalidParameterError, match="friction model has 2 joints, need 3"):
        MujocoPlant(m, ("j1", "j2", "j3"), fr)
    plant = MujocoPlant(m, ("j2", "j1", "j3"), make_friction("viscous", fr.params + fr.params[:1]))
    assert plant.substeps == 1 and plant.n == 3
    plant.reset(np.array([0.1, 0.2, 0.3]))
    np.testing.assert_allclose(plant.q, [0.1, 0.2, 0.3])  # in the named order
    np.testing.assert_allclose(plant.data.qpos, [0.2, 0.1, 0.3])


def test_contiguous_addresses_become_slices():
    from cobot_uk.simulation.plant import _as_slice

    assert _as_slice(np.array([2, 3, 4])) == slice(2, 5)
    assert _as_slice(np.array([5])) == slice(5, 6)
    for idx in ([0, 2], [3, 2], []):
        np.testing.assert_array_equal(_as_slice(np.array(idx, dtype=int)), idx)


def test_reset_forgets_the_motion():
    p = _sim().plant
    p.reset(np.array([0.1]), np.array([0.5]))
    assert p.qdot[0] == 0.5
    for _ in range(20):
        p.step(np.array([10.0]))
    assert p.qddot[0] != 0.0 and p.model.dof_damping[0] != p.base_damping[0]
    p.reset(np.array([0.1]))
    assert p.q[0] == 0.1 and p.qdot[0] == 0.0 and p.qddot[0] == 0.0 and p.time == 0.0
    assert p.model.dof_damping[0] == p.base_damping[0]
