"""``fronts.py``: accuracy-against-chattering fronts of every controller, same search and budget.

Searches each controller's gain space on the tuning scenario (NSGA-II, three objectives:
steady error, rms error, current TV), runs the front points on the held-out scenarios, runs the
single-score tuned gains of the scenario files everywhere, and writes ``fronts.json``,
``fronts.md`` and one figure per scenario into ``--out`` (default ``docs/fronts``).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from cobot_uk.cli.common import EXIT_STATUS_HELP, description, guarded, positive_int, seed_int
from cobot_uk.data import scenarios_dir
from cobot_uk.outputs import OutputFolder

DEFAULT_CONTROLLERS = "uk-arc,uk-arc-bl,uk-p1p2,pid,smc,asmc,ctc"
HELD_OUT = ("paper_sine", "paper_sine_load05", "paper_sine_load10")


def _write_reports(fs, out: Path, names: list[str]) -> None:
    from cobot_uk.paper import fronts as report

    md = out / "fronts.md"
    md.write_text(report.table(fs, names))
    written = [md] + [report.figure(fs, s, out / f"fronts_{s}.png", names) for s in fs.scenarios]
    print(f"wrote {out / 'fronts.json'}, {', '.join(str(w) for w in written)}")


@guarded
def main(argv: list[str] | None = None) -> int:
    from cobot_uk.experiments.campaign import default_workers

    p = argparse.ArgumentParser(description=description(__doc__),
                                epilog=EXIT_STATUS_HELP)  # fmt: skip
    p.add_argument("--tune-on", type=Path, default=scenarios_dir() / "paper_step.toml",
                   help="the tuning scenario (default: the shipped paper_step.toml)")  # fmt: skip
    p.add_argument("--held-out", default=",".join(HELD_OUT),
                   help="scenario names beside --tune-on (comma-separated)")  # fmt: skip
    p.add_argument("--controller", default=DEFAULT_CONTROLLERS)
    p.add_argument("--budget", type=positive_int("--budget"), default=192,
                   help="runs per controller")  # fmt: skip
    p.add_argument("--population", type=positive_int("--population", minimum=2), default=32)
    p.add_argument("--seed", type=seed_int("--seed"), default=0)
    p.add_argument("--workers", type=positive_int("--workers"), default=default_workers())
    p.add_argument("--out", type=Path, default=Path("docs/fronts"))
    p.add_argument("--overwrite", action="store_true",
                   help="replace a non-empty --out whole (docs/fronts is one)")  # fmt: skip
    p.add_argument("--replot", action="store_true",
                   help="redraw figures and table from --out/fronts.json only")  # fmt: skip
    a = p.parse_args(argv)
    from cobot_uk.experiments.campaign import Job, run_campaign
    from cobot_uk.paper import fronts as report
    from cobot_uk.scenario import load_scenario
    from cobot_uk.tuning.fronts import evaluate_on, evaluation_of, search_fronts
    from cobot_uk.tuning.objective import Objective

    if a.replot:
        fs = report.FrontSet.load(a.out / "fronts.json")
        _write_reports(fs, a.out, fs.meta.get("controllers") or list(fs.fronts[fs.scenarios[0]]))
        return 0
    from cobot_uk.errors import InvalidParameterError
    from cobot_uk.tuning.space import space_for

    names = [c for c in a.controller.split(",") if c]
    for name in names:  # every name and number checked before any run
        space_for(name)
    if not names or a.budget < 1 or a.population < 2:
        raise InvalidParameterError(
            f"need controllers, --budget >= 1 and --population >= 2; got {names}, "
            f"{a.budget} and {a.population}"
        )
    tuning = load_scenario(a.tune_on)
    held = [load_scenario(a.tune_on.parent / f"{n}.toml") for n in a.held_out.split(",") if n]
    folder = OutputFolder(a.out, overwrite=a.overwrite)  # checked before any run
    t0 = time.perf_counter()

    def progress(done, total):
        print(f"  {done}/{total} runs, {time.perf_counter() - t0:.0f} s", file=sys.stderr,
              flush=True)  # fmt: skip

    duration = Objective().duration_s
    print(f"searching fronts on {tuning.name} ({a.budget} runs per controller)", flush=True)
    fronts = search_fronts(tuning, names, budget=a.budget, population=a.population,
                           seed=a.seed, duration_s=duration, workers=a.workers,
                           progress=progress)  # fmt: skip
    print("running the front points on the held-out scenarios", flush=True)
    per_scenario = {tuning.name: fronts, **evaluate_on(fronts, held, workers=a.workers,
                                                         progress=progress)}  # fmt: skip
    jobs = [Job(tuning, c, duration_s=duration) for c in names]
    jobs += [Job(sc, c) for sc in held for c in names]
    tuned: dict[str, dict] = {}
    for jr in run_campaign(jobs, workers=a.workers):
        tuned.setdefault(jr.job.scenario.name, {})[jr.job.controller] = evaluation_of(jr)
    meta = dict(fronts[names[0]].meta)
    meta["command"] = (f"python scripts/fronts.py --overwrite --budget {a.budget} --population "
                       f"{a.population} --seed {a.seed}")  # fmt: skip
    meta["controllers"] = names
    fs = report.FrontSet(per_scenario, tuned, meta)
    with folder as tmp:
        fs.save(tmp / "fronts.json")
        _write_reports(fs, tmp, names)
    print(f"done in {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
