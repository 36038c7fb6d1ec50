from dataclasses import replace

import numpy as np
import pytest

from cobot_uk.controllers import CONTROLLERS
from cobot_uk.errors import UnknownNameError
from cobot_uk.scenario.defaults import default_scenario
from cobot_uk.tuning import Objective, space_for, spaces, tune
from cobot_uk.tuning.space import to_gains, to_unit


def test_every_controller_has_a_search_space():
    assert set(spaces()) == set(CONTROLLERS)  # every shipped controller declares one
    with pytest.raises(UnknownNameError):
        space_for("lqr")


def test_unit_mapping_round_trips():
    for name in spaces():
        u = np.linspace(0.1, 0.9, len(space_for(name)))
        np.testing.assert_allclose(to_unit(name, to_gains(name, u)), u, atol=1e-3)


def test_search_respects_its_budget_and_improves_on_a_poor_default():
    """The default (a 20 rad/s bandwidth) is slow for a 0.5 s step: eight runs of the search
    find gains at least 15 % better by the objective, and the result is what it says."""
    from cobot_uk.scenario import build_simulation

    sc = default_scenario("joint_module", "step")
    sc = replace(sc, task=replace(sc.task, duration_s=0.5))
    objective = Objective(duration_s=0.5)
    r = tune(sc, "ctc", budget=8, objective=objective)
    assert r.evaluations <= 8
    assert set(r.gains) == {"kp", "kd"}
    assert r.score < 0.85 * r.default_score
    assert objective.evaluate(build_simulation(sc, "ctc", r.gains)) == pytest.approx(r.score)


def test_objective_penalises_chattering():
    sc = default_scenario("joint_module", "step")
    from cobot_uk.scenario import build_simulation

    obj = Objective(duration_s=2.0)  # past the saturated slew, where sgn(s) chatters
    smooth = obj.evaluate(build_simulation(sc, "smc", {"K": 20.0, "boundary_layer": 0.5}))
    harsh = obj.evaluate(build_simulation(sc, "smc", {"K": 20.0}))
    assert harsh > smooth


def test_a_controller_tuned_alone_keeps_the_others_gains_only_under_the_same_rule():
    from cobot_uk.cli.tune_gains import kept_results
    from cobot_uk.errors import ScenarioError
    from cobot_uk.paper.reproduce import SCENARIO_DIR
    from cobot_uk.scenario import load_scenario

    sc = load_scenario(SCENARIO_DIR / "paper_step.toml")
    meta = {k: sc.tuning[k] for k in ("objective", "budget", "seed", "tuned_on")}
    kept = {r.controller: r for r in kept_results(sc, ["osc"], meta)}
    assert "osc" not in kept and set(kept) == set(sc.controllers) - {"osc"}
    assert kept["pid"].gains == sc.controllers["pid"]
    assert kept["pid"].score == sc.tuning["score"]["pid"]
    with pytest.raises(ScenarioError, match="tuned by another rule"):
        kept_results(sc, ["osc"], dict(meta, budget=meta["budget"] + 1))
