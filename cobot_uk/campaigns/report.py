"""A campaign's results as tables, statistics and figures.

Per run: ``runs.csv`` (and ``runs.parquet`` where pyarrow is installed): the plant, its seed,
the controller, completed / failed and the metrics. Per plant: ``plants.csv``, every drawn
parameter. Per controller: ``summary.json`` / ``summary.md``, the median, 95th percentile and
worst case of each metric over all its runs, and its failure rate. A run fails when it diverged
or its max error left the campaign's bound; failed runs are counted and listed, never dropped
(their metrics, over what ran, are kept in the tables but not mixed into the statistics).
Figures: ``box_<metric>.png`` (one box per controller) and ``error_vs_parameters.png`` (the rms
error against each drawn parameter).
"""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

import numpy as np

from cobot_uk.campaigns.run import METRICS, CampaignRun
from cobot_uk.outputs import write_text_atomic

SCALARS = ("payload_kg", "link_mass_scale_mean", "friction_scale_mean", "R_scale_mean",
           "L_scale_mean", "k_t_scale_mean", "disturbance_amplitude",
           "disturbance_frequency_hz")  # fmt: skip


def failed(record: dict, bound: float, metric: str = "max_error") -> bool:
    """Diverged, or ``metric`` missing or beyond ``bound``."""
    err = record["metrics"].get(metric)
    return not record["completed"] or err is None or not math.isfinite(err) or err > bound


def run_rows(run: CampaignRun) -> list[dict]:
    bound, metric = run.spec.error_bound, run.spec.judged_on
    rows = []
    for r in sorted(run.records, key=lambda r: (r["plant"], run.spec.controllers.index(
            r["controller"]))):  # fmt: skip
        row = {"plant": r["plant"], "plant_seed": r["plant_seed"], "controller": r["controller"],
               "completed": r["completed"], "failed": failed(r, bound, metric),
               "steps": r["steps"],
               "key": r["key"]}  # fmt: skip
        row.update({m: r["metrics"].get(m) for m in METRICS})
        row["message"] = r["message"]
        rows.append(row)
    return rows


def summary(run: CampaignRun) -> dict:
    bound, metric = run.spec.error_bound, run.spec.judged_on
    out = {}
    for c in run.spec.controllers:
        recs = [r for r in run.records if r["controller"] == c]
        ok = [r for r in recs if not failed(r, bound, metric)]
        stats = {}
        for m in METRICS:
            vals = np.array([r["metrics"][m] for r in ok if r["metrics"].get(m) is not None])
            stats[m] = ({"median": float(np.median(vals)), "p95": float(np.percentile(vals, 95)),
                         "worst": float(vals.max())} if vals.size else None)  # fmt: skip
        out[c] = {"runs": len(recs), "failed": len(recs) - len(ok),
                  "failure_rate": (len(recs) - len(ok)) / len(recs) if recs else None,
                  "failed_plants": sorted(r["plant"] for r in recs if failed(r, bound, metric)),
                  "stats": stats}  # fmt: skip
    return out


PAIRED = ("rms_error", "max_error", "steady_error", "current_tv_A_per_s")
MARGIN = 0.10  # a paired ratio within 10 % of 1 on the median is "not distinguishable"


def paired(run: CampaignRun, reference: str | None = None) -> dict:
    """Each controller against ``reference`` (default: the first) on the same plants: the
    median, 5th and 95th percentiles of the per-plant ratio of each metric, the share of
    plants where it is lower, and a verdict: "lower" / "higher" when the median ratio is
    beyond 10 % and at least 90 % of the plants agree, else "not distinguishable". Plants where
    either run failed are left out (and counted)."""
    bound, metric = run.spec.error_bound, run.spec.judged_on
    ref = reference or run.spec.controllers[0]
    by: dict[str, dict[int, dict]] = {}
    for r in run.records:
        by.setdefault(r["controller"], {})[r["plant"]] = r
    out = {}
    for c in run.spec.controllers:
        if c == ref:
            continue
        common = [p for p in by.get(ref, {}) if p in by.get(c, {})
                  and not failed(by[ref][p], bound, metric)
                  and not failed(by[c][p], bound, metric)]  # fmt: skip
        entry = {"plants": len(common), "left_out": len(by.get(ref, {})) - len(common)}
        for m in PAIRED:
            pairs = [(by[c][p]["metrics"].get(m), by[ref][p]["metrics"].get(m)) for p in common]
            ratio = np.array([a / b for a, b in pairs if a is not None and b and b > 0])
            if not ratio.size:
                entry[m] = None
                continue
            med, lower = float(np.median(ratio)), float(np.mean(ratio < 1.0))
            if med < 1 - MARGIN and lower >= 0.9:
                verdict = "lower"
            elif med > 1 + MARGIN and lower <= 0.1:
                verdict = "higher"
            else:
                verdict = "not distinguishable"
            entry[m] = {"median_ratio": med, "p5": float(np.percentile(ratio, 5)),
                        "p95": float(np.percentile(ratio, 95)), "share_lower": lower,
                        "verdict": verdict}  # fmt: skip
        out[c] = entry
    return {"reference": ref, "margin": MARGIN, "controllers": out}


def paired_markdown(pairs: dict) -> str:
    ref = pairs["reference"]
    lines = [
        f"Each controller against {ref} on the same plants: the median per-plant ratio "
        f"(5th-95th percentile), the share of plants where it is lower, and the verdict "
        f"(beyond {pairs['margin']:.0%} on the median with 90 % of the plants agreeing, else "
        "not distinguishable).",
        "",
        "| controller | " + " | ".join(f"{m} / {ref}" for m in PAIRED) + " |",
        "|---" * (len(PAIRED) + 1) + "|",
    ]
    for c, e in pairs["controllers"].items():
        cells = []
        for m in PAIRED:
            x = e[m]
            if x is None:
                cells.append("-")
                continue
            spread = f"({x['p5']:.2f}-{x['p95']:.2f})"
            cells.append(f"{x['median_ratio']:.2f} {spread}, {x['share_lower']:.0%} lower: "
                         f"{x['verdict']}")  # fmt: skip
        lines.append(f"| {c} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def summary_markdown(run: CampaignRun, stats: dict, unit: str) -> str:
    spec = run.spec
    lines = [
        f"# Campaign: {spec.robot} / {spec.task}, {spec.samples} plants, seed {spec.seed}",
        "",
        f"A run fails when it diverges or its {spec.judged_on.replace('_', ' ')} exceeds "
        f"{spec.error_bound:g} {unit}; "
        "failed runs are counted here and listed in summary.json, and left out of the "
        "statistics. Median / 95th percentile / worst over the plants that did not fail.",
        "",
        f"| controller | rms error [{unit}] | max error [{unit}] | steady error [{unit}] | "
        "TV i_q [A/s] | failed |",
        "|---|---|---|---|---|---|",
    ]
    for c, s in stats.items():

        def cell(m, s=s):
            x = s["stats"][m]
            return "-" if x is None else f"{x['median']:.3g} / {x['p95']:.3g} / {x['worst']:.3g}"

        lines.append(f"| {c} | {cell('rms_error')} | {cell('max_error')} | "
                     f"{cell('steady_error')} | {cell('current_tv_A_per_s')} | "
                     f"{s['failed']} of {s['runs']} |")  # fmt: skip
    return "\n".join(lines) + "\n"


def _csv(rows: list[dict]) -> str:
    if not rows:
        return ""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]))
    writer.writeheader()
    writer.writerows(rows)
    return buf.getvalue()


def write_report(run: CampaignRun, folder: Path, unit: str = "deg", plots: bool = True
                 ) -> list[Path]:  # fmt: skip
    """Write the tables, the statistics and the figures into ``folder`` (each atomically)."""
    folder = Path(folder)
    rows = run_rows(run)
    plants = [{"plant": p.index, "plant_seed": p.seed, **p.parameters} for p in run.plants]
    written = [write_text_atomic(folder / "runs.csv", _csv(rows)),
               write_text_atomic(folder / "plants.csv", _csv(plants))]  # fmt: skip
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        pa = None
    if pa is not None and rows:
        for name, table in (("runs", rows), ("plants", plants)):
            tmp = folder / f".{name}.parquet.tmp"
            pq.write_table(pa.Table.from_pylist(table), tmp)
            tmp.replace(folder / f"{name}.parquet")
            written.append(folder / f"{name}.parquet")
    stats = summary(run)
    pairs = paired(run)
    doc = {"controllers": stats, "paired": pairs}
    written.append(write_text_atomic(folder / "summary.json", json.dumps(doc, indent=2)))
    text = summary_markdown(run, stats, unit) + "\n" + paired_markdown(pairs)
    written.append(write_text_atomic(folder / "summary.md", text))
    if plots and rows:
        written += _plots(run, rows, plants, folder, unit)
    return written


def _plots(run, rows, plants, folder: Path, unit: str) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(run.spec.controllers)
    out = []
    for metric, label in (("rms_error", f"rms error [{unit}]"),
                          ("max_error", f"max error [{unit}]"),
                          ("current_tv_A_per_s", "current TV [A/s]")):  # fmt: skip
        data = [[r[metric] for r in rows if r["controller"] == c and not r["failed"]
                 and r[metric] is not None] for c in names]  # fmt: skip
        fig, ax = plt.subplots(figsize=(1.2 * len(names) + 2, 3.6))
        ax.boxplot([d if d else [np.nan] for d in data], tick_labels=names, showfliers=True)
        ax.set_ylabel(label)
        if metric == "current_tv_A_per_s" or (min(map(min, [d for d in data if d]),
                                                  default=1.0) > 0):  # fmt: skip
            ax.set_yscale("log")
        for i, c in enumerate(names):
            nfail = sum(1 for r in rows if r["controller"] == c and r["failed"])
            if nfail:
                ax.annotate(f"{nfail} failed", (i + 1, 1.0), xycoords=("data", "axes fraction"),
                            ha="center", va="bottom", fontsize=7, color="C3")  # fmt: skip
        ax.set_title(f"{run.spec.robot} / {run.spec.task}: {len(plants)} plants")
        fig.tight_layout()
        path = folder / f"box_{metric}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        out.append(path)
    by_plant = {p["plant"]: p for p in plants}
    fig, axes = plt.subplots(2, 4, figsize=(13, 6), sharey=True)
    for ax, param in zip(axes.flat, SCALARS, strict=True):
        for k, c in enumerate(names):
            pts = [
                (by_plant[r["plant"]][param], r["rms_error"])
                for r in rows
                if r["controller"] == c and not r["failed"] and r["rms_error"] is not None
            ]
            if pts:
                x, y = zip(*pts, strict=True)
                ax.scatter(x, y, s=6, color=f"C{k}", label=c, alpha=0.7)
        ax.set_xlabel(param)
        ax.set_yscale("log")
    axes[0, 0].set_ylabel(f"rms error [{unit}]")
    axes[1, 0].set_ylabel(f"rms error [{unit}]")
    axes[0, 0].legend(fontsize=7, markerscale=2)
    fig.tight_layout()
    path = folder / "error_vs_parameters.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    out.append(path)
    return out
