"""The paper's reproduction: structural claims on short runs, claim logic, gain provenance."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from cobot_uk.analysis.metrics import StepMetrics, TrackingMetrics, tracking_metrics
from cobot_uk.controllers import CONTROLLERS
from cobot_uk.paper.claims import CLAIMS, Evidence, claims_markdown, evaluate_claims
from cobot_uk.paper.fronts import FrontSet
from cobot_uk.paper.reproduce import CLAIM_CONTROLLERS, PAPER_SCENARIOS, SCENARIO_DIR
from cobot_uk.paper.verdict import DEPENDS, NO, TIE, VERDICTS, YES
from cobot_uk.scenario import build_simulation, load_scenario
from cobot_uk.tuning.fronts import Evaluation, Front


def _scenario(name, duration):
    sc = load_scenario(SCENARIO_DIR / f"{name}.toml")
    return replace(sc, task=replace(sc.task, duration_s=duration))


def _run(name, controller, duration):
    return build_simulation(_scenario(name, duration), controller).run(duration)


def test_p1_alone_does_not_remove_the_initial_offset():
    sc = _scenario("paper_sine", 3.0)
    unbounded = replace(sc, simulation=replace(sc.simulation, max_joint_error_deg=720.0))
    r = build_simulation(unbounded, "uk-p1").run(3.0)
    assert np.rad2deg(np.abs(r.error[-500:, 0])).min() > 5.0  # still far off after 2.5 s
    # it drifts beyond a quarter turn: with the default bound the run is stopped as diverged
    assert np.rad2deg(np.abs(r.error[:, 0])).max() > 90.0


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
        # the claims' controllers are tuned; a controller without tuned gains is skipped
        assert set(CLAIM_CONTROLLERS) <= set(sc.controllers) <= set(CONTROLLERS), name
        assert sc.tuning["tuned_on"] == "paper_step" and sc.tuning["budget"] > 0
        assert "same rule" in sc.tuning["note"]
        tables.append(sc.controllers)
    assert all(t == tables[0] for t in tables)  # same gains in every scenario
    truth = [load_scenario(SCENARIO_DIR / f"{n}.toml").plant for n in PAPER_SCENARIOS]
    assert [p.payload_kg for p in truth] == [0.0, 0.0, 0.5, 1.0]


def test_stored_tuning_scores_are_reproduced_by_the_stored_gains():
    """Each controller's gains in the scenario files give, run again on the tuning scenario,
    the score the tuner recorded for them: the provenance is a measurement, not a label."""
    from cobot_uk.tuning import Objective

    sc = load_scenario(SCENARIO_DIR / "paper_step.toml")
    objective = Objective()
    assert sc.tuning["objective"] == objective.describe()
    for c in CONTROLLERS:
        score = objective.evaluate(build_simulation(sc, c))
        assert score == pytest.approx(sc.tuning["score"][c], rel=1e-5), c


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


FRONT_SCALE = {"uk-arc": 1.0, "asmc": 2.0, "smc": 4.0, "pid": 8.0}


def _front_set(scale=FRONT_SCALE, power=None, tuned_tv=None):
    """Fronts shaped like the paper's story: steady error = a / TV^p (p = 1/2 unless given),
    a per controller; the single-score point at TV = 30 unless given."""
    power, tuned_tv = power or {}, tuned_tv or {}
    fronts, tuned = {}, {}
    for sc in PAPER_SCENARIOS:
        fronts[sc], tuned[sc] = {}, {}
        for c, a in scale.items():
            p = power.get(c, 0.5)
            evs = tuple(
                Evaluation({"k": float(t)}, (a / t**p, a / t**p, float(t)), True)
                for t in np.geomspace(1.0, 1000.0, 12)
            )
            fronts[sc][c] = Front(c, sc, evs)
            t = tuned_tv.get(c, 30.0)
            tuned[sc][c] = Evaluation({}, (a / t**p, a / t**p, t), True)
    return FrontSet(fronts, tuned, {"tuned_on": "paper_step"})


def _paper_like_evidence(seeds=3, fronts=None):
    """Numbers shaped like the paper's story: every claim should be reproduced."""
    base = {
        "uk-p1@uk-arc": _metrics(40.0, 5.0),
        "uk-p1p2@uk-arc": _metrics(0.05, 5.0, overshoot=8.0),
        "uk-arc": _metrics(0.01, 5.0, rise=0.2, overshoot=1.0, settle=0.3),
        "pid": _metrics(0.04, 20.0, rise=0.4, settle=0.8),
        "smc": _metrics(0.03, 100.0, rise=0.3, overshoot=3.0),
        "asmc": _metrics(0.02, 50.0, rise=0.15),
    }
    extra = {
        "uk-arc": {"max_error_after_2s": 0.1, "near_peak_error": 0.01, "off_peak_error": 0.01},
        "asmc": {"max_error_after_2s": 0.2, "near_peak_error": 0.05, "off_peak_error": 0.02},
    }
    metrics = {
        sc: {c: [replace(m, extra=dict(extra.get(c, {}))) for _ in range(seeds)]
             for c, m in base.items()}
        for sc in PAPER_SCENARIOS
    }  # fmt: skip
    scenarios = {n: load_scenario(SCENARIO_DIR / f"{n}.toml") for n in PAPER_SCENARIOS}
    return Evidence(metrics, scenarios, fronts or _front_set())


def _verdicts(evidence):
    return {r.id: r.verdict for r in evaluate_claims(evidence)}


def test_claims_decide_from_the_numbers():
    evidence = _paper_like_evidence()
    results = evaluate_claims(evidence)
    assert len({r.id for r in results}) == len(CLAIMS) >= 15
    assert all(r.verdict == YES for r in results), [r.id for r in results if not r.reproduced]
    # the uk-arc steady error on the step far above the others': those claims turn to "no"
    m = evidence.metrics["paper_step"]
    m["uk-arc"] = [replace(x, steady_error=1.0) for x in m["uk-arc"]]
    v = _verdicts(evidence)
    assert v["p1p2-keeps-error"] == NO and v["p1p2p3-smallest-steady-step"] == NO
    assert v["p1p2-overshoots"] == YES and v["p1p2p3-smallest-steady-sine"] == YES


def test_a_difference_inside_the_margin_is_not_distinguishable():
    evidence = _paper_like_evidence()
    m = evidence.metrics["paper_step"]
    m["uk-p1p2@uk-arc"] = [replace(x, step=StepMetrics(0.2, 0.3, 1.05)) for x in m["uk-arc"]]
    assert _verdicts(evidence)["p1p2-overshoots"] == TIE  # 1.05 % vs 1.0 %: inside 10 %
    # seeds that disagree: no verdict either way
    m["uk-p1p2@uk-arc"] = [replace(x, step=StepMetrics(0.2, 0.3, o)) for x, o in
                           zip(m["uk-arc"], (8.0, 0.1, 8.0), strict=True)]  # fmt: skip
    assert _verdicts(evidence)["p1p2-overshoots"] == TIE


def test_front_claims_are_judged_at_matched_levels():
    """SMC's front below uk-arc's: 'SMC chatters' and 'uk-arc more accurate' both turn to no."""
    flipped = dict(FRONT_SCALE, smc=0.5)
    v = _verdicts(_paper_like_evidence(fronts=_front_set(flipped)))
    assert v["smc-chatters"] == NO and v["asmc-error-between"] == NO
    assert v["current-smoother"] == NO and v["error-below-pid-under-load"] == YES
    # within 10 % of uk-arc's front: not distinguishable
    close = dict(FRONT_SCALE, smc=1.05)
    assert _verdicts(_paper_like_evidence(fronts=_front_set(close)))["smc-chatters"] == TIE


def test_fronts_that_cross_make_the_claim_depend_on_the_operating_point():
    """PID's front steeper than uk-arc's (they cross near TV = 4 A/s): at uk-arc's point
    (TV 30) PID is more accurate, at PID's (TV 2) uk-arc is."""
    fs = _front_set(dict(FRONT_SCALE, pid=8.0), power={"pid": 2.0}, tuned_tv={"pid": 2.0})
    r = {x.id: x for x in evaluate_claims(_paper_like_evidence(fronts=fs))}
    assert r["error-below-pid-under-load"].verdict == DEPENDS
    c = r["error-below-pid-under-load"].comparisons[0]
    assert c.levels == (30.0, 2.0) and c.x[0] > c.y[0] and c.x[1] < c.y[1]
    assert "TV <= 30 A/s: " in c.describe() and "TV <= 2 A/s: " in c.describe()


def test_the_same_claims_judge_another_law_on_its_own_runs():
    """law="uk-arc-bl": its runs and its own ablations stand where uk-arc's did."""
    E = _paper_like_evidence()
    for per in E.metrics.values():
        for name in list(per):
            if "uk-arc" in name:
                per[name.replace("uk-arc", "uk-arc-bl")] = per.pop(name)
    for per in (*E.fronts.fronts.values(), *E.fronts.tuned.values()):
        per["uk-arc-bl"] = per.pop("uk-arc")
    variant = replace(E, law="uk-arc-bl")
    results = evaluate_claims(variant)
    assert all(r.verdict == YES for r in results), [r.id for r in results if not r.reproduced]
    labels = " ".join(c.label for r in results for c in r.comparisons)
    assert "uk-p1p2@uk-arc-bl" in labels and "uk-arc " not in labels
    with pytest.raises(KeyError):
        evaluate_claims(E)  # the paper's law has no runs left in this evidence


def test_claims_read_the_paper_numbers_from_the_scenarios():
    evidence = _paper_like_evidence()
    assert evidence.step_deg() == 60.0 and evidence.offset_deg() == 20.0
    r = {x.id: x for x in evaluate_claims(evidence)}
    assert "half the 60 deg step" in r["p1-fails-step"].comparisons[0].label
    assert "by construction" in r["p1-fails-step"].note


def test_claims_report_lists_every_claim_with_its_numbers():
    results = evaluate_claims(_paper_like_evidence())
    md = claims_markdown(results)
    assert md.count("\n| ") == len(results) + 1  # header row + one row per claim
    for r in results:
        assert r.comparisons and r.criterion and r.source and r.judged_on


@pytest.mark.slow
def _strict(text: str):
    """``text`` parsed as strict JSON: ``NaN``, ``Infinity`` fail the test."""
    import json

    return json.loads(text, parse_constant=lambda c: pytest.fail(f"{c} in strict JSON"))


def test_a_step_time_never_reached_is_null_listed_in_not_reached_in_strict_json():
    import math

    from cobot_uk.analysis.metrics import json_text, metrics_document

    never = _metrics(0.01, 5.0, rise=math.inf, settle=math.inf)  # it never rose nor settled
    d = never.to_dict()
    assert d["rise_time_s"] is None and d["settling_time_s"] is None
    assert d["not_reached"] == ["rise_time_s", "settling_time_s"] and d["overshoot_pct"] == 1.0
    assert "not_reached" not in _metrics(0.01, 5.0).to_dict()  # reached: its numbers, no list
    missing = replace(never, rms_error=float("nan"), extra={"sigma_min": -math.inf})
    doc = _strict(json_text(metrics_document("joint_module", "step", {"uk-p1": missing})))
    m = doc["controllers"]["uk-p1"]
    assert m["rms_error"] is None and m["sigma_min"] is None  # a missing number: null
    assert m["rise_time_s"] is None and m["not_reached"] == ["rise_time_s", "settling_time_s"]
    assert never.step.rise_time_s == math.inf  # (the typed value keeps inf: the claims' worst)


def test_reproduce_writes_everything(tmp_path):
    from cobot_uk.paper.ablation import ABLATIONS
    from cobot_uk.paper.reproduce import reproduce, write_outputs

    rep = reproduce(engine="serial", duration_scale=0.25, seeds=(0, 1))
    written = {p.name for p in write_outputs(rep, tmp_path)}
    assert {"metrics.json", "claims.json", "claims.md", "claims_uk-arc-bl.md", "ablation.md",
            "ablation.png",
            "fig3_step.png", "fig4_sine.png", "fig6_comparison.png",
            "fig7_loads.png"} <= written  # fmt: skip

    doc = _strict((tmp_path / "metrics.json").read_text())  # strict JSON: no Infinity, NaN
    assert set(doc["scenarios"]) == set(PAPER_SCENARIOS) and doc["seeds"] == [0, 1]
    step = doc["scenarios"]["paper_step"]["controllers"]["uk-arc"]
    assert {"rise_time_s", "settling_time_s", "overshoot_pct", "gains"} <= set(step)
    assert len(step["seeds"]) == 2 and step["seeds"][0]["steady_error"] == step["steady_error"]
    ablated = doc["scenarios"]["paper_step"]["controllers"]["uk-p1p2@uk-arc"]["gains"]
    assert ablated["kappa"] == step["gains"]["kappa"] and ablated["eta"] == step["gains"]["eta"]
    claims = _strict((tmp_path / "claims.json").read_text())
    assert _strict((tmp_path / "claims_uk-arc-bl.json").read_text())
    assert all(c["verdict"] in VERDICTS and c["comparisons"] for c in claims)
    assert rep.skipped == ()  # every shipped controller has tuned gains there
    names = len(CONTROLLERS) + len(ABLATIONS)
    assert len(list(Path(tmp_path, "logs").glob("*.npz"))) == len(PAPER_SCENARIOS) * names
    assert len(rep.ablation) == len(PAPER_SCENARIOS) * 2  # uk-arc and uk-arc-bl


def _scenarios_with_uk_gains(gains: dict):
    """Copies of the paper scenarios where uk-arc runs with ``gains`` (others as shipped)."""
    import tomllib

    from cobot_uk.scenario import scenario_from_mapping

    out = {}
    for name in PAPER_SCENARIOS:
        with (SCENARIO_DIR / f"{name}.toml").open("rb") as fh:
            data = tomllib.load(fh)
        data["controllers"]["uk-arc"] = dict(gains)
        out[name] = scenario_from_mapping(data, where=name)
    return out


def _p3_claims(scenarios, seeds=(0, 1), duration=4.0):
    """The claims that credit p3, judged on uk-arc and its ablations (no fronts needed)."""
    from cobot_uk.experiments.campaign import Job, run_campaign
    from cobot_uk.paper.ablation import ablation_jobs
    from cobot_uk.paper.reproduce import extra_metrics, with_seed

    jobs = []
    for name in ("paper_step", "paper_sine"):
        for seed in seeds:
            sc = with_seed(scenarios[name], seed)
            jobs.append(Job(sc, "uk-arc", duration_s=duration))
            jobs += [j for j in ablation_jobs(sc, duration) if j.label.endswith("@uk-arc")]
    metrics = {}
    for jr in run_campaign(jobs, engine="serial"):
        step = (jr.q0, jr.q_final_ref) if jr.job.scenario.task.kind == "step" else None
        m = tracking_metrics(jr.result, step=step)
        m.extra.update(extra_metrics(jr.result, jr.job.scenario))
        metrics.setdefault(jr.job.scenario.name, {}).setdefault(jr.job.name, []).append(m)
    evidence = Evidence(metrics, scenarios, None)
    by_id = {c.id: c for c in CLAIMS}
    out = {}
    for cid in ("p1p2-keeps-error", "p1p2-overshoots"):
        out[cid] = by_id[cid].evaluate(evidence).verdict
    for cid in ("p1p2p3-smallest-steady-step", "p1p2p3-smallest-steady-sine"):
        parts = by_id[cid].decide(evidence)[:2]  # the equal-gains parts (the rest: fronts)
        out[cid] = [p.verdict for p in parts]
    return out


@pytest.mark.slow
def test_the_harness_fails_when_p3_is_switched_off(monkeypatch):
    """At gains where p3 acts (the library defaults), the claims that credit p3 hold; with p3
    switched off in the controller itself, they no longer do."""
    from cobot_uk.controllers.udwadia_kalaba import UdwadiaKalabaController
    from cobot_uk.paper.claims import CREDITS_P3

    scenarios = _scenarios_with_uk_gains({})
    on = _p3_claims(scenarios)
    assert on["p1p2-keeps-error"] == YES, on
    assert on["p1p2p3-smallest-steady-step"][1] == YES, on  # uk-arc < uk-p1p2@uk-arc
    monkeypatch.setattr(UdwadiaKalabaController, "use_p3", False)
    off = _p3_claims(scenarios)
    assert set(off) == set(CREDITS_P3)
    assert off["p1p2-keeps-error"] != YES and off["p1p2-overshoots"] != YES, off
    for cid in ("p1p2p3-smallest-steady-step", "p1p2p3-smallest-steady-sine"):
        assert off[cid][1] == TIE, off  # identical runs: inside every margin
