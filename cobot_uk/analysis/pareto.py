"""Pareto fronts of (error, chattering) points and comparisons at a matched level.

All objectives are minimised. A point dominates another when it is no worse in every objective
and better in one; the front is the set of points no other point dominates.

``best_at(front, level)`` answers "the best error a controller reaches with at most this much
chattering" (or the reverse, with the columns swapped): the least value of one objective among
the points whose other objective is at most ``level``; ``nan`` when no point is that good.
"""

from __future__ import annotations

import numpy as np


def non_dominated(values: np.ndarray) -> np.ndarray:
    """Indices of the non-dominated rows of ``values`` (k, d), all objectives minimised.

    Rows with a non-finite entry are never on the front; equal rows keep the first.
    """
    values = np.asarray(values, dtype=float)
    if values.ndim != 2:
        raise ValueError(f"values must be (k, d), got shape {values.shape}")
    finite = np.all(np.isfinite(values), axis=1)
    keep = []
    for i in np.flatnonzero(finite):
        v = values[i]
        others = values[finite]
        dominated = np.any(np.all(others <= v, axis=1) & np.any(others < v, axis=1))
        duplicate = any(np.array_equal(values[j], v) for j in keep)
        if not dominated and not duplicate:
            keep.append(i)
    return np.array(keep, dtype=int)


def best_at(values: np.ndarray, level: float, *, given: int = 1, best: int = 0) -> float:
    """Least ``values[:, best]`` among rows with ``values[:, given] <= level`` (nan if none)."""
    values = np.asarray(values, dtype=float)
    ok = np.isfinite(values[:, given]) & (values[:, given] <= level)
    return float(values[ok, best].min()) if ok.any() else float("nan")
