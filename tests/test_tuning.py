from dataclasses import replace

import numpy as np
import pytest

from cobot_uk.controllers import CONTROLLERS
from cobot_uk.errors import UnknownNameError
from cobot_uk.scenario.defaults import default_scenario
from cobot_uk.tuning import SPACES, Objective, space_for, tune
from cobot_uk.tuning.space import to_gains, to_unit


def test_every_controller_has_a_search_space():
    assert set(SPACES) == set(CONTROLLERS)
    with pytest.raises(UnknownNameError):
        space_for("lqr")


def test_unit_mapping_round_trips():
    for name in SPACES:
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
