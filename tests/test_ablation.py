"""Ablations at equal gains, and the chattering study's switches."""

import numpy as np
import pytest

from cobot_uk.paper import chattering
from cobot_uk.paper.ablation import ABLATIONS, ablation_gains, ablation_jobs, p3_share
from cobot_uk.paper.reproduce import SCENARIO_DIR
from cobot_uk.scenario import build_simulation, load_scenario


@pytest.fixture(scope="module")
def paper_sine():
    return load_scenario(SCENARIO_DIR / "paper_sine.toml")


def test_an_ablation_runs_the_same_p1_and_p2(paper_sine):
    """uk-p1p2@uk-arc-bl: the variant's kappa, eta and P, without the variant-only slope; its
    command equals the variant's minus p3 at every step of the same state."""
    gains = ablation_gains(paper_sine, "uk-arc-bl")
    assert "slope" not in gains and gains["kappa"] == paper_sine.controllers["uk-arc-bl"]["kappa"]
    full = build_simulation(paper_sine, "uk-arc-bl")
    twin = build_simulation(paper_sine, "uk-p1p2", gains)
    assert np.array_equal(full.task.kappa, twin.task.kappa)
    rng = np.random.default_rng(1)
    for _ in range(5):
        q, qd = rng.uniform(-1, 1, 1), rng.uniform(-2, 2, 1)
        tau = full.controller.compute(full.model.update(q, qd, 0.3), 0.3, full.task).copy()
        p3 = full.controller.diagnostics()["p3"].copy()
        tau_twin = twin.controller.compute(twin.model.update(q, qd, 0.3), 0.3, twin.task)
        np.testing.assert_allclose(tau - p3, tau_twin, rtol=1e-12, atol=1e-12)
    labels = {j.label for j in ablation_jobs(paper_sine, 0.1)}
    assert labels == set(ABLATIONS)


def test_p3_share_is_the_ratio_of_the_logged_terms(paper_sine):
    r = build_simulation(paper_sine, "uk-arc", {}).run(0.3)
    share = p3_share(r)
    p3 = r.diagnostics["p3"][:, 0]
    np.testing.assert_allclose(share, np.abs(p3) / np.maximum(np.abs(r.tau_cmd[:, 0] - p3), 1e-12))
    assert share.max() > 0.0
    assert len(p3_share(r, 0.2)) == np.sum(r.time >= 0.2)


def test_each_switch_changes_one_thing(paper_sine):
    changed = {row: f(paper_sine) for row, f in chattering.SWITCHES.items()}
    assert changed["as is"] == paper_sine
    assert not changed["encoder quantisation off"].plant.encoder_quantisation
    assert not changed["velocity filter off (raw difference)"].plant.velocity_filter
    assert changed["Fbar without its Coulomb term"].nominal.friction == "viscous"
    both = changed["ideal sensing and Fbar without Coulomb"]
    assert both.plant.ideal_sensors and both.nominal.friction == "viscous"
    for row, sc in changed.items():  # nothing else moves
        if row != "as is":
            assert sc.task == paper_sine.task and sc.controllers == paper_sine.controllers


def test_study_fills_every_row(paper_sine):
    table = chattering.study(paper_sine, ("uk-arc", "pid"), duration_s=0.2, workers=1)
    assert set(table) == set(chattering.SWITCHES) | {r for r, _ in chattering.LAW_SWITCHES}
    assert set(table["as is"]) == {"uk-arc", "pid"}
    for row, _ in chattering.LAW_SWITCHES:
        assert set(table[row]) == {"uk-arc"}
    md = chattering.markdown("t", table, ("uk-arc", "pid"))
    assert md.count("\n| ") == len(table) + 1
