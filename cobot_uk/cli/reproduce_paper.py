"""``reproduce_paper.py``: the paper's comparison as one command.

Runs the four paper scenarios with every controller (gains from the fair rule, stored in the
scenario files) and the UK law's ablations at equal gains, over several plant seeds, judges the
claims (with the fronts of ``scripts/fronts.py``), then writes figures, metrics.json,
claims.json, claims.md, ablation.md and ablation.png.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from cobot_uk import data
from cobot_uk.cli.common import (
    EXIT_STATUS_HELP,
    InterruptSaid,
    description,
    guarded,
    positive_int,
)
from cobot_uk.errors import CobotUKError, ScenarioError
from cobot_uk.experiments.campaign import ENGINES, default_workers
from cobot_uk.outputs import OutputFolder


@guarded
def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=description(__doc__),
                                epilog=EXIT_STATUS_HELP)  # fmt: skip
    p.add_argument("--out", type=Path, default=Path("runs/paper"), help="output folder")
    p.add_argument("--overwrite", action="store_true", help="replace a non-empty --out whole")
    p.add_argument("--engine", choices=ENGINES, default="process")
    p.add_argument("--workers", type=positive_int("--workers"), default=default_workers())
    p.add_argument("--seeds", type=positive_int("--seeds"), default=5,
                   help="plant seeds 0..N-1 (default 5)")  # fmt: skip
    p.add_argument("--fronts", type=Path, default=None,
                   help="the fronts the claims are judged on (default: the stored ones, "
                   f"{data.fronts_file()}; the fronts command makes others)")  # fmt: skip
    a = p.parse_args(argv)
    from cobot_uk.analysis.metrics import json_text, tracking_metrics
    from cobot_uk.paper.fronts import FRONTS_FILE, FrontSet
    from cobot_uk.paper.reproduce import PAPER_SCENARIOS, reproduce, write_outputs
    from cobot_uk.paper.verdict import DEPENDS, NO, TIE, YES

    fronts = a.fronts or FRONTS_FILE
    if not Path(fronts).is_file():
        raise ScenarioError(f"--fronts {fronts}: no such file (the fronts command makes it: "
                            "cobot-uk fronts, or scripts/fronts.py in a clone)")  # fmt: skip
    try:  # read now: a file that is not a fronts file is refused before the first job
        front_set = FrontSet.load(Path(fronts))
        front_set.check_covers(PAPER_SCENARIOS, fronts)  # all the claims are judged on
    except OSError as exc:
        raise ScenarioError(f"--fronts {fronts}: cannot be read ({exc.strerror or exc})") from None
    except CobotUKError as exc:
        raise ScenarioError(f"--fronts {exc}") from None
    folder = OutputFolder(a.out, overwrite=a.overwrite)  # checked before any run
    t0 = time.perf_counter()
    with folder as tmp:
        finished = (tmp / "jobs.jsonl").open("w")
        count = [0, 0]

        def progress(done, total, jr):
            flag = "" if jr.result.completed else "  (diverged: log kept)"
            print(f"[{done:2d}/{total}] {jr.job.scenario.name:18s} {jr.job.name:14s}"
                  f" {time.perf_counter() - t0:6.1f} s{flag}", file=sys.stderr,
                  flush=True)  # fmt: skip
            entry = {"scenario": jr.job.scenario.name, "run": jr.job.name,
                     "seed": jr.job.scenario.plant.seed, "completed": jr.result.completed,
                     "error": jr.error, "gains": jr.gains,
                     "metrics": tracking_metrics(jr.result).to_dict()}  # fmt: skip
            finished.write(json_text(entry, indent=None) + "\n")
            finished.flush()  # a kill loses at most the jobs in flight
            count[:] = [done, total]

        try:
            rep = reproduce(engine=a.engine, workers=a.workers, seeds=range(a.seeds),
                            fronts=front_set, progress=progress)  # fmt: skip
        except KeyboardInterrupt:
            finished.close()
            folder.incomplete(f"interrupted after {count[0]} of {count[1]} jobs; jobs.jsonl "
                              "holds the metrics of those that finished")  # fmt: skip
            print(f"\ninterrupted: {count[0]} finished jobs kept in {a.out}/jobs.jsonl",
                  file=sys.stderr)  # fmt: skip
            raise InterruptSaid from None  # one line
        finished.close()
        written = write_outputs(rep, tmp)
    n = {v: sum(c.verdict == v for c in rep.claims) for v in (YES, NO, TIE, DEPENDS)}
    print(f"\n{n[YES]} of {len(rep.claims)} claims of the paper reproduced, {n[NO]} not, "
          f"{n[TIE]} not distinguishable, {n[DEPENDS]} depend on the operating point "
          f"({len(rep.seeds)} plant seeds):")  # fmt: skip
    mark = {YES: "yes", NO: " no", TIE: " ~ ", DEPENDS: "<->"}
    variant = {c.id: c.verdict for c in rep.variant_claims}
    print("  (uk-arc | the variant uk-arc-bl in its place)")
    for c in rep.claims:
        print(f"  [{mark[c.verdict]} | {mark[variant.get(c.id, TIE)]}] {c.claim}")
    if rep.skipped:
        print(f"skipped (no tuned gains in the paper scenarios): {', '.join(rep.skipped)}")
    print(f"\nwrote {', '.join(p.name for p in written)}, jobs.jsonl into {a.out}/ "
          f"in {time.perf_counter() - t0:.1f} s")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
