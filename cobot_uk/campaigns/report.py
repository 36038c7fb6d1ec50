"""A campaign's results as tables, statistics and figures.

Per run: ``runs.csv`` (and ``runs.parquet`` where pyarrow is installed): the plant, its seed,
the controller, completed / failed and the metrics. Per plant: ``plants.csv``, every drawn
parameter. Per controller: ``summary.json`` / ``summary.md``, the median and 95th percentile
of each metric over the runs that did not fail, the worst case over all its runs (failed ones
included: a diverged run is worse than any value), and its failure rate. A run fails when it
diverged or its max error left the campaign's bound; failed runs are counted and listed, never
dropped (their metrics, over what ran, are kept in the tables). Each controller is compared
with the first on the same plants (:func:`paired`): the median per-plant ratio of each metric
with a percentile-bootstrap 95 % interval, and a verdict that is a practical rule within a
stated margin, not a statistical test.
Figures: ``box_<metric>.png`` (one box per controller) and ``error_vs_parameters.png`` (the rms
error against each drawn parameter).
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np

from cobot_uk.analysis.metrics import json_text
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


def _worst(recs: list[dict], metric: str) -> dict | None:
    """The worst run of ``recs`` in ``metric``, failed runs included: a diverged run, or one
    without a finite value, is worse than any value (``worst`` None, ``diverged`` True)."""
    if not recs:
        return None

    def value(r: dict) -> float:
        x = r["metrics"].get(metric)
        return x if r["completed"] and x is not None and math.isfinite(x) else math.inf

    worst = max(recs, key=lambda r: (value(r), -r["plant"]))  # the first plant of a tie
    x = value(worst)
    return {"worst": None if math.isinf(x) else float(x), "worst_plant": worst["plant"],
            "worst_diverged": math.isinf(x)}  # fmt: skip


def summary(run: CampaignRun) -> dict:
    """Per controller: its runs, failures (and their plants), and per metric the median and
    95th percentile over the runs that did not fail and the worst over all of them, failed
    ones included (``worst_failed``: the worst run is a failed one)."""
    bound, metric = run.spec.error_bound, run.spec.judged_on
    out = {}
    for c in run.spec.controllers:
        recs = [r for r in run.records if r["controller"] == c]
        ok = [r for r in recs if not failed(r, bound, metric)]
        stats = {}
        for m in METRICS:
            vals = np.array([r["metrics"][m] for r in ok if r["metrics"].get(m) is not None])
            worst = _worst(recs, m)
            if worst is None:
                stats[m] = None
                continue
            bad = next(r for r in recs if r["plant"] == worst["worst_plant"])
            stats[m] = {"median": float(np.median(vals)) if vals.size else None,
                        "p95": float(np.percentile(vals, 95)) if vals.size else None,
                        **worst, "worst_failed": failed(bad, bound, metric)}  # fmt: skip
        out[c] = {"runs": len(recs), "failed": len(recs) - len(ok),
                  "failure_rate": (len(recs) - len(ok)) / len(recs) if recs else None,
                  "failed_plants": sorted(r["plant"] for r in recs if failed(r, bound, metric)),
                  "stats": stats}  # fmt: skip
    return out


# the bootstrap of the paired ratios: percentile intervals from this many resamples of the
# plants, from a fixed seed (the same store gives the same summary)
BOOTSTRAP_RESAMPLES = 10_000
BOOTSTRAP_SEED = 0
BOOTSTRAP_LEVEL = 0.95


def bootstrap_interval(values, statistic=np.median, resamples: int = BOOTSTRAP_RESAMPLES,
                       level: float = BOOTSTRAP_LEVEL, seed: int = BOOTSTRAP_SEED
                       ) -> tuple[float, float]:  # fmt: skip
    """The percentile-bootstrap ``level`` interval of ``statistic`` (along axis 1) of
    ``values``: the statistic of ``resamples`` resamples of the values with replacement (from
    ``seed``), and the ``(1 - level) / 2`` and ``(1 + level) / 2`` quantiles of those."""
    x = np.asarray(values, dtype=float)
    if x.ndim != 1 or not x.size or not np.all(np.isfinite(x)):
        raise ValueError(f"bootstrap_interval needs finite values, one axis, got {x!r}")
    rng = np.random.default_rng(seed)
    stats = np.empty(resamples)
    chunk = max(1, 2_000_000 // x.size)  # resamples at a time: bounded memory
    for start in range(0, resamples, chunk):
        k = min(chunk, resamples - start)
        stats[start : start + k] = statistic(x[rng.integers(0, x.size, (k, x.size))], axis=1)
    tail = (1.0 - level) / 2.0
    lo, hi = np.quantile(stats, [tail, 1.0 - tail])
    return float(lo), float(hi)


PAIRED = ("rms_error", "max_error", "steady_error", "current_tv_A_per_s")
MARGIN = 0.10  # a median paired ratio within 10 % of 1 is practically equivalent
AGREE = 0.9  # "lower" / "higher" need this share of the plants to agree
VERDICTS = ("lower", "higher", "equivalent", "mixed")


def verdict(median_ratio: float, share_lower: float, margin: float = MARGIN) -> str:
    """A practical rule on the plants at hand, not a statistical test: "lower" / "higher" when
    the median ratio is beyond ``margin`` and at least :data:`AGREE` of the plants agree,
    "equivalent" when it is within ``margin`` of 1 (practically equivalent within the
    margin), else "mixed" (beyond the margin on the median, the plants disagreeing)."""
    if median_ratio < 1 - margin and share_lower >= AGREE:
        return "lower"
    if median_ratio > 1 + margin and share_lower <= 1 - AGREE:
        return "higher"
    if abs(median_ratio - 1) <= margin:
        return "equivalent"
    return "mixed"


def paired(run: CampaignRun, reference: str | None = None) -> dict:
    """Each controller against ``reference`` (default: the first) on the same plants: the
    median per-plant ratio of each metric with its bootstrap interval
    (:func:`bootstrap_interval`), the 5th and 95th percentiles of the ratio over the plants,
    the share of plants where it is lower, and the :func:`verdict`. Plants where either run
    failed are left out (and counted)."""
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
            lo, hi = bootstrap_interval(ratio)
            entry[m] = {"median_ratio": med, "ci95": [lo, hi],
                        "p5": float(np.percentile(ratio, 5)),
                        "p95": float(np.percentile(ratio, 95)), "share_lower": lower,
                        "share_higher": float(np.mean(ratio > 1.0)),
                        "verdict": verdict(med, lower)}  # fmt: skip
        out[c] = entry
    return {"reference": ref, "margin": MARGIN, "agree": AGREE,
            "bootstrap": {"method": "percentile", "resamples": BOOTSTRAP_RESAMPLES,
                          "seed": BOOTSTRAP_SEED, "level": BOOTSTRAP_LEVEL},
            "controllers": out}  # fmt: skip


def _ratio(x: float) -> str:
    return f"{x:.3f}" if x < 10 else f"{x:.4g}"


def _verdict_cell(x: dict, agree: float) -> str:
    """The verdict as summary.md gives it: an *equivalent* one says so where the plants agree
    on a side all the same (within the margin, yet higher on every plant is not the same)."""
    if x["verdict"] != "equivalent":
        return x["verdict"]
    for side, share in (("lower", x["share_lower"]), ("higher", x.get("share_higher"))):
        if share is not None and share >= agree:
            return f"equivalent, but {side} on {share:.0%}"
    return "equivalent"


def paired_markdown(pairs: dict) -> str:
    ref, margin, agree = pairs["reference"], pairs["margin"], pairs.get("agree", AGREE)
    boot = pairs.get("bootstrap", {"resamples": BOOTSTRAP_RESAMPLES, "seed": BOOTSTRAP_SEED,
                                   "level": BOOTSTRAP_LEVEL})  # fmt: skip
    level = f"{boot['level']:.0%}".replace("%", " %")
    lines = [
        f"## Each controller against {ref}, plant by plant",
        "",
        f"On the plants where neither run failed: the median of the per-plant ratio (controller "
        f"/ {ref}), its {level} interval (percentile bootstrap over the plants, "
        f"{boot['resamples']} resamples, seed {boot['seed']}: how firmly these plants place "
        "the median), the ratio's spread over the plants (5th-95th percentile) and the share "
        "of plants where it is lower.",
        "",
        f"The verdict is a practical rule on these plants, not a statistical test: *lower* or "
        f"*higher* when the median ratio is beyond {margin:.0%} of 1 and at least "
        f"{agree:.0%} of the plants agree; *equivalent* when the median ratio is within "
        f"{margin:.0%} of 1 (practically equivalent within that margin, whatever the spread), "
        f"*equivalent, but higher on ...* where at least {agree:.0%} of the plants are on one "
        "side all the same; *mixed* otherwise (beyond the margin on the median, the plants "
        "disagreeing).",
        "",
        f"| controller | metric | median ratio | {level} interval | plants 5th-95th | lower on "
        "| verdict |",
        "|---|---|---|---|---|---|---|",
    ]
    for c, e in pairs["controllers"].items():
        for m in PAIRED:
            x = e[m]
            if x is None:
                lines.append(f"| {c} | {m} | - | - | - | - | - |")
                continue
            lo, hi = x["ci95"]
            lines.append(f"| {c} | {m} | {_ratio(x['median_ratio'])} | {_ratio(lo)}-{_ratio(hi)} | "
                         f"{x['p5']:.2f}-{x['p95']:.2f} | {x['share_lower']:.0%} of "
                         f"{e['plants']} | {_verdict_cell(x, agree)} |")  # fmt: skip
    left = {c: e["left_out"] for c, e in pairs["controllers"].items() if e["left_out"]}
    if left:
        lines += ["", "Plants left out (a failed run on either side): " + ", ".join(
            f"{c} {n}" for c, n in left.items()) + "."]  # fmt: skip
    return "\n".join(lines) + "\n"


TABLE = ("rms_error", "max_error", "steady_error", "current_tv_A_per_s")  # summary.md's columns


def _stat_cell(x: dict | None) -> str:
    """``median / p95 / worst``: the worst case over every run, a failed one marked."""
    if x is None:
        return "-"

    def num(v):
        return "-" if v is None else f"{v:.3g}"

    if x["worst_diverged"]:
        worst = f"diverged (plant {x['worst_plant']})"
    elif x["worst_failed"]:
        worst = f"{x['worst']:.3g} (failed, plant {x['worst_plant']})"
    else:
        worst = num(x["worst"])
    return f"{num(x['median'])} / {num(x['p95'])} / {worst}"


def summary_markdown(run: CampaignRun, stats: dict, unit: str) -> str:
    spec = run.spec
    lines = [
        f"# Campaign: {spec.robot} / {spec.task}, {spec.samples} plants, seed {spec.seed}",
        "",
        f"A run fails when it diverges or its {spec.judged_on.replace('_', ' ')} exceeds "
        f"{spec.error_bound:g} {unit}; failed runs are counted here and listed in "
        "summary.json. Each cell is the median / 95th percentile over the runs that did not "
        "fail / the worst case over all runs, failed ones included (marked; a diverged run "
        "is worse than any value).",
        "",
        f"| controller | rms error [{unit}] | max error [{unit}] | steady error [{unit}] | "
        "TV i_q [A/s] | failed |",
        "|---|---|---|---|---|---|",
    ]
    for c, s in stats.items():
        cells = " | ".join(_stat_cell(s["stats"][m]) for m in TABLE)
        lines.append(f"| {c} | {cells} | {s['failed']} of {s['runs']} |")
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
    written.append(write_text_atomic(folder / "summary.json", json_text(doc)))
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
