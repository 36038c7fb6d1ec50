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
        ({"task": {"kind": "circle"}}, "task.kind must be one of sine, step, p2p, got 'circle'"),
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
    with pytest.raises(UnknownNameError, match="unknown task 'circle'"):
        default_scenario("joint_module", "circle")


def test_kappa_per_controller_for_constraint_followers_only():
    scenario = scenario_from_mapping({"controllers": {"uk-arc": {"kappa": 7.0, "eta": 9.0}}})
    sim = build_simulation(scenario, "uk-arc")
    assert sim.task.kappa[0] == 7.0 and sim.controller.gains.eta == 9.0
    assert sim.effective_gains()["kappa"] == 7.0
    assert build_simulation(scenario, "pid").task.kappa[0] == scenario.task.kappa
    with pytest.raises(ScenarioError, match="'kappa' is the servo-constraint rate"):
        scenario_from_mapping({"controllers": {"pid": {"kappa": 7.0}}})
