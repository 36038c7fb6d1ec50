"""Where the UK controller's current roughness comes from: one source switched off at a time.

Each row of the study runs the same scenario with one change: a sensing effect off (encoder
quantisation, the velocity filter, both), the Coulomb term of the nominal friction ``Fbar``
off or smoothed to the velocity estimate's resolution, or (for ``uk-arc`` only) p3 removed at
the same gains, or p3's boundary layer widened with the bound (``uk-arc-bl`` at ``uk-arc``'s
gains). The current's total variation (TV) each leaves shows which source matters.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

from cobot_uk.analysis.metrics import tracking_metrics
from cobot_uk.experiments.campaign import Job, run_campaign
from cobot_uk.paper.ablation import ablation_gains
from cobot_uk.scenario import Scenario

# 10 counts of a 17-bit motor encoder through a 100:1 reducer per 1 ms period [rad/s]
SMOOTH_TO_NOISE = 10 * 2 * 3.141592653589793 / (2**17 * 100) / 1e-3


def _plant(**kw) -> Callable[[Scenario], Scenario]:
    return lambda sc: replace(sc, plant=replace(sc.plant, **kw))


def _nominal(**kw) -> Callable[[Scenario], Scenario]:
    return lambda sc: replace(sc, nominal=replace(sc.nominal, **kw))


def _both(*fs: Callable[[Scenario], Scenario]) -> Callable[[Scenario], Scenario]:
    def apply(sc: Scenario) -> Scenario:
        for f in fs:
            sc = f(sc)
        return sc

    return apply


SWITCHES: dict[str, Callable[[Scenario], Scenario]] = {
    "as is": lambda sc: sc,
    "encoder quantisation off": _plant(encoder_quantisation=False),
    "velocity filter off (raw difference)": _plant(velocity_filter=False),
    "ideal sensing (true state)": _plant(ideal_sensors=True),
    "Fbar without its Coulomb term": _nominal(friction="viscous"),
    f"Fbar's Coulomb sign smoothed to {SMOOTH_TO_NOISE:.2g} rad/s (10 counts/period)": _nominal(
        friction_smoothing=SMOOTH_TO_NOISE
    ),
    "ideal sensing and Fbar without Coulomb": _both(
        _plant(ideal_sensors=True), _nominal(friction="viscous")
    ),
}
# rows that change the law itself, run for uk-arc only: (label, controller, gains source)
LAW_SWITCHES = (
    ("p3 removed (uk-p1p2 at uk-arc's gains)", "uk-p1p2"),
    ("p3's layer widened with Pi (uk-arc-bl at uk-arc's gains, default slope)", "uk-arc-bl"),
)
CONTROLLERS = ("uk-arc", "uk-arc-bl", "ctc", "pid", "smc")


@dataclass(frozen=True)
class Cell:
    tv: float  # current total variation [A/s]
    steady: float  # steady error [deg]
    completed: bool


def study(
    scenario: Scenario,
    controllers: Sequence[str] = CONTROLLERS,
    *,
    duration_s: float | None = None,
    workers: int | None = None,
) -> dict[str, dict[str, Cell]]:
    """``row -> controller -> Cell`` for every switch (and the law rows for uk-arc)."""
    jobs, keys = [], []
    for row, change in SWITCHES.items():
        sc = change(scenario)
        for c in controllers:
            jobs.append(Job(sc, c, duration_s=duration_s))
            keys.append((row, c))
    if "uk-arc" in controllers:
        gains = ablation_gains(scenario, "uk-arc")
        for row, runs in LAW_SWITCHES:
            jobs.append(Job(scenario, runs, gains, duration_s=duration_s, label=row))
            keys.append((row, "uk-arc"))
    out: dict[str, dict[str, Cell]] = {}
    for (row, c), jr in zip(keys, run_campaign(jobs, workers=workers), strict=True):
        m = tracking_metrics(jr.result)
        out.setdefault(row, {})[c] = Cell(m.current_tv_A_per_s, m.steady_error, jr.result.completed)
    return out


def markdown(title: str, table: dict[str, dict[str, Cell]], controllers: Sequence[str]) -> str:
    lines = [f"### {title}", "", "Current TV [A/s] (steady error [deg]) with one source off:", ""]
    lines.append("| change | " + " | ".join(controllers) + " |")
    lines.append("|---" * (len(controllers) + 1) + "|")
    for row, cells in table.items():
        out = []
        for c in controllers:
            cell = cells.get(c)
            if cell is None:
                out.append("")
            elif not cell.completed:
                out.append("diverged")
            else:
                out.append(f"{cell.tv:.3g} ({cell.steady:.3g})")
        lines.append(f"| {row} | " + " | ".join(out) + " |")
    return "\n".join(lines) + "\n"
