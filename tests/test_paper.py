"""The paper's reproduction: structural claims on short runs, claim logic, gain provenance."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from cobot_uk.analysis.metrics import StepMetrics, TrackingMetrics, tracking_metrics
from cobot_uk.controllers import CONTROLLERS
from cobot_uk.paper.claims import CLAIMS, claims_markdown, evaluate_claims
from cobot_uk.paper.reproduce import PAPER_SCENARIOS, SCENARIO_DIR
from cobot_uk.scenario import build_simulation, load_scenario


def _scenario(name, duration):
    sc = load_scenario(SCENARIO_DIR / f"{name}.toml")
    return replace(sc, task=replace(sc.task, duration_s=duration))


def _run(name, controller, duration):
    return build_simulation(_scenario(name, duration), controller).run(duration)


def test_p1_alone_does_not_remove_the_initial_offset():
    r = _run("paper_sine", "uk-p1", 3.0)
    assert np.rad2deg(np.abs(r.error[-500:, 0])).min() > 5.0  # still far off after 2.5 s


def test_p2_removes_the_initial_offset():
    r = _run("paper_sine", "uk-p1p2", 3.0)
    assert abs(np.rad2deg(r.error[0, 0])) == pytest.approx(20.0)
    assert np.rad2deg(np.abs(r.error[-1000:, 0])).max() < 0.5


def test_p3_lowers_the_steady_error_under_an_unknown_load_at_equal_gains():
    """An ablation: the same kappa and eta (library defaults) with and without p3."""
    sc = _scenario("paper_sine_load10", 4.0)
    a = tracking_metrics(build_simulation(sc, "uk-p1p2", {}).run(4.0))
    b = tracking_metrics(build_simulation(sc, "uk-arc", {}).run(4.0))
    assert b.steady_error < 0.5 * a.steady_error


def test_iota_stays_positive_and_bounded_under_load():
    r = _run("paper_sine_load10", "uk-arc", 4.0)
    iota = r.diagnostics["iota"]
    assert np.all(iota > 0) and np.all(np.isfinite(iota))
    assert iota[len(iota) // 2 :].max() <= 1.5 * iota[: len(iota) // 2].max() + 1.0


def test_paper_scenarios_carry_gains_from_one_rule():
    tables = []
    for name in PAPER_SCENARIOS:
        sc = load_scenario(SCENARIO_DIR / f"{name}.toml")
        assert set(sc.controllers) == set(CONTROLLERS), name
        assert sc.tuning["tuned_on"] == "paper_step" and sc.tuning["budget"] > 0
        assert "same rule" in sc.tuning["note"]
        for c in CONTROLLERS:  # the tuned gains beat (or equal) the defaults on the tuning run
            assert sc.tuning["score"][c] <= sc.tuning["default_score"][c]
        tables.append(sc.controllers)
    assert all(t == tables[0] for t in tables)  # same gains in every scenario
    truth = [load_scenario(SCENARIO_DIR / f"{n}.toml").plant for n in PAPER_SCENARIOS]
    assert [p.payload_kg for p in truth] == [0.0, 0.0, 0.5, 1.0]


def _metrics(steady, tv, rise=0.2, overshoot=1.0, settle=0.3, extra=None):
    return TrackingMetrics(
        rms_error=steady,
        max_error=20.0,
        steady_error=steady,
        rms_current_A=1.0,
        current_tv_A_per_s=tv,
        per_joint_rms_error=(steady,),
        per_joint_max_error=(20.0,),
        step=StepMetrics(rise, settle, overshoot),
        extra=dict(extra or {}),
    )


def _paper_like_metrics():
    """Numbers shaped like the paper's story: every claim should be reproduced."""
    base = {
        "uk-p1": _metrics(30.0, 5.0),
        "uk-p1p2": _metrics(0.05, 5.0, overshoot=8.0),
        "uk-arc": _metrics(0.01, 5.0, rise=0.2, overshoot=1.0, settle=0.3),
        "pid": _metrics(0.04, 20.0, rise=0.4, settle=0.8),
        "smc": _metrics(0.03, 100.0, rise=0.3, overshoot=3.0),
        "asmc": _metrics(0.02, 50.0, rise=0.15),
        "ctc": _metrics(0.02, 5.0),
    }
    extra = {
        "uk-arc": {"max_error_after_2s": 0.1, "rms_error_after_2s": 0.05},
        "pid": {"max_error_after_2s": 0.5, "rms_error_after_2s": 0.2},
        "smc": {"max_error_after_2s": 0.3, "rms_error_after_2s": 0.1},
        "asmc": {"max_error_after_2s": 0.2, "rms_error_after_2s": 0.1, "peak_error_ratio": 1.5},
    }
    out = {}
    for sc in PAPER_SCENARIOS:
        out[sc] = {}
        for c, m in base.items():
            m2 = replace(m, extra=dict(extra.get(c, {})))
            out[sc][c] = m2
    return out


def test_claims_decide_from_the_numbers():
    metrics = _paper_like_metrics()
    results = evaluate_claims(metrics)
    assert len({r.id for r in results}) == len(CLAIMS) >= 15
    assert all(r.reproduced for r in results), [r.id for r in results if not r.reproduced]
    # flip one number: the claim it decides is then not reproduced, and only that one
    metrics["paper_step"]["uk-arc"] = replace(metrics["paper_step"]["uk-arc"], steady_error=1.0)
    failed = {r.id for r in evaluate_claims(metrics) if not r.reproduced}
    assert "p1p2p3-smallest-steady-step" in failed
    assert "p1p2-overshoots" not in failed


def test_claims_report_lists_every_claim_with_its_numbers():
    results = evaluate_claims(_paper_like_metrics())
    md = claims_markdown(results)
    assert md.count("\n| ") == len(results) + 1  # header row + one row per claim
    for r in results:
        assert r.numbers and r.criterion and r.source


@pytest.mark.slow
def test_reproduce_writes_everything(tmp_path):
    from cobot_uk.paper.reproduce import reproduce, write_outputs

    rep = reproduce(engine="serial", duration_scale=0.25)
    written = {p.name for p in write_outputs(rep, tmp_path)}
    assert {"metrics.json", "claims.json", "claims.md", "fig3_step.png", "fig4_sine.png",
            "fig6_comparison.png", "fig7_loads.png"} <= written  # fmt: skip
    import json

    doc = json.loads((tmp_path / "metrics.json").read_text())
    assert set(doc["scenarios"]) == set(PAPER_SCENARIOS)
    step = doc["scenarios"]["paper_step"]["controllers"]["uk-arc"]
    assert {"rise_time_s", "settling_time_s", "overshoot_pct", "gains"} <= set(step)
    claims = json.loads((tmp_path / "claims.json").read_text())
    assert all(isinstance(c["reproduced"], bool) and c["numbers"] for c in claims)
    assert len(list(Path(tmp_path, "logs").glob("*.npz"))) == len(PAPER_SCENARIOS) * len(
        CONTROLLERS
    )
