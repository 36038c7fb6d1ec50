"""The paper's claims (section 4, READING.md), one per entry, each decided by measured numbers.

A claim is reproduced when its criterion holds on this project's simulation with the gains of
the fair rule. A claim that does not hold is reported as not reproduced, with its numbers.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass
from typing import Any

from cobot_uk.analysis.metrics import TrackingMetrics

PAPER_SIX = ("uk-p1", "uk-p1p2", "uk-arc", "pid", "smc", "asmc")
UK = "uk-arc"

Metrics = Mapping[str, Mapping[str, TrackingMetrics]]  # scenario -> controller -> metrics


@dataclass(frozen=True)
class ClaimResult:
    id: str
    claim: str
    source: str
    criterion: str
    numbers: dict[str, float]
    reproduced: bool

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class Claim:
    id: str
    claim: str
    source: str
    criterion: str
    decide: Callable[[Metrics], tuple[dict[str, float], bool]]

    def evaluate(self, metrics: Metrics) -> ClaimResult:
        numbers, ok = self.decide(metrics)
        clean = {k: round(float(v), 6) for k, v in numbers.items()}
        return ClaimResult(self.id, self.claim, self.source, self.criterion, clean, bool(ok))


def _m(metrics: Metrics, scenario: str, ctrl: str) -> TrackingMetrics:
    return metrics[scenario][ctrl]


def _extra(metrics: Metrics, scenario: str, ctrl: str, key: str) -> float:
    """An extra metric; NaN (the claim then fails) when the run was too short to have it."""
    return float(metrics[scenario][ctrl].extra.get(key, float("nan")))


def _p1_step(M):
    e = _m(M, "paper_step", "uk-p1").steady_error
    return {"uk-p1 steady error [deg]": e, "step [deg]": 60.0}, e > 6.0


def _p1_offset(M):
    e = _m(M, "paper_sine", "uk-p1").steady_error
    return {"uk-p1 steady error [deg]": e, "initial offset [deg]": 20.0}, e > 10.0


def _p1p2_recovers(M):
    e = _m(M, "paper_sine", "uk-p1p2").steady_error
    return {"uk-p1p2 steady error [deg]": e, "initial offset [deg]": 20.0}, e < 2.0


def _p1p2_overshoot(M):
    a = _m(M, "paper_step", "uk-p1p2").step.overshoot_pct
    b = _m(M, "paper_step", UK).step.overshoot_pct
    return {"uk-p1p2 overshoot [%]": a, "uk-arc overshoot [%]": b}, a > b


def _p1p2_residual(M):
    n = {}
    ok = True
    for sc in ("paper_step", "paper_sine"):
        a, b = _m(M, sc, "uk-p1p2").steady_error, _m(M, sc, UK).steady_error
        n[f"{sc}: uk-p1p2 steady [deg]"], n[f"{sc}: uk-arc steady [deg]"] = a, b
        ok &= a > b
    return n, ok


def _smallest_steady(scenario):
    def decide(M):
        n = {f"{c} steady [deg]": _m(M, scenario, c).steady_error for c in PAPER_SIX}
        n["ctc steady [deg] (not in the paper)"] = _m(M, scenario, "ctc").steady_error
        best = min(PAPER_SIX, key=lambda c: _m(M, scenario, c).steady_error)
        return n, best == UK

    return decide


def _little_overshoot(M):
    o = _m(M, "paper_step", UK).step.overshoot_pct
    return {"uk-arc overshoot [%]": o}, o < 5.0


def _pid_slower(M):
    a = _m(M, "paper_step", "pid").step.settling_time_s
    b = _m(M, "paper_step", UK).step.settling_time_s
    return {"pid settling [s]": a, "uk-arc settling [s]": b}, a > b


def _smc_chatters(M):
    n, ok = {}, True
    for sc in ("paper_step", "paper_sine"):
        a, b = _m(M, sc, "smc").current_tv_A_per_s, _m(M, sc, UK).current_tv_A_per_s
        n[f"{sc}: smc TV(i_q) [A/s]"], n[f"{sc}: uk-arc TV(i_q) [A/s]"] = a, b
        ok &= a > 3.0 * b
    return n, ok


def _smc_slower_overshoot(M):
    s, u = _m(M, "paper_step", "smc").step, _m(M, "paper_step", UK).step
    n = {
        "smc rise [s]": s.rise_time_s,
        "uk-arc rise [s]": u.rise_time_s,
        "smc overshoot [%]": s.overshoot_pct,
        "uk-arc overshoot [%]": u.overshoot_pct,
    }
    return n, s.rise_time_s > u.rise_time_s and s.overshoot_pct > u.overshoot_pct


def _asmc_faster_start(M):
    a = _m(M, "paper_step", "asmc").step.rise_time_s
    b = _m(M, "paper_step", UK).step.rise_time_s
    return {"asmc rise [s]": a, "uk-arc rise [s]": b}, a < b


def _asmc_between(M):
    n, ok = {}, True
    for sc in ("paper_step", "paper_sine"):
        a = _m(M, sc, "asmc").steady_error
        u = _m(M, sc, UK).steady_error
        s = _m(M, sc, "smc").steady_error
        n[f"{sc}: uk-arc [deg]"], n[f"{sc}: asmc [deg]"], n[f"{sc}: smc [deg]"] = u, a, s
        ok &= u < a < s
    return n, ok


def _asmc_peaks(M):
    r = _extra(M, "paper_sine", "asmc", "peak_error_ratio")
    return {"asmc mean |e| near peaks / elsewhere": r}, r > 1.0


def _load05_band(M):
    e = _extra(M, "paper_sine_load05", UK, "max_error_after_2s")
    return {"uk-arc max |e| for t >= 2 s [deg]": e}, e <= 0.2


def _smoother(M):
    n, ok = {}, True
    for sc in ("paper_sine", "paper_sine_load05", "paper_sine_load10"):
        u = _m(M, sc, UK).current_tv_A_per_s
        p = _m(M, sc, "pid").current_tv_A_per_s
        s = _m(M, sc, "smc").current_tv_A_per_s
        n[f"{sc}: uk-arc TV [A/s]"], n[f"{sc}: pid TV [A/s]"], n[f"{sc}: smc TV [A/s]"] = u, p, s
        ok &= u < p and u < s
    return n, ok


def _smaller_than_pid(M):
    n, ok = {}, True
    for sc in ("paper_sine_load05", "paper_sine_load10"):
        u = _extra(M, sc, UK, "rms_error_after_2s")
        p = _extra(M, sc, "pid", "rms_error_after_2s")
        n[f"{sc}: uk-arc rms [deg]"], n[f"{sc}: pid rms [deg]"] = u, p
        ok &= u < p
    return n, ok


def _smc_between_loads(M):
    n, ok = {}, True
    for sc in ("paper_sine_load05", "paper_sine_load10"):
        u = _extra(M, sc, UK, "max_error_after_2s")
        s = _extra(M, sc, "smc", "max_error_after_2s")
        p = _extra(M, sc, "pid", "max_error_after_2s")
        n[f"{sc}: uk-arc [deg]"], n[f"{sc}: smc [deg]"], n[f"{sc}: pid [deg]"] = u, s, p
        ok &= u < s < p
    return n, ok


CLAIMS: tuple[Claim, ...] = (
    Claim("p1-fails-step", "p1 alone does not follow the step.", "4.1.1, Fig. 3",
          "uk-p1 steady error on paper_step > 10 % of the 60 deg step", _p1_step),
    Claim("p1-fails-offset", "p1 alone does not recover from the 20 deg initial offset.",
          "4.1.2, Fig. 4", "uk-p1 steady error on paper_sine > half the 20 deg offset", _p1_offset),
    Claim("p1p2-recovers", "p1+p2 removes the initial incompatibility.", "4.1.2, Fig. 4",
          "uk-p1p2 steady error on paper_sine < 10 % of the 20 deg offset", _p1p2_recovers),
    Claim("p1p2-overshoots", "Without p3, p1+p2 overshoots the step.", "4.1.1, Fig. 3",
          "overshoot of uk-p1p2 > overshoot of uk-arc on paper_step", _p1p2_overshoot),
    Claim("p1p2-keeps-error", "p1+p2 keeps a residual error under uncertainty.",
          "4.1.1-4.1.2, Figs. 3-4",
          "steady error of uk-p1p2 > that of uk-arc on paper_step and on paper_sine",
          _p1p2_residual),
    Claim("p1p2p3-smallest-steady-step",
          "p1+p2+p3 has the smallest steady-state error of the six controllers on the step.",
          "4.1.1, Fig. 3", "uk-arc has the least steady error of the paper's six on paper_step",
          _smallest_steady("paper_step")),
    Claim("p1p2p3-smallest-steady-sine",
          "p1+p2+p3 has the smallest steady-state error of the six controllers on the sine.",
          "4.1.2, Fig. 4(b)", "uk-arc has the least steady error of the paper's six on paper_sine",
          _smallest_steady("paper_sine")),
    Claim("p1p2p3-little-overshoot", "p1+p2+p3 responds to the step with little overshoot.",
          "4.1.1, Fig. 3", "overshoot of uk-arc on paper_step < 5 %", _little_overshoot),
    Claim("pid-slower", "PID responds to the step more slowly than p1+p2+p3.", "4.1.1, Fig. 3",
          "2 % settling time of pid > that of uk-arc on paper_step", _pid_slower),
    Claim("smc-chatters", "SMC chatters.", "4.1.1, 4.1.3, Figs. 3, 6(c)",
          "current total variation of smc > 3x that of uk-arc on paper_step and paper_sine",
          _smc_chatters),
    Claim("smc-slower-overshoot", "SMC is slower and overshoots more than p1+p2+p3 on the step.",
          "4.1.1, Fig. 3", "rise time and overshoot of smc both > those of uk-arc on paper_step",
          _smc_slower_overshoot),
    Claim("asmc-faster-start", "ASMC starts slightly faster than p1+p2+p3.", "4.1.1, Fig. 3",
          "10-90 % rise time of asmc < that of uk-arc on paper_step", _asmc_faster_start),
    Claim("asmc-error-between",
          "ASMC keeps a larger steady error than p1+p2+p3, and a smaller one than SMC.",
          "4.1.1-4.1.2, Figs. 3-4",
          "steady error uk-arc < asmc < smc on paper_step and on paper_sine", _asmc_between),
    Claim("asmc-error-at-peaks", "ASMC's sine-tracking error is largest near the sine's peaks.",
          "4.1.2, Fig. 4(b)",
          "asmc mean |e| where |q_d| > 0.9 A exceeds its mean |e| elsewhere (t >= 2 s)",
          _asmc_peaks),
    Claim("load05-within-0.2deg",
          "With 0.5 kg, the proposed controller's error stays within +-0.2 deg.",
          "4.1.4, Fig. 7(a)", "uk-arc max |e| on paper_sine_load05 for t >= 2 s <= 0.2 deg",
          _load05_band),
    Claim("current-smoother",
          "The proposed controller's current is smoother than PID's and SMC's.",
          "4.1.3-4.1.4, Figs. 6(c), 7(b), 7(d)",
          "current TV of uk-arc < pid's and < smc's on paper_sine and both load scenarios",
          _smoother),
    Claim("error-below-pid-under-load",
          "Under 0.5 kg and 1 kg loads the proposed controller's error is smaller than PID's.",
          "4.1.4, Figs. 7(a), 7(c)",
          "rms error (t >= 2 s) of uk-arc < pid's on paper_sine_load05 and paper_sine_load10",
          _smaller_than_pid),
    Claim("smc-between-under-load",
          "Under load, SMC's error lies between PID's and the proposed controller's.",
          "4.1.4, Figs. 7(a), 7(c)",
          "max |e| (t >= 2 s) uk-arc < smc < pid on both load scenarios", _smc_between_loads),
)  # fmt: skip


def evaluate_claims(metrics: Metrics) -> list[ClaimResult]:
    return [claim.evaluate(metrics) for claim in CLAIMS]


def claims_markdown(results: list[ClaimResult]) -> str:
    n_ok = sum(r.reproduced for r in results)
    lines = [
        "# The paper's claims on this simulation",
        "",
        f"{n_ok} of {len(results)} claims reproduced "
        "(numbers from `python scripts/reproduce_paper.py`).",
        "",
        "| claim | paper | criterion | measured | reproduced |",
        "|---|---|---|---|---|",
    ]
    for r in results:
        measured = "; ".join(f"{k} = {v:.4g}" for k, v in r.numbers.items())
        mark = "yes" if r.reproduced else "**no**"
        lines.append(f"| {r.claim} | {r.source} | {r.criterion} | {measured} | {mark} |")
    return "\n".join(lines) + "\n"
