"""Scenario files: strict keys, typed values, clear errors naming the field."""

from pathlib import Path

import pytest

from cobot_uk.errors import ScenarioError, UnknownNameError
from cobot_uk.scenario import build_simulation, load_scenario, scenario_from_mapping
from cobot_uk.scenario.defaults import default_scenario

SCENARIOS = sorted((Path(__file__).resolve().parents[1] / "scenarios").glob("*.toml"))


@pytest.mark.parametrize("path", SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_every_shipped_scenario_loads_and_builds(path):
    scenario = load_scenario(path)
    for name in scenario.controllers or ["uk-arc"]:
        sim = build_simulation(scenario, name)
        assert sim.run(0.02).completed


def test_there_are_shipped_scenarios():
    assert len(SCENARIOS) >= 2


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"tsak": {}}, r"unknown key\(s\) 'tsak' in scenario; allowed: .*task"),
        ({"task": {"perod_s": 4}}, r"unknown key\(s\) 'perod_s' in \[task\]; allowed: .*period_s"),
        ({"task": {"kind": "spiral"}}, "task.kind must be one of sine, step, p2p, circle, "),
        ({"task": {"kind": "circle", "period_s": [1, 2]}}, "period_s must be one number for an"),
        ({"task": {"kind": "circle", "plane": [0, 1]}}, r"task.plane must have shape \(3,\)"),
        ({"task": {"kind": "circle", "size_m": 0}}, "task.size_m must be > 0"),
        ({"task": {"period_s": -1.0}}, r"task.period_s must be > 0, got -1.0"),
        ({"task": {"duration_s": "ten"}}, "task.duration_s must be a real number, got 'ten'"),
        ({"task": {"amplitude_deg": float("nan")}}, "task.amplitude_deg must be finite"),
        ({"plant": {"payload_kg": -0.5}}, "plant.payload_kg must be >= 0, got -0.5"),
        (
            {"plant": {"friction": "lugre"}},
            "plant.friction must be one of coulomb_viscous, stribeck",
        ),
        ({"plant": {"velocity_reversal": 1}}, "plant.velocity_reversal must be true or false"),
        ({"plant": {"disturbance": {"kind": "noise"}}}, "disturbance.kind must be one of"),
        ({"plant": {"disturbance": {"phase_deg": "any"}}}, "disturbance.phase_deg must be a real"),
        ({"plant": {"velocity_filter": "no"}}, "plant.velocity_filter must be true or false"),
        ({"plant": {"encoder_quantisation": 0}}, "plant.encoder_quantisation must be true or"),
        ({"nominal": {"friction": "lugre"}}, "nominal.friction must be one of viscous, "),
        ({"nominal": {"friction_smoothing": -1e-3}}, "nominal.friction_smoothing must be >= 0"),
        ({"simulation": {"dt": 0.1}}, r"simulation.dt must be in \(0.0, 0.01\]"),
        ({"controllers": {"pdi": {}}}, "unknown controller 'pdi'; available: "),
        ({"controllers": {"pid": {"kq": 1}}}, r"unknown key\(s\) 'kq' in controllers.pid"),
        ({"controllers": {"uk-arc": {"epsilon": -1}}}, "epsilon must be > 0"),
        ({"task": [1, 2]}, r"\[task\] must be a table"),
    ],
)
def test_bad_scenarios_name_the_field(data, message):
    with pytest.raises(ScenarioError, match=message):
        scenario_from_mapping(data)


def test_unknown_robot_and_bad_posture():
    with pytest.raises(UnknownNameError, match="unknown robot 'kuka'; available: "):
        build_simulation(scenario_from_mapping({"robot": {"name": "kuka"}}), "pid")
    from cobot_uk.errors import InvalidParameterError

    too_far = scenario_from_mapping({"task": {"kind": "sine", "amplitude_deg": 200.0}})
    with pytest.raises(InvalidParameterError, match=r"sine peak .* outside the joint limits"):
        build_simulation(too_far, "pid")


def test_missing_and_malformed_files(tmp_path):
    with pytest.raises(ScenarioError, match="scenario file not found"):
        load_scenario(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[task\nkind = 1")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load_scenario(bad)


def test_default_scenarios_exist_for_each_task():
    for task in ("sine", "step", "p2p"):
        assert default_scenario("joint_module", task).task.kind == task
    with pytest.raises(UnknownNameError, match="unknown task for robot 'joint_module' 'circle'"):
        default_scenario("joint_module", "circle")
    for robot in ("panda", "ur5"):
        for task in ("circle", "line", "eight", "plane", "pose"):
            assert default_scenario(robot, task).task.kind == task


def test_kappa_per_controller_for_constraint_followers_only():
    scenario = scenario_from_mapping({"controllers": {"uk-arc": {"kappa": 7.0, "eta": 9.0}}})
    sim = build_simulation(scenario, "uk-arc")
    assert sim.task.kappa[0] == 7.0 and sim.controller.gains.eta == 9.0
    assert sim.effective_gains()["kappa"] == 7.0
    assert build_simulation(scenario, "pid").task.kappa[0] == scenario.task.kappa
    with pytest.raises(ScenarioError, match="'kappa' is the servo-constraint rate"):
        scenario_from_mapping({"controllers": {"pid": {"kappa": 7.0}}})


def test_one_seed_draws_every_random_effect_from_its_own_stream():
    """Encoder offsets and a 'random' disturbance phase come from plant.seed: the same seed
    gives the same plant, another seed another one; each effect has its own stream."""
    data = {
        "task": {"duration_s": 0.1},
        "plant": {"disturbance": {"kind": "sine", "amplitude": 0.5, "phase_deg": "random"}},
    }

    def plant_of(seed):
        data["plant"]["seed"] = seed
        sim = build_simulation(scenario_from_mapping(data), "pid")
        return sim.sensors.offset / sim.sensors.quantum, sim.plant.disturbance.phase_deg

    (off0, ph0), (off0b, ph0b), (off1, ph1) = plant_of(0), plant_of(0), plant_of(1)
    assert off0 == off0b and ph0 == ph0b
    assert off0 != off1 and ph0 != ph1
    assert 0.0 <= off0[0] < 1.0 and 0.0 <= ph0 < 360.0
    from cobot_uk.scenario.build import plant_streams

    streams = plant_streams(3)
    assert streams["links"].uniform() != streams["encoders"].uniform()


def test_nominal_friction_kind_and_smoothing_reach_the_model():
    sc = scenario_from_mapping({"nominal": {"friction": "viscous", "friction_smoothing": 0.02}})
    fr = build_simulation(sc, "ctc").model.friction
    assert fr.f_c[0] == 0.0 and fr.f_v[0] > 0.0 and fr.smoothing[0] == 0.02
    default = build_simulation(scenario_from_mapping({}), "ctc").model.friction
    assert default.f_c[0] > 0.0 and default.smoothing[0] == pytest.approx(1e-3)


@pytest.mark.parametrize("spread", [0.0, -0.0])
def test_a_mass_spread_of_zero_either_sign_leaves_every_link_as_scaled(spread):
    """-0.0 passes the check (>= 0) and was a traceback in the draw, numpy's U(0, -0)."""
    from cobot_uk.scenario.build import link_mass_scales, resolve_robot

    sc = scenario_from_mapping({"robot": {"name": "panda"},
                                "plant": {"mass_spread": spread, "mass_scale": 1.1}})  # fmt: skip
    scales = link_mass_scales(sc, resolve_robot(sc))
    assert scales and all(s == 1.1 for s in scales.values())
