"""Figures in the spirit of the paper's Figs. 3, 4, 6 and 7 (one PNG each, with insets)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from cobot_uk.simulation.result import RunResult

LABELS = {
    "uk-p1": "p1",
    "uk-p1p2": "p1+p2",
    "uk-arc": "p1+p2+p3",
    "uk-arc-bl": "p1+p2+p3, layer ~ Pi (variant)",
    "pid": "PID",
    "smc": "SMC",
    "asmc": "ASMC",
    "ctc": "CTC",
}
COLORS = {
    "uk-p1": "tab:gray",
    "uk-p1p2": "tab:orange",
    "uk-arc": "tab:red",
    "uk-arc-bl": "tab:pink",
    "pid": "tab:blue",
    "smc": "tab:green",
    "asmc": "tab:purple",
    "ctc": "tab:brown",
}
EXPERIMENT = ("uk-arc", "pid", "smc")  # the controllers of the paper's experiments (Figs. 6-7)
CURRENT_ORDER = ("smc", "pid", "uk-arc")  # drawn so the smoother traces stay visible on top

Results = Mapping[str, RunResult]


def _deg(x: np.ndarray) -> np.ndarray:
    return np.rad2deg(x[:, 0])


def _lines(ax, results: Results, names: Sequence[str], what: str, lw: float = 1.1) -> None:
    for name in names:
        r = results[name]
        y = {"q": lambda r: _deg(r.q), "e": lambda r: _deg(r.error), "i": lambda r: r.current[:, 0]}
        ax.plot(r.time, y[what](r), color=COLORS[name], lw=lw, label=LABELS[name])


def _reference(ax, results: Results) -> None:
    r = next(iter(results.values()))
    ax.plot(r.time, _deg(r.q_ref), "k--", lw=1.3, label="reference")


def _inset(ax, results, names, what, xlim, ylim, loc=(0.55, 0.12, 0.4, 0.38), ref=False):
    sub = ax.inset_axes(loc)
    if ref:
        _reference(sub, results)
    _lines(sub, results, names, what, lw=0.9)
    sub.set_xlim(*xlim)
    sub.set_ylim(*ylim)
    sub.tick_params(labelsize=7)
    sub.grid(alpha=0.3)
    ax.indicate_inset_zoom(sub, edgecolor="0.4")
    return sub


def _window(results, names, what, t0, t1, pad=0.15):
    """y-range of the named traces over [t0, t1] (over the whole run if it is shorter)."""
    vals = []
    for n in names:
        r = results[n]
        m = (r.time >= t0) & (r.time <= t1)
        y = {"q": _deg(r.q), "e": _deg(r.error), "i": r.current[:, 0]}[what]
        vals.append(y[m] if m.any() else y)
    v = np.concatenate(vals)
    lo, hi = float(v.min()), float(v.max())
    span = max(hi - lo, 1e-3)
    return lo - pad * span, hi + pad * span


def _setpoint_window(results, names):
    """y-range of the set-point band: from 3 deg below the target to just over the peak."""
    target = float(np.rad2deg(next(iter(results.values())).q_ref[-1, 0]))
    peak = max(float(_deg(results[n].q).max()) for n in names)
    return target - 3.0, max(peak, target) + 0.5


def _finish(fig, axes, path: Path) -> Path:
    for ax in np.atleast_1d(axes).ravel():
        ax.grid(alpha=0.3)
        ax.set_xlabel("time [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def fig3_step(results: Results, path: Path) -> Path:
    """Fig. 3: step response of every controller, zoom near the set point."""
    names = [n for n in LABELS if n in results]
    fig, ax = plt.subplots(figsize=(9, 5))
    _reference(ax, results)
    _lines(ax, results, names, "q")
    ax.set_ylabel("joint angle [deg]")
    ax.set_title("Step response (paper_step): q_d = 60 deg from q(0) = 0")
    ax.legend(loc="center right", fontsize=8)
    zoomed = [n for n in names if n != "uk-p1"]
    _inset(ax, results, zoomed, "q", (0.1, 1.5), _setpoint_window(results, zoomed),
           loc=(0.42, 0.1, 0.33, 0.45), ref=True)  # fmt: skip
    return _finish(fig, ax, path)


def fig4_sine(results: Results, path: Path) -> Path:
    """Fig. 4: (a) sine tracking, (b) tracking error, with zooms."""
    names = [n for n in LABELS if n in results]
    fig, (a, b) = plt.subplots(2, 1, figsize=(9, 8))
    _reference(a, results)
    _lines(a, results, names, "q")
    a.set_ylabel("joint angle [deg]")
    a.set_title("(a) Sine tracking (paper_sine), 20 deg initial offset")
    a.legend(loc="lower left", fontsize=8, ncol=2)
    zoomed = [n for n in names if n != "uk-p1"]
    _inset(a, results, zoomed, "q", (4.7, 5.3), _window(results, zoomed, "q", 4.7, 5.3),
           loc=(0.6, 0.62, 0.35, 0.34), ref=True)  # fmt: skip
    _lines(b, results, names, "e")
    b.set_ylabel("tracking error [deg]")
    b.set_title("(b) Tracking error")
    b.set_ylim(*_window(results, zoomed, "e", 0.0, 10.0, pad=0.05))
    _inset(b, results, zoomed, "e", (3.0, 10.0), _window(results, zoomed, "e", 3.0, 10.0),
           loc=(0.35, 0.08, 0.6, 0.4))  # fmt: skip
    b.legend(loc="upper right", fontsize=8, ncol=3)
    return _finish(fig, (a, b), path)


def fig6_comparison(step: Results, sine: Results, path: Path) -> Path:
    """Fig. 6: (a) step, (b) sine tracking, (c) current, (d) error; p1+p2+p3 vs PID vs SMC."""
    names = EXPERIMENT
    fig, axes = plt.subplots(2, 2, figsize=(12, 8))
    a, b, c, d = axes.ravel()
    _reference(a, step)
    _lines(a, step, names, "q")
    a.set_title("(a) Step response")
    a.set_ylabel("joint angle [deg]")
    _inset(a, step, names, "q", (0.1, 1.5), _setpoint_window(step, names),
           loc=(0.45, 0.1, 0.5, 0.45), ref=True)  # fmt: skip
    _reference(b, sine)
    _lines(b, sine, names, "q")
    b.set_title("(b) Sine tracking")
    b.set_ylabel("joint angle [deg]")
    _inset(b, sine, names, "q", (4.8, 5.2), _window(sine, names, "q", 4.8, 5.2),
           loc=(0.62, 0.62, 0.35, 0.34), ref=True)  # fmt: skip
    _lines(c, sine, CURRENT_ORDER, "i", lw=0.7)
    c.set_ylim(*_window(sine, names, "i", 2.0, 10.0, pad=0.1))
    c.legend(loc="upper right", fontsize=8)
    c.set_title("(c) q-axis current, sine, no load (t >= 2 s scale)")
    c.set_ylabel("i_q [A]")
    _lines(d, sine, names, "e")
    d.set_title("(d) Tracking error, sine, no load")
    d.set_ylabel("error [deg]")
    d.set_ylim(*_window(sine, names, "e", 2.0, 10.0, pad=0.3))
    a.legend(loc="center right", fontsize=8)
    return _finish(fig, axes, path)


def fig7_loads(load05: Results, load10: Results, path: Path) -> Path:
    """Fig. 7: errors and currents with 0.5 kg and 1 kg tip loads."""
    names = EXPERIMENT
    fig, axes = plt.subplots(2, 2, figsize=(12, 8))
    a, b, c, d = axes.ravel()
    for ax_e, ax_i, res, load in ((a, b, load05, "0.5"), (c, d, load10, "1")):
        _lines(ax_e, res, names, "e")
        ax_e.set_ylim(*_window(res, names, "e", 2.0, 10.0, pad=0.3))
        ax_e.axhline(0.2, color="k", lw=0.6, ls=":")
        ax_e.axhline(-0.2, color="k", lw=0.6, ls=":")
        ax_e.set_ylabel("error [deg]")
        ax_e.set_title(f"({'a' if load == '0.5' else 'c'}) Tracking error, {load} kg load")
        _lines(ax_i, res, CURRENT_ORDER, "i", lw=0.7)
        ax_i.set_ylim(*_window(res, names, "i", 2.0, 10.0, pad=0.1))
        ax_i.set_ylabel("i_q [A]")
        ax_i.set_title(f"({'b' if load == '0.5' else 'd'}) q-axis current, {load} kg load")
        ax_i.legend(loc="upper right", fontsize=8)
    a.legend(loc="upper right", fontsize=8)
    return _finish(fig, axes, path)


def fig_ablation(results: Mapping[str, Results], path: Path) -> Path:
    """What p3 does over a run: the adaptive gains iota and p3's share |p3| / |p1 + p2| of the
    UK laws, with the error of each law and of its p3-less twin at the same gains."""
    from cobot_uk.paper.ablation import p3_share, without_p3

    cols = [s for s in ("paper_sine", "paper_sine_load10") if s in results]
    fig, axes = plt.subplots(3, len(cols), figsize=(6 * len(cols), 9), squeeze=False)
    for j, sc in enumerate(cols):
        res = results[sc]
        for law in ("uk-arc", "uk-arc-bl"):
            if law not in res:
                continue
            r, color = res[law], COLORS[law]
            iota = r.diagnostics["iota"]
            for i, ls in zip(range(iota.shape[1]), ("-", "--", ":"), strict=False):
                axes[0, j].semilogy(r.time, iota[:, i], color=color, ls=ls, lw=1.0,
                                    label=f"{LABELS[law]}: iota_{i}")  # fmt: skip
            axes[1, j].semilogy(r.time, np.maximum(p3_share(r), 1e-9), color=color, lw=0.6,
                                label=LABELS[law])  # fmt: skip
            axes[2, j].plot(r.time, _deg(r.error), color=color, lw=1.0, label=LABELS[law])
            twin = res.get(without_p3(law))
            if twin is not None:
                axes[2, j].plot(twin.time, _deg(twin.error), color=color, lw=1.0, ls="--",
                                label=f"{LABELS[law]} without p3")  # fmt: skip
        axes[0, j].set_title(f"{sc}: the adaptive gains iota (eq. 36)")
        axes[1, j].set_title("p3's share |p3| / |p1 + p2|")
        axes[2, j].set_title("tracking error, with p3 (solid) and without (dashed), same gains")
        axes[2, j].set_ylim(*_window(res, [n for n in ("uk-arc", "uk-arc-bl") if n in res], "e",
                                     TRANSIENT_VIEW, 1e9, pad=1.0))  # fmt: skip
        axes[2, j].set_ylabel("error [deg]")
        for ax in axes[:, j]:
            ax.legend(fontsize=7, loc="upper right")
    return _finish(fig, axes, path)


TRANSIENT_VIEW = 2.0  # the error panel's scale is set by t >= 2 s
