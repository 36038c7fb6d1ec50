"""The arms' shipped gains: tuned on sampled training plants, held apart from the campaigns'."""

import re
from pathlib import Path

import numpy as np
import pytest

from cobot_uk.cli.tune_gains import training_set
from cobot_uk.scenario import build_simulation, load_scenario
from cobot_uk.tuning import Objective

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
@pytest.mark.parametrize("robot", ["panda", "ur5"])
def test_the_stored_arm_scores_are_reproduced_on_the_training_plants(robot):
    """To the loop's rounding spread. The scores were measured on the machine that tuned them
    (2026-12-15); numbers reproduce bit for bit only on the same library versions and CPU (the
    order of the BLAS kernels' sums), and elsewhere a 1e-16 difference grows through the
    encoders' count boundaries: on another 2-core machine (2026-12-17) the same code at the
    tuning's commit gave the stored scores to 2e-3 (asmc), 7e-4 or better for the others, on
    either path of the loop. 1 % is five times that; a change of the loop beyond rounding is
    caught to 1e-9 by tests/test_loop_regression.py."""
    sc = load_scenario(ROOT / "scenarios" / f"{robot}_sine.toml")
    tuning = sc.tuning
    m = re.search(r"on (\d+) training plants .* seed (\d+)", tuning["tuned_on"])
    plants, seed = int(m.group(1)), int(m.group(2))
    train = training_set(sc, plants, seed)
    objective = Objective()
    assert tuning["objective"] == objective.describe()
    for c in sc.controllers:
        score = np.mean([objective.evaluate(build_simulation(p, c)) for p in train])
        assert score == pytest.approx(tuning["score"][c], rel=1e-2), c
        assert score < tuning["default_score"][c]  # the rule improved on the defaults


@pytest.mark.parametrize("robot", ["panda", "ur5"])
def test_the_same_gains_serve_every_joint_task_and_the_campaigns_plants_are_held_out(robot):
    files = [load_scenario(ROOT / "scenarios" / f"{robot}_{t}.toml") for t in ("sine", "step",
                                                                               "p2p")]  # fmt: skip
    assert all(f.controllers == files[0].controllers for f in files)
    assert all(files[0].controllers[c] for c in files[0].controllers)  # every table filled
    from cobot_uk.campaigns import load_campaign

    campaign = load_campaign(ROOT / "scenarios" / "campaigns" / f"{robot}_sine.toml")
    assert f"seed {campaign.seed}" not in files[0].tuning["tuned_on"]
