"""Run the paper's four scenarios: every controller at its tuned gains and the UK law's
ablations at equal gains, over several plant seeds; then metrics, claims, ablation, figures.

The plant seed draws the encoders' offsets and the disturbance's phase (the scenario files ask
for a random phase), so the seeds show how much of a difference is the seed's.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from cobot_uk.analysis.metrics import (
    TrackingMetrics,
    json_text,
    metrics_document,
    tracking_metrics,
)
from cobot_uk.controllers import CONTROLLERS
from cobot_uk.data import scenarios_dir
from cobot_uk.experiments.campaign import Job, JobResult, run_campaign
from cobot_uk.paper import figures
from cobot_uk.paper.ablation import ABLATIONS, ablation_jobs, p3_share, without_p3
from cobot_uk.paper.claims import ClaimResult, Evidence, claims_markdown, evaluate_claims
from cobot_uk.paper.fronts import FRONTS_FILE, FrontSet
from cobot_uk.paper.verdict import YES, less
from cobot_uk.scenario import Scenario, load_scenario
from cobot_uk.simulation.result import RunResult

SCENARIO_DIR = scenarios_dir()
PAPER_SCENARIOS = ("paper_step", "paper_sine", "paper_sine_load05", "paper_sine_load10")
TRANSIENT_S = 2.0  # claims about the steady behaviour look at t >= 2 s
SEEDS = (0, 1, 2, 3, 4)
UK_LAWS = ("uk-arc", "uk-arc-bl")  # the laws with a p3 whose ablation is run
# the controllers the claims compare (the paper's six, and the variant judged in their place)
CLAIM_CONTROLLERS = ("uk-p1", "uk-p1p2", "uk-arc", "uk-arc-bl", "pid", "smc", "asmc")


@dataclass(frozen=True)
class Reproduction:
    results: dict[str, dict[str, RunResult]]  # scenario -> run name -> run on the first seed
    metrics: dict[str, dict[str, list[TrackingMetrics]]]  # ... -> metrics per seed
    gains: dict[str, dict[str, dict]]
    seeds: tuple[int, ...]
    claims: list[ClaimResult]  # with uk-arc as the proposed controller
    ablation: list[dict]
    variant_claims: list[ClaimResult]  # the same claims with uk-arc-bl in its place
    skipped: tuple[str, ...] = ()  # registered controllers not run (no tuned gains)


def extra_metrics(result: RunResult, scenario: Scenario) -> dict[str, float]:
    """Post-transient errors and (sines) the mean error near the peaks and elsewhere [deg]."""
    e = np.abs(np.rad2deg(result.error[:, 0]))
    late = result.time >= TRANSIENT_S
    out = {
        "max_error_after_2s": float(e[late].max()) if late.any() else float("nan"),
        "rms_error_after_2s": float(np.sqrt(np.mean(e[late] ** 2))) if late.any() else float("nan"),
    }
    if scenario.task.kind == "sine" and late.any():
        amp = np.deg2rad(float(np.atleast_1d(scenario.task.amplitude_deg)[0]))
        near = np.abs(result.q_ref[:, 0] - result.q_ref[0, 0]) > 0.9 * amp
        peaks, rest = e[late & near], e[late & ~near]
        if peaks.size and rest.size:
            out["near_peak_error"] = float(peaks.mean())
            out["off_peak_error"] = float(rest.mean())
    if "p3" in result.diagnostics and late.any():
        share = p3_share(result, TRANSIENT_S)
        out["p3_share_median"] = float(np.median(share))
        out["p3_share_p95"] = float(np.percentile(share, 95))
        out["Pi_final"] = float(result.diagnostics["Pi"][-1, 0])
    return out


def with_seed(scenario: Scenario, seed: int) -> Scenario:
    return replace(scenario, plant=replace(scenario.plant, seed=seed))


def reproduce(
    *,
    scenario_dir: Path = SCENARIO_DIR,
    controllers: Sequence[str] | None = None,
    seeds: Sequence[int] = SEEDS,
    fronts: FrontSet | Path | None = FRONTS_FILE,
    engine: str = "process",
    workers: int | None = None,
    duration_scale: float = 1.0,
    progress: Callable[[int, int, JobResult], None] | None = None,
) -> Reproduction:
    """The controllers and the ablations on every scenario and seed; claims if the paper's ran.

    ``controllers`` default: every registered controller whose gains the paper scenarios carry
    (the fair rule's); the others are listed in ``Reproduction.skipped``.
    """
    base = {name: load_scenario(scenario_dir / f"{name}.toml") for name in PAPER_SCENARIOS}
    tuned = set.intersection(*(set(sc.controllers) for sc in base.values()))
    if controllers is None:
        controllers = tuple(c for c in CONTROLLERS if c in tuned)
    skipped = tuple(c for c in CONTROLLERS if c not in controllers)
    seeds = tuple(seeds)
    jobs = []
    for sc0 in base.values():
        duration = sc0.task.duration_s * duration_scale
        for seed in seeds:
            sc = with_seed(sc0, seed)
            jobs += [Job(sc, c, duration_s=duration) for c in controllers]
            jobs += [j for j in ablation_jobs(sc, duration) if ABLATIONS[j.label][1] in controllers]
    judged = set(controllers) >= set(CLAIM_CONTROLLERS)  # the claims are judged: their fronts
    front_set = FrontSet.load(fronts) if judged and isinstance(fronts, Path) else fronts
    done = run_campaign(jobs, engine=engine, workers=workers, progress=progress)
    results: dict[str, dict[str, RunResult]] = {n: {} for n in base}
    metrics: dict[str, dict[str, list[TrackingMetrics]]] = {n: {} for n in base}
    gains: dict[str, dict[str, dict]] = {n: {} for n in base}
    for jr in done:  # in job order: seeds ascending for every run name
        sc, name = jr.job.scenario, jr.job.name
        step = (jr.q0, jr.q_final_ref) if sc.task.kind == "step" else None
        m = tracking_metrics(jr.result, step=step)
        m.extra.update(extra_metrics(jr.result, sc))
        metrics[sc.name].setdefault(name, []).append(m)
        if sc.plant.seed == seeds[0]:
            results[sc.name][name], gains[sc.name][name] = jr.result, jr.gains
    claims: list[ClaimResult] = []
    variant: list[ClaimResult] = []
    if judged:
        claims = evaluate_claims(Evidence(metrics, base, front_set))
        variant = evaluate_claims(Evidence(metrics, base, front_set, law="uk-arc-bl"))
    ablation = ablation_rows(metrics, [c for c in UK_LAWS if c in controllers])
    return Reproduction(results, metrics, gains, seeds, claims, ablation, variant, skipped)


def ablation_rows(metrics: dict[str, dict[str, list[TrackingMetrics]]], laws: Sequence[str]):
    """Per scenario and law: the law and its p3-less twin at equal gains, and p3's share."""
    rows = []
    for sc, per in metrics.items():
        for law in laws:
            twin = without_p3(law)
            if law not in per or twin not in per:
                continue

            def values(name, attr, per=per):
                return [getattr(m, attr) for m in per[name]]

            with_p3, without = values(law, "steady_error"), values(twin, "steady_error")
            verdict = less(f"steady error: {law} < {twin} on {sc}", with_p3, without, "deg")
            extra = per[law][0].extra
            rows.append({
                "scenario": sc,
                "law": law,
                "steady_with_p3": float(np.median(with_p3)),
                "steady_without_p3": float(np.median(without)),
                "rms_with_p3": float(np.median(values(law, "rms_error"))),
                "rms_without_p3": float(np.median(values(twin, "rms_error"))),
                "tv_with_p3": float(np.median(values(law, "current_tv_A_per_s"))),
                "tv_without_p3": float(np.median(values(twin, "current_tv_A_per_s"))),
                "p3_share_median": extra.get("p3_share_median", float("nan")),
                "p3_share_p95": extra.get("p3_share_p95", float("nan")),
                "Pi_final": extra.get("Pi_final", float("nan")),
                "p3_lowers_steady_error": verdict.verdict,
            })  # fmt: skip
    return rows


def ablation_markdown(rows: Sequence[dict], seeds: Sequence[int]) -> str:
    lines = [
        "# What p3 buys: each UK law against itself without p3, at the same gains",
        "",
        f"Medians over plant seeds {', '.join(map(str, seeds))}; `p3 share` is |p3| / |p1 + p2| "
        "over t >= 2 s (seed 0: median and 95th percentile); `Pi` the adaptive bound at the end; "
        "the verdict asks whether p3 lowers the steady error by more than the margin on every "
        "seed (`cobot_uk/paper/verdict.py`).",
        "",
        "| scenario | law | steady [deg] with / without p3 | rms [deg] with / without | "
        "TV [A/s] with / without | p3 share median, p95 | Pi end | p3 lowers the steady error |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['scenario']} | {r['law']} | {r['steady_with_p3']:.4g} / "
            f"{r['steady_without_p3']:.4g} | {r['rms_with_p3']:.4g} / {r['rms_without_p3']:.4g} | "
            f"{r['tv_with_p3']:.3g} / {r['tv_without_p3']:.3g} | {r['p3_share_median']:.3g}, "
            f"{r['p3_share_p95']:.3g} | {r['Pi_final']:.3g} | "
            f"{'yes' if r['p3_lowers_steady_error'] == YES else r['p3_lowers_steady_error']} |"
        )
    return "\n".join(lines) + "\n"


def write_outputs(rep: Reproduction, out: Path) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    (out / "logs").mkdir(exist_ok=True)
    written = []
    doc = {
        "paper": "Zhen et al., Robotica 2026 (leakage-type adaptive robust UK control)",
        "seeds": list(rep.seeds),
        "note": "per run name: metrics of the first seed; 'seeds' holds every seed's",
        "scenarios": {},
    }
    for name, per_name in rep.metrics.items():
        d = metrics_document("joint_module", name, {c: ms[0] for c, ms in per_name.items()})
        for c, ms in per_name.items():
            d["controllers"][c]["gains"] = rep.gains[name].get(c, {})
            d["controllers"][c]["seeds"] = [m.to_dict() for m in ms]
        doc["scenarios"][name] = d
        for c, r in rep.results[name].items():
            r.save_npz(out / "logs" / f"{name}__{c}.npz")
    path = out / "metrics.json"
    path.write_text(json_text(doc, indent=1))
    written.append(path)
    for law, results, stem in (("uk-arc", rep.claims, "claims"),
                               ("uk-arc-bl", rep.variant_claims, "claims_uk-arc-bl")):  # fmt: skip
        if not results:
            continue
        path = out / f"{stem}.json"
        claims = [c.to_dict() for c in results]
        path.write_text(json_text(claims))
        written.append(path)
        path = out / f"{stem}.md"
        path.write_text(claims_markdown(results, law))
        written.append(path)
    if rep.ablation:
        path = out / "ablation.md"
        path.write_text(ablation_markdown(rep.ablation, rep.seeds))
        written.append(path)
        written.append(figures.fig_ablation(rep.results, out / "ablation.png"))
    R = rep.results
    if all(set(figures.LABELS) <= set(R[n]) for n in PAPER_SCENARIOS):
        written += [
            figures.fig3_step(R["paper_step"], out / "fig3_step.png"),
            figures.fig4_sine(R["paper_sine"], out / "fig4_sine.png"),
            figures.fig6_comparison(R["paper_step"], R["paper_sine"], out / "fig6_comparison.png"),
            figures.fig7_loads(
                R["paper_sine_load05"], R["paper_sine_load10"], out / "fig7_loads.png"
            ),
        ]
    return written
