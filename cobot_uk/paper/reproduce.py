"""Run the paper's four scenarios with all seven controllers; metrics, claims, figures."""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cobot_uk.analysis.metrics import (
    TrackingMetrics,
    json_default,
    metrics_document,
    tracking_metrics,
)
from cobot_uk.controllers import CONTROLLERS
from cobot_uk.experiments.campaign import Job, JobResult, run_campaign
from cobot_uk.paper import figures
from cobot_uk.paper.claims import ClaimResult, claims_markdown, evaluate_claims
from cobot_uk.scenario import Scenario, load_scenario
from cobot_uk.simulation.result import RunResult

SCENARIO_DIR = Path(__file__).resolve().parents[2] / "scenarios"
PAPER_SCENARIOS = ("paper_step", "paper_sine", "paper_sine_load05", "paper_sine_load10")
TRANSIENT_S = 2.0  # claims about the steady behaviour look at t >= 2 s


@dataclass(frozen=True)
class Reproduction:
    results: dict[str, dict[str, RunResult]]  # scenario -> controller -> run
    metrics: dict[str, dict[str, TrackingMetrics]]
    gains: dict[str, dict[str, dict]]
    claims: list[ClaimResult]


def extra_metrics(result: RunResult, scenario: Scenario) -> dict[str, float]:
    """Post-transient errors and (sines) how the error concentrates near the peaks [deg]."""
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
            out["peak_error_ratio"] = float(peaks.mean() / max(rest.mean(), 1e-12))
    return out


def reproduce(
    *,
    scenario_dir: Path = SCENARIO_DIR,
    controllers: Sequence[str] = tuple(CONTROLLERS),
    engine: str = "process",
    workers: int | None = None,
    duration_scale: float = 1.0,
    progress: Callable[[int, int, JobResult], None] | None = None,
) -> Reproduction:
    scenarios = {name: load_scenario(scenario_dir / f"{name}.toml") for name in PAPER_SCENARIOS}
    jobs = [
        Job(sc, c, duration_s=sc.task.duration_s * duration_scale)
        for sc in scenarios.values()
        for c in controllers
    ]
    done = run_campaign(jobs, engine=engine, workers=workers, progress=progress)
    results: dict[str, dict[str, RunResult]] = {n: {} for n in scenarios}
    metrics: dict[str, dict[str, TrackingMetrics]] = {n: {} for n in scenarios}
    gains: dict[str, dict[str, dict]] = {n: {} for n in scenarios}
    for jr in done:
        sc, c = jr.job.scenario, jr.job.controller
        step = (jr.q0, jr.q_final_ref) if sc.task.kind == "step" else None
        m = tracking_metrics(jr.result, step=step)
        m.extra.update(extra_metrics(jr.result, sc))
        results[sc.name][c], metrics[sc.name][c], gains[sc.name][c] = jr.result, m, jr.gains
    claims = evaluate_claims(metrics) if set(controllers) >= set(CONTROLLERS) else []
    return Reproduction(results, metrics, gains, claims)


def write_outputs(rep: Reproduction, out: Path) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    (out / "logs").mkdir(exist_ok=True)
    written = []
    doc = {"paper": "Zhen et al., Robotica 2026 (leakage-type adaptive robust UK control)"}
    doc["scenarios"] = {}
    for name, per_ctrl in rep.metrics.items():
        d = metrics_document("joint_module", name, per_ctrl)
        for c in per_ctrl:
            d["controllers"][c]["gains"] = rep.gains[name][c]
        doc["scenarios"][name] = d
        for c, r in rep.results[name].items():
            r.save_npz(out / "logs" / f"{name}__{c}.npz")
    path = out / "metrics.json"
    path.write_text(json.dumps(doc, indent=2, default=json_default))
    written.append(path)
    if rep.claims:
        path = out / "claims.json"
        path.write_text(json.dumps([c.to_dict() for c in rep.claims], indent=2))
        written.append(path)
        path = out / "claims.md"
        path.write_text(claims_markdown(rep.claims))
        written.append(path)
    R = rep.results
    if all(len(R[n]) == len(CONTROLLERS) for n in PAPER_SCENARIOS):
        written += [
            figures.fig3_step(R["paper_step"], out / "fig3_step.png"),
            figures.fig4_sine(R["paper_sine"], out / "fig4_sine.png"),
            figures.fig6_comparison(R["paper_step"], R["paper_sine"], out / "fig6_comparison.png"),
            figures.fig7_loads(
                R["paper_sine_load05"], R["paper_sine_load10"], out / "fig7_loads.png"
            ),
        ]
    return written
