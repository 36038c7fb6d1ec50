"""Verdicts that can fail: "yes", "no" or "not distinguishable", decided with a stated margin.

A comparison ``x < y`` of one measure is decided seed by seed (the runs of the two sides with
the same plant seed are paired): it holds on a seed when ``y - x`` exceeds the margin
``max(relative * max(|x|, |y|), floor)``, is reversed when ``x - y`` does, and is inside the
margin otherwise. The verdict is "yes" when it holds on every seed, "no" when it is reversed on
every seed, and "not distinguishable" otherwise: either the difference is inside the margin or
the seeds disagree, i.e. the effect is smaller than the seed-to-seed spread.

The margin. ``relative = 0.10``: a difference of less than 10 % in an error, a time or a
current measure is one that another tuning seed, another plant seed or the resolution of a
printed figure moves (the paper's figures are the evidence it offers), so it is not taken as a
finding. ``floor``: the resolution of the measure itself (:data:`FLOORS`), below which two
values are the same number: 1e-4 deg (about four counts of the 17-bit motor encoder at the
joint, 2.7e-5 deg each), 0.1 % of overshoot, 5 ms (five control periods) of rise or settling
time, 0.5 A/s of current total variation.

Threshold claims (``x < T`` for a number ``T`` of the paper) use the same rule with ``T`` as
the other side. A comparison on the fronts is decided at two matched levels instead of over
seeds; when it holds at one and is reversed at the other, it "depends on the operating point"
(:data:`DEPENDS`), a finding rather than noise. Claims made of parts combine with
:func:`all_of`: "yes" if every part is "yes", "no" if any part is "no", else "depends on the
operating point" if a part does, else "not distinguishable".
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

YES, NO, TIE = "yes", "no", "not distinguishable"
DEPENDS = "depends on the operating point"  # fronts: holds at one level, reversed at another
VERDICTS = (YES, NO, TIE, DEPENDS)
RELATIVE_MARGIN = 0.10

# resolution of each kind of measure (see the module docstring)
FLOORS = {"deg": 1e-4, "pct": 0.1, "s": 5e-3, "A/s": 0.5, "ratio": 0.0}


@dataclass(frozen=True)
class Comparison:
    """One decided comparison: what was compared, the numbers per seed, the verdict."""

    label: str  # e.g. "steady error: uk-arc < uk-p1p2@uk-arc (paper_step)"
    x: tuple[float, ...]  # the side claimed smaller, per seed
    y: tuple[float, ...]  # the side claimed larger, per seed
    unit: str
    verdict: str
    # for comparisons at matched levels (fronts) instead of over seeds: the level of each pair
    levels: tuple[float, ...] = ()
    level_name: str = ""  # e.g. "TV <= ... A/s"

    def describe(self) -> str:
        if self.levels:
            pairs = "; ".join(
                f"{self.level_name.replace('...', f'{lv:.3g}')}: {a:.4g} vs {b:.4g}"
                for lv, a, b in zip(self.levels, self.x, self.y, strict=True)
            )
            return f"{self.label}: {pairs} [{self.unit}] -> {self.verdict}"

        def span(v: tuple[float, ...]) -> str:
            lo, hi = min(v), max(v)
            return f"{lo:.4g}" if lo == hi else f"{lo:.4g}..{hi:.4g}"

        return f"{self.label}: {span(self.x)} vs {span(self.y)} [{self.unit}] -> {self.verdict}"


def margin(x: float, y: float, unit: str, relative: float = RELATIVE_MARGIN) -> float:
    """The smallest difference of ``x`` and ``y`` taken as real (see the module docstring)."""
    return max(relative * max(abs(x), abs(y)), FLOORS[unit])


def decide_pair(x: float, y: float, unit: str, relative: float = RELATIVE_MARGIN) -> str:
    """Verdict of ``x < y`` on one seed."""
    if x != x or y != y:  # NaN: a measure the run did not have; never decides
        return TIE
    if not (math.isfinite(x) and math.isfinite(y)):  # inf: e.g. a step that never settles
        return TIE if x == y else (YES if x < y else NO)
    tol = margin(x, y, unit, relative)
    if y - x > tol:
        return YES
    if x - y > tol:
        return NO
    return TIE


def less(
    label: str,
    x: Sequence[float] | float,
    y: Sequence[float] | float,
    unit: str,
    relative: float = RELATIVE_MARGIN,
) -> Comparison:
    """Decide ``x < y`` over seeds; a single number on either side stands for every seed."""
    xs, ys = _paired(x, y)
    per_seed = [decide_pair(a, b, unit, relative) for a, b in zip(xs, ys, strict=True)]
    return Comparison(label, xs, ys, unit, unanimous(per_seed))


def greater(
    label: str,
    x: Sequence[float] | float,
    y: Sequence[float] | float,
    unit: str,
    relative: float = RELATIVE_MARGIN,
) -> Comparison:
    """Decide ``x > y`` over seeds (``y < x`` with the sides named as claimed)."""
    c = less(label, y, x, unit, relative)
    return Comparison(label, c.y, c.x, unit, c.verdict)


def all_of(verdicts: Iterable[str]) -> str:
    """A claim made of parts (see the module docstring for the order of precedence)."""
    verdicts = list(verdicts)
    if not verdicts:
        raise ValueError("a claim needs at least one part")
    if all(v == YES for v in verdicts):
        return YES
    if any(v == NO for v in verdicts):
        return NO
    if any(v == DEPENDS for v in verdicts):
        return DEPENDS
    return TIE


def unanimous(verdicts: Iterable[str], split: str = TIE) -> str:
    """One comparison decided several times (per seed, or per matched level): "yes" / "no" when
    every decision agrees, ``split`` when some say yes and some no, else "not distinguishable".
    Seeds that disagree are noise (``split`` = TIE); levels that disagree are a finding."""
    decided = set(verdicts)
    if decided == {YES}:
        return YES
    if decided == {NO}:
        return NO
    return split if {YES, NO} <= decided else TIE


def at_levels(per_level: Iterable[str]) -> str:
    """A comparison on the fronts, decided at each matched level (see :func:`unanimous`)."""
    return unanimous(per_level, split=DEPENDS)


def _paired(x, y) -> tuple[tuple[float, ...], tuple[float, ...]]:
    xs = (float(x),) if isinstance(x, (int, float)) else tuple(float(a) for a in x)
    ys = (float(y),) if isinstance(y, (int, float)) else tuple(float(b) for b in y)
    if len(xs) == 1 and len(ys) > 1:
        xs = xs * len(ys)
    if len(ys) == 1 and len(xs) > 1:
        ys = ys * len(xs)
    if len(xs) != len(ys) or not xs:
        raise ValueError(f"paired comparison needs as many values on each side, got {xs}, {ys}")
    return xs, ys
