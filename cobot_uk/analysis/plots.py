"""PNG plots of runs: tracking, tracking error and q-axis current, one panel per joint (per
end-effector axis, or per row of a constraint of one's own)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from cobot_uk.analysis import PLOT_FILES  # here for the callers that ask plots for it
from cobot_uk.outputs.folder import replaced_atomically
from cobot_uk.simulation.result import RunResult


def _panels(n: int, title: str):
    cols = 1 if n == 1 else 2
    rows = int(np.ceil(n / cols))
    fig, axes = plt.subplots(
        rows, cols, figsize=(8 if n == 1 else 12, 3.6 if n == 1 else 2.4 * rows), squeeze=False
    )
    fig.suptitle(title)
    flat = axes.ravel()
    for ax in flat[n:]:
        ax.set_visible(False)
    return fig, flat[:n]


def _legend(ax) -> None:
    """The panel's legend, where it has a labelled line (a run stopped at its first step has
    none)."""
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8, ncol=2)


def _save(fig, path: Path) -> Path:
    """``fig`` as ``path``, written whole or not at all (a Ctrl-C while it is written)."""
    try:
        fig.tight_layout()
        with replaced_atomically(path) as tmp:
            fig.savefig(tmp, dpi=110, format=path.suffix.lstrip(".") or "png")
    finally:
        plt.close(fig)
    return path


def plot_tracking(results: Sequence[RunResult], path: str | Path, title: str = "Tracking") -> Path:
    n = len(results[0].joint_names)
    fig, axes = _panels(n, title)
    ref = results[0]
    for j, ax in enumerate(axes):
        if len(ref.q_ref):
            ax.plot(ref.time, np.rad2deg(ref.q_ref[:, j]), "k--", lw=1.4, label="reference")
        for r in results:
            ax.plot(r.time, np.rad2deg(r.q[:, j]), lw=1.0, label=r.controller)
        ax.set_ylabel(f"{ref.joint_names[j]} [deg]")
        ax.set_xlabel("time [s]")
        ax.grid(alpha=0.3)
    _legend(axes[0])
    return _save(fig, Path(path))


def plot_error(
    results: Sequence[RunResult], path: str | Path, title: str = "Tracking error"
) -> Path:
    n = len(results[0].joint_names)
    fig, axes = _panels(n, title)
    for j, ax in enumerate(axes):
        for r in results:
            if len(r.q_ref):
                ax.plot(r.time, np.rad2deg(r.error[:, j]), lw=1.0, label=r.controller)
        ax.set_ylabel(f"{results[0].joint_names[j]} error [deg]")
        ax.set_xlabel("time [s]")
        ax.grid(alpha=0.3)
        # zoom on the tail, where the controllers differ, unless the whole run is small
        tails = [np.rad2deg(r.error[len(r.time) // 4 :, j]) for r in results if len(r.q_ref)]
        if tails:
            lim = max(float(np.abs(t).max()) for t in tails if len(t)) * 1.2 + 1e-6
            ax.set_ylim(-lim, lim)
    _legend(axes[0])
    return _save(fig, Path(path))


def plot_current(
    results: Sequence[RunResult], path: str | Path, title: str = "q-axis current"
) -> Path:
    n = len(results[0].joint_names)
    fig, axes = _panels(n, title)
    for j, ax in enumerate(axes):
        for r in results:
            ax.plot(r.time, r.current[:, j], lw=0.8, label=r.controller)
        ax.set_ylabel(f"{results[0].joint_names[j]} i_q [A]")
        ax.set_xlabel("time [s]")
        ax.grid(alpha=0.3)
    _legend(axes[0])
    return _save(fig, Path(path))


def _task_rows(r: RunResult, unit: str, scale: float) -> np.ndarray:
    """Norm of the end-effector error rows of ``unit`` ("m" or "rad"), times ``scale``."""
    units = np.array(r.task.units, dtype=object)
    return np.linalg.norm(r.task.error[:, units == unit], axis=1) * scale


def plot_task_tracking(results: Sequence[RunResult], path: str | Path,
                       title: str = "End-effector position") -> Path:  # fmt: skip
    """x, y, z of the end effector against the path's, one panel per axis [m]."""
    fig, axes = _panels(3, title)
    ref = results[0].task
    for i, ax in enumerate(axes):
        if len(ref.reference):
            ax.plot(results[0].time, ref.reference[:, i], "k--", lw=1.4, label="reference")
        for r in results:
            if len(r.task.position):
                ax.plot(r.time, r.task.position[:, i], lw=1.0, label=r.controller)
        ax.set_ylabel(f"{'xyz'[i]} [m]")
        ax.set_xlabel("time [s]")
        ax.grid(alpha=0.3)
    _legend(axes[0])
    return _save(fig, Path(path))


ROW_SCALES = {"m": (1e3, "mm"), "rad": (180.0 / np.pi, "deg")}  # a row's unit as plotted


def constraint_rows_figure(results: Sequence[RunResult],
                           title: str = "Constraint rows") -> plt.Figure:  # fmt: skip
    """One panel per row of a constraint without a path: the row's error ``e`` (mm, deg or its
    own unit) where the constraint gives error coordinates, else its residual
    ``(A qdot - b)_i`` (SI). The figure is returned open; :func:`plot_constraint_rows` saves it."""
    task = results[0].task
    errors = bool(task.units)
    n = len(task.units) if errors else task.residual_rows.shape[1]
    fig, axes = _panels(n, title)
    for i, ax in enumerate(axes):
        if errors:
            unit = task.units[i]
            scale, shown = ROW_SCALES.get(unit, (1.0, unit))
            label = f"row {i} error [{shown}]"
        else:
            scale, label = 1.0, f"row {i}: A qdot - b [SI]"
        for r in results:
            rows = r.task.error if errors else r.task.residual_rows
            ax.plot(r.time, rows[:, i] * scale, lw=1.0, label=r.controller)
        ax.axhline(0.0, color="k", lw=0.6, ls="--")
        ax.set_ylabel(label)
        ax.set_xlabel("time [s]")
        ax.grid(alpha=0.3)
    _legend(axes[0])
    return fig


def plot_constraint_rows(results: Sequence[RunResult], path: str | Path,
                         title: str = "Constraint rows") -> Path:  # fmt: skip
    """:func:`constraint_rows_figure` as a PNG."""
    return _save(constraint_rows_figure(results, title), Path(path))


def task_error_figure(results: Sequence[RunResult],
                      title: str = "End-effector error") -> plt.Figure:  # fmt: skip
    """Norm of the position error [mm] and, where the task has them, of the orientation
    error [deg], on a log scale; for a constraint with neither, the residual
    ``||A qdot - b||``. The figure is returned open; :func:`plot_task_error` saves it."""
    kinds = [("m", 1e3, "position error [mm]"), ("rad", 180.0 / np.pi, "orientation error [deg]")]
    kinds = [k for k in kinds if k[0] in results[0].task.units]
    if not kinds:  # a constraint measured by its residual alone
        fig, (ax,) = _panels(1, "Constraint residual")
        for r in results:
            ax.semilogy(r.time, np.maximum(r.task.residual, 1e-12), lw=0.9, label=r.controller)
        ax.set_ylabel("||A qdot - b|| [SI]")
        ax.set_xlabel("time [s]")
        ax.grid(alpha=0.3, which="both")
        _legend(ax)
        return fig
    fig, axes = _panels(len(kinds), title)
    for ax, (unit, scale, label) in zip(axes, kinds, strict=True):
        for r in results:
            ax.semilogy(r.time, np.maximum(_task_rows(r, unit, scale), 1e-6), lw=0.9,
                        label=r.controller)  # fmt: skip
        ax.set_ylabel(label)
        ax.set_xlabel("time [s]")
        ax.grid(alpha=0.3, which="both")
    _legend(axes[0])
    return fig


def plot_task_error(results: Sequence[RunResult], path: str | Path,
                    title: str = "End-effector error") -> Path:  # fmt: skip
    """:func:`task_error_figure` as a PNG."""
    return _save(task_error_figure(results, title), Path(path))


def plot_all(results: Sequence[RunResult], out_dir: str | Path, prefix: str = "") -> list[Path]:
    """Tracking, error and current PNGs in ``out_dir``: for an end-effector task its path and
    error; for a constraint of one's own without a path, its rows (tracking.png) and error or
    residual norm."""
    out_dir = Path(out_dir)
    task = results[0].task
    if task is None:
        tracking, error = plot_tracking, plot_error
    else:
        tracking = plot_task_tracking if len(task.position) else plot_constraint_rows
        error = plot_task_error
    files = (out_dir / f"{prefix}{name}" for name in PLOT_FILES)
    return [
        plot(results, file)
        for plot, file in zip((tracking, error, plot_current), files, strict=True)
    ]
