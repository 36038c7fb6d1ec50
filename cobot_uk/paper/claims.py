"""The paper's claims (its section 4), each decided by measured numbers with a stated margin.

Every claim is judged on one of three kinds of evidence, and says which:

* **equal gains**: the claim credits a term of the law (p2, p3, the leakage law), so the
  controller is compared with itself without that term at the same gains
  (:mod:`cobot_uk.paper.ablation`), over the plant seeds;
* **tuned gains**: a property of the response at the gains of the single-score rule (rise
  time, overshoot, an error band), over the plant seeds;
* **fronts**: "X is more accurate / smoother than Y" is judged on the accuracy-against-
  chattering fronts (:mod:`cobot_uk.paper.fronts`): more accurate *at matched chattering* (the
  least steady error each reaches with at most the current TV of X's, then of Y's, single-score
  point) or smoother *at matched accuracy* (the least TV each needs for at most the steady
  error of X's, then of Y's, single-score point). It must hold at both levels.

Verdicts are "yes", "no" or "not distinguishable" (:mod:`cobot_uk.paper.verdict`); numbers
the paper states (the step, the initial offset, the 0.2 deg band) are read from the scenario
files or carry the paper's section. Two claims hold by construction of p1 and say so.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cobot_uk.analysis.metrics import TrackingMetrics
from cobot_uk.analysis.pareto import best_at
from cobot_uk.paper.ablation import without_p3
from cobot_uk.paper.verdict import (
    DEPENDS,
    NO,
    RELATIVE_MARGIN,
    TIE,
    YES,
    Comparison,
    all_of,
    at_levels,
    decide_pair,
    greater,
    less,
)

LAWS = ("uk-arc", "uk-arc-bl")  # the paper's law, and the variant judged by the same claims
SETTLING_BAND_PCT = 2.0  # the step metrics' settling band (analysis.metrics)
LOAD05_BAND_DEG = 0.2  # paper 4.1.4: "the tracking error remains within +-0.2 deg"

EQUAL, TUNED, FRONTS = "equal gains", "tuned gains", "fronts"


@dataclass(frozen=True)
class Evidence:
    """What the claims are judged on.

    ``metrics``: scenario -> run name (controller or ablation label) -> metrics per plant seed;
    ``scenarios``: the scenarios by name; ``fronts``: a :class:`~cobot_uk.paper.fronts.FrontSet`.
    """

    metrics: Mapping[str, Mapping[str, Sequence[TrackingMetrics]]]
    scenarios: Mapping[str, Any]
    fronts: Any = None
    law: str = "uk-arc"  # the controller in the role of "the proposed controller", p1+p2+p3

    @property
    def p1(self) -> str:
        """The law with p2 and p3 removed, at its gains."""
        return f"uk-p1@{self.law}"

    @property
    def p1p2(self) -> str:
        """The law with p3 removed, at its gains."""
        return without_p3(self.law)

    def seeds(self, scenario: str, name: str, measure: str) -> tuple[float, ...]:
        """``measure`` of run ``name`` on ``scenario``, one value per seed (nan if absent)."""
        out = []
        for m in self.metrics[scenario][name]:
            if measure in ("rise_time_s", "settling_time_s", "overshoot_pct"):
                value = getattr(m.step, measure) if m.step is not None else float("nan")
            elif hasattr(m, measure):
                value = getattr(m, measure)
            else:
                value = m.extra.get(measure, float("nan"))
            out.append(float(value))
        return tuple(out)

    def step_deg(self) -> float:
        return float(np.max(np.abs(np.atleast_1d(self.scenarios["paper_step"].task.step_deg))))

    def offset_deg(self) -> float:
        task = self.scenarios["paper_sine"].task
        return float(np.max(np.abs(np.atleast_1d(task.initial_offset_deg))))


@dataclass(frozen=True)
class ClaimResult:
    id: str
    claim: str
    source: str
    criterion: str
    judged_on: str
    comparisons: tuple[Comparison, ...]
    verdict: str
    note: str = ""

    @property
    def reproduced(self) -> bool:
        return self.verdict == YES

    def to_dict(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "claim": self.claim,
            "source": self.source,
            "criterion": self.criterion,
            "judged_on": self.judged_on,
            "verdict": self.verdict,
            "reproduced": self.reproduced,
            "note": self.note,
            "comparisons": [
                {
                    "label": c.label,
                    "x": list(c.x),
                    "y": list(c.y),
                    "unit": c.unit,
                    "verdict": c.verdict,
                }
                for c in self.comparisons
            ],
        }


@dataclass(frozen=True)
class Claim:
    id: str
    claim: str
    source: str
    criterion: str
    judged_on: str
    decide: Callable[[Evidence], list[Comparison]]
    note: str = ""
    combine: Callable[[Sequence[str]], str] = field(default=all_of)

    def evaluate(self, evidence: Evidence) -> ClaimResult:
        comparisons = tuple(self.decide(evidence))
        verdict = self.combine([c.verdict for c in comparisons])
        return ClaimResult(
            self.id,
            self.claim,
            self.source,
            self.criterion,
            self.judged_on,
            comparisons,
            verdict,
            self.note,
        )


# ---- comparisons on the fronts -------------------------------------------------------------


def _spread(values: Sequence[float]) -> float:
    """Relative seed-to-seed spread ``(max - min) / median`` of a measure (0 for one seed)."""
    v = np.asarray([x for x in values if np.isfinite(x)], dtype=float)
    if len(v) < 2 or np.median(v) == 0:
        return 0.0
    return float((v.max() - v.min()) / abs(np.median(v)))


def _front_points(E: Evidence, scenario: str, name: str) -> np.ndarray:
    """(k, 2) steady error and TV: the front and the single-score point of ``name``."""
    pts = E.fronts.front(scenario, name, "steady_error")
    t = E.fronts.tuned.get(scenario, {}).get(name)
    if t is not None and t.completed:
        pts = np.vstack([pts, [[t.values[0], t.values[2]]]])
    return pts


def _tuned_point(E: Evidence, scenario: str, name: str) -> tuple[float, float]:
    t = E.fronts.tuned[scenario][name]
    return (t.values[0], t.values[2]) if t.completed else (float("nan"), float("nan"))


def on_fronts(E: Evidence, scenario: str, x: str, y: str, judge: str) -> Comparison:
    """``x`` better than ``y`` on the fronts: ``judge`` "accuracy" (steady error at matched
    chattering) or "smoothness" (TV at matched accuracy), at the levels of both tuned points.

    The margin is the larger of 10 % and the seed-to-seed spread of the two tuned points.
    """
    unit = "deg" if judge == "accuracy" else "A/s"
    if E.fronts is None:
        return Comparison(f"{judge}: {x} vs {y} on {scenario} (no fronts given)", (), (), unit, TIE)
    given, best = (1, 0) if judge == "accuracy" else (0, 1)
    px, py = _front_points(E, scenario, x), _front_points(E, scenario, y)
    levels = [_tuned_point(E, scenario, n)[given] for n in (x, y)]
    measure = "current_tv_A_per_s" if judge == "smoothness" else "steady_error"
    rel = RELATIVE_MARGIN
    if scenario in E.metrics and x in E.metrics[scenario] and y in E.metrics[scenario]:
        rel = max(
            rel, _spread(E.seeds(scenario, x, measure)), _spread(E.seeds(scenario, y, measure))
        )
    xs, ys, verdicts = [], [], []
    for level in levels:
        bx = best_at(px, level, given=given, best=best)
        by = best_at(py, level, given=given, best=best)
        bx, by = (np.inf if b != b else b for b in (bx, by))  # cannot reach the level: worst
        xs.append(bx)
        ys.append(by)
        verdicts.append(decide_pair(bx, by, unit, rel))
    verdict = at_levels(verdicts)
    what = "steady error" if judge == "accuracy" else "TV"
    level_name = "TV <= ... A/s" if judge == "accuracy" else "steady error <= ... deg"
    label = (f"least {what} of {x} < {y} at matched {level_name.split(' <=')[0]} (levels: the "
             f"single-score points of {x}, {y}) on {scenario}, margin {rel:.0%}")  # fmt: skip
    return Comparison(label, tuple(xs), tuple(ys), unit, verdict, tuple(levels), level_name)


# ---- the claims ----------------------------------------------------------------------------


def _p1_step(E: Evidence) -> list[Comparison]:
    half = 0.5 * E.step_deg()
    s = E.seeds("paper_step", E.p1, "steady_error")
    return [
        greater(
            f"steady error of {E.p1} on paper_step > half the {E.step_deg():g} deg step",
            s,
            half,
            "deg",
        )
    ]


def _p1_offset(E: Evidence) -> list[Comparison]:
    half = 0.5 * E.offset_deg()
    s = E.seeds("paper_sine", E.p1, "steady_error")
    return [
        greater(
            f"steady error of {E.p1} on paper_sine > half the {E.offset_deg():g} deg offset",
            s,
            half,
            "deg",
        )
    ]


def _p1p2_recovers(E: Evidence) -> list[Comparison]:
    tenth = 0.1 * E.offset_deg()
    s = E.seeds("paper_sine", E.p1p2, "steady_error")
    return [
        less(
            f"steady error of {E.p1p2} on paper_sine < a tenth of the {E.offset_deg():g} deg "
            "offset",
            s,
            tenth,
            "deg",
        )
    ]


def _p1p2_overshoots(E: Evidence) -> list[Comparison]:
    a = E.seeds("paper_step", E.p1p2, "overshoot_pct")
    b = E.seeds("paper_step", E.law, "overshoot_pct")
    return [greater(f"overshoot of {E.p1p2} > {E.law} on paper_step", a, b, "pct")]


def _p1p2_residual(E: Evidence) -> list[Comparison]:
    return [
        greater(
            f"steady error of {E.p1p2} > {E.law} on {sc}",
            E.seeds(sc, E.p1p2, "steady_error"),
            E.seeds(sc, E.law, "steady_error"),
            "deg",
        )
        for sc in ("paper_step", "paper_sine")
    ]


def _smallest_steady(scenario: str) -> Callable[[Evidence], list[Comparison]]:
    def decide(E: Evidence) -> list[Comparison]:
        uk = E.seeds(scenario, E.law, "steady_error")
        out = [
            less(
                f"steady error of {E.law} < {a} on {scenario}",
                uk,
                E.seeds(scenario, a, "steady_error"),
                "deg",
            )
            for a in (E.p1, E.p1p2)
        ]
        out += [on_fronts(E, scenario, E.law, b, "accuracy") for b in ("pid", "smc", "asmc")]
        return out

    return decide


def _little_overshoot(E: Evidence) -> list[Comparison]:
    o = E.seeds("paper_step", E.law, "overshoot_pct")
    return [
        less(
            f"overshoot of {E.law} on paper_step < the {SETTLING_BAND_PCT:g} % settling band",
            o,
            SETTLING_BAND_PCT,
            "pct",
        )
    ]


def _pid_slower(E: Evidence) -> list[Comparison]:
    return [
        greater(
            f"{what} of pid > {E.law} on paper_step",
            E.seeds("paper_step", "pid", m),
            E.seeds("paper_step", E.law, m),
            "s",
        )
        for what, m in (("rise time", "rise_time_s"), ("settling time", "settling_time_s"))
    ]


def _smc_chatters(E: Evidence) -> list[Comparison]:
    return [on_fronts(E, sc, E.law, "smc", "smoothness") for sc in ("paper_step", "paper_sine")]


def _smc_slower_overshoot(E: Evidence) -> list[Comparison]:
    return [
        greater(
            f"{what} of smc > {E.law} on paper_step",
            E.seeds("paper_step", "smc", m),
            E.seeds("paper_step", E.law, m),
            unit,
        )
        for what, m, unit in (
            ("rise time", "rise_time_s", "s"),
            ("overshoot", "overshoot_pct", "pct"),
        )
    ]


def _asmc_faster_start(E: Evidence) -> list[Comparison]:
    return [
        less(
            f"rise time of asmc < {E.law} on paper_step",
            E.seeds("paper_step", "asmc", "rise_time_s"),
            E.seeds("paper_step", E.law, "rise_time_s"),
            "s",
        )
    ]


def _asmc_between(E: Evidence) -> list[Comparison]:
    out = []
    for sc in ("paper_step", "paper_sine"):
        out.append(on_fronts(E, sc, E.law, "asmc", "accuracy"))
        out.append(on_fronts(E, sc, "asmc", "smc", "accuracy"))
    return out


def _asmc_peaks(E: Evidence) -> list[Comparison]:
    sc = "paper_sine"
    a_peak, u_peak = E.seeds(sc, "asmc", "near_peak_error"), E.seeds(sc, E.law, "near_peak_error")
    a_rest, u_rest = E.seeds(sc, "asmc", "off_peak_error"), E.seeds(sc, E.law, "off_peak_error")
    ratio_peak = tuple(a / u for a, u in zip(a_peak, u_peak, strict=True))
    ratio_rest = tuple(a / u for a, u in zip(a_rest, u_rest, strict=True))
    return [
        greater(f"mean |e| near the peaks (t >= 2 s): asmc > {E.law}", a_peak, u_peak, "deg"),
        greater(
            f"asmc / {E.law} mean |e| ratio: near the peaks > elsewhere",
            ratio_peak,
            ratio_rest,
            "ratio",
        ),
    ]


def _load05_band(E: Evidence) -> list[Comparison]:
    e = E.seeds("paper_sine_load05", E.law, "max_error_after_2s")
    return [
        less(
            f"max |e| of {E.law} for t >= 2 s on paper_sine_load05 < {LOAD05_BAND_DEG} deg",
            e,
            LOAD05_BAND_DEG,
            "deg",
        )
    ]


def _smoother(E: Evidence) -> list[Comparison]:
    return [
        on_fronts(E, sc, E.law, other, "smoothness")
        for sc in ("paper_sine", "paper_sine_load05", "paper_sine_load10")
        for other in ("pid", "smc")
    ]


def _below_pid_under_load(E: Evidence) -> list[Comparison]:
    return [
        on_fronts(E, sc, E.law, "pid", "accuracy")
        for sc in ("paper_sine_load05", "paper_sine_load10")
    ]


def _smc_between_loads(E: Evidence) -> list[Comparison]:
    out = []
    for sc in ("paper_sine_load05", "paper_sine_load10"):
        out.append(on_fronts(E, sc, E.law, "smc", "accuracy"))
        out.append(on_fronts(E, sc, "smc", "pid", "accuracy"))
    return out


_CONSTRUCTION = (
    "holds by construction: p1 enforces A qddot = c with c = qddot_d - kappa "
    "(qdot - qdot_d), which has no position term, so p1 keeps rho at rho(0) and "
    "the error tends to rho(0) / kappa; only the model mismatch moves it"
)
_ACC = "fronts: more accurate at matched chattering"
_SMOOTH = "fronts: smoother at matched accuracy"

CLAIMS: tuple[Claim, ...] = (
    Claim("p1-fails-step", "p1 alone does not follow the step.", "4.1.1, Fig. 3",
          "steady error of p1 (at the law's gains) > half the step", EQUAL, _p1_step,
          note=_CONSTRUCTION),
    Claim("p1-fails-offset", "p1 alone does not recover from the initial offset.", "4.1.2, Fig. 4",
          "steady error of p1 (at the law's gains) > half the initial offset", EQUAL, _p1_offset,
          note=_CONSTRUCTION),
    Claim("p1p2-recovers", "p1+p2 removes the initial incompatibility.", "4.1.2, Fig. 4",
          "steady error of p1+p2 (at the law's gains) < a tenth of the offset", EQUAL,
          _p1p2_recovers),
    Claim("p1p2-overshoots", "Without p3, p1+p2 overshoots the step.", "4.1.1, Fig. 3",
          "overshoot of p1+p2 > that of p1+p2+p3, at the same gains", EQUAL, _p1p2_overshoots),
    Claim("p1p2-keeps-error", "p1+p2 keeps a residual error under uncertainty.",
          "4.1.1-4.1.2, Figs. 3-4",
          "steady error of p1+p2 > that of p1+p2+p3 at the same gains, on the step and the sine",
          EQUAL, _p1p2_residual),
    Claim("p1p2p3-smallest-steady-step",
          "p1+p2+p3 has the smallest steady-state error of the six controllers on the step.",
          "4.1.1, Fig. 3",
          "p1+p2+p3 below p1, p1+p2 at its gains, and below PID, SMC, ASMC at matched chattering",
          f"{EQUAL} + {_ACC}", _smallest_steady("paper_step")),
    Claim("p1p2p3-smallest-steady-sine",
          "p1+p2+p3 has the smallest steady-state error of the six controllers on the sine.",
          "4.1.2, Fig. 4(b)",
          "p1+p2+p3 below p1, p1+p2 at its gains, and below PID, SMC, ASMC at matched chattering",
          f"{EQUAL} + {_ACC}", _smallest_steady("paper_sine")),
    Claim("p1p2p3-little-overshoot", "p1+p2+p3 responds to the step with little overshoot.",
          "4.1.1, Fig. 3",
          f"overshoot of p1+p2+p3 < {SETTLING_BAND_PCT:g} %, inside the settling band (so it does "
          "not delay settling)", TUNED, _little_overshoot),
    Claim("pid-slower", "PID responds to the step more slowly than p1+p2+p3.", "4.1.1, Fig. 3",
          "10-90 % rise time and 2 % settling time of pid both > those of p1+p2+p3", TUNED,
          _pid_slower),
    Claim("smc-chatters", "SMC chatters (its current is rougher than p1+p2+p3's).",
          "4.1.1, 4.1.3, Figs. 3, 6(c)",
          "current TV of smc > p1+p2+p3's at matched steady error, on the step and the sine",
          _SMOOTH, _smc_chatters),
    Claim("smc-slower-overshoot", "SMC is slower and overshoots more than p1+p2+p3 on the step.",
          "4.1.1, Fig. 3", "rise time and overshoot of smc both > those of p1+p2+p3", TUNED,
          _smc_slower_overshoot),
    Claim("asmc-faster-start", "ASMC starts slightly faster than p1+p2+p3.", "4.1.1, Fig. 3",
          "10-90 % rise time of asmc < that of p1+p2+p3", TUNED, _asmc_faster_start),
    Claim("asmc-error-between",
          "ASMC keeps a larger steady error than p1+p2+p3, and a smaller one than SMC.",
          "4.1.1-4.1.2, Figs. 3-4",
          "steady error p1+p2+p3 < asmc < smc at matched chattering, on the step and the sine",
          _ACC, _asmc_between),
    Claim("asmc-error-at-peaks",
          "ASMC's error is larger than p1+p2+p3's, particularly near the sine's peaks.",
          "4.1.2, Fig. 4(b)",
          "near the peaks (|q_d| > 0.9 A, t >= 2 s) asmc's mean |e| > p1+p2+p3's, and the ratio "
          "asmc / p1+p2+p3 is larger there than elsewhere", TUNED, _asmc_peaks),
    Claim("load05-within-0.2deg",
          "With 0.5 kg, the proposed controller's error stays within +-0.2 deg.",
          "4.1.4, Fig. 7(a)", "p1+p2+p3 max |e| on paper_sine_load05 for t >= 2 s < 0.2 deg",
          TUNED, _load05_band),
    Claim("current-smoother",
          "The proposed controller's current is smoother than PID's and SMC's.",
          "4.1.3-4.1.4, Figs. 6(c), 7(b), 7(d)",
          "current TV of p1+p2+p3 < pid's and smc's at matched steady error, on the sine and both "
          "loads", _SMOOTH, _smoother),
    Claim("error-below-pid-under-load",
          "Under 0.5 kg and 1 kg loads the proposed controller's error is smaller than PID's.",
          "4.1.4, Figs. 7(a), 7(c)",
          "steady error of p1+p2+p3 < pid's at matched chattering on both load scenarios", _ACC,
          _below_pid_under_load),
    Claim("smc-between-under-load",
          "Under load, SMC's error lies between PID's and the proposed controller's.",
          "4.1.4, Figs. 7(a), 7(c)",
          "steady error p1+p2+p3 < smc < pid at matched chattering on both load scenarios", _ACC,
          _smc_between_loads),
)  # fmt: skip

# claims whose verdict credits p3 or the leakage law (judged at equal gains, partly or wholly)
CREDITS_P3 = (
    "p1p2-overshoots",
    "p1p2-keeps-error",
    "p1p2p3-smallest-steady-step",
    "p1p2p3-smallest-steady-sine",
)


def evaluate_claims(evidence: Evidence) -> list[ClaimResult]:
    """Every claim, with ``evidence.law`` as the proposed controller."""
    return [claim.evaluate(evidence) for claim in CLAIMS]


def claims_markdown(results: Sequence[ClaimResult], law: str = "uk-arc") -> str:
    """The claims as a markdown table; ``law``: the controller judged as p1+p2+p3."""
    n = {v: sum(r.verdict == v for r in results) for v in (YES, NO, TIE, DEPENDS)}
    role = "the paper's law" if law == "uk-arc" else "a variant, not the paper's law"
    lines = [
        f"# The paper's claims on this simulation, with `{law}` ({role}) as p1+p2+p3",
        "",
        f"{n[YES]} of {len(results)} claims reproduced, {n[NO]} not reproduced, {n[TIE]} not "
        f"distinguishable, {n[DEPENDS]} depending on the operating point (numbers from "
        "`python scripts/reproduce_paper.py`; the margins and "
        "the evidence each claim is judged on are defined in `cobot_uk/paper/verdict.py` and "
        "`cobot_uk/paper/claims.py`). Ranges a..b are over the plant seeds; a comparison on the "
        "fronts gives each side's value at each matched level.",
        "",
        "| claim | paper | judged on | criterion | measured | verdict |",
        "|---|---|---|---|---|---|",
    ]
    for r in results:
        measured = "<br>".join(c.describe() for c in r.comparisons)
        mark = {YES: "yes", NO: "**no**", TIE: "*not distinguishable*",
                DEPENDS: "*depends on the operating point*"}[r.verdict]  # fmt: skip
        note = f" ({r.note})" if r.note else ""
        lines.append(
            f"| {r.claim}{note} | {r.source} | {r.judged_on} | {r.criterion} | "
            f"{measured} | {mark} |"
        )
    return "\n".join(lines) + "\n"
