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

from cobot_uk.errors import CobotUKError
from cobot_uk.experiments.campaign import ENGINES, default_workers


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="reproduce_paper.py", description=__doc__.split("\n")[0])
    p.add_argument("--out", type=Path, default=Path("runs/paper"), help="output folder")
    p.add_argument("--engine", choices=ENGINES, default="process")
    p.add_argument("--workers", type=int, default=default_workers())
    p.add_argument("--seeds", type=int, default=5, help="plant seeds 0..N-1 (default 5)")
    p.add_argument("--fronts", type=Path, default=None, help="default: docs/fronts/fronts.json")
    a = p.parse_args(argv)
    from cobot_uk.paper.fronts import FRONTS_FILE
    from cobot_uk.paper.reproduce import reproduce, write_outputs
    from cobot_uk.paper.verdict import DEPENDS, NO, TIE, YES

    t0 = time.perf_counter()

    def progress(done, total, jr):
        flag = "" if jr.result.completed else "  (diverged: log kept)"
        print(f"[{done:2d}/{total}] {jr.job.scenario.name:18s} {jr.job.controller:8s}"
              f" {time.perf_counter() - t0:6.1f} s{flag}", file=sys.stderr, flush=True)  # fmt: skip

    try:
        if a.seeds < 1:
            raise CobotUKError(f"--seeds must be >= 1, got {a.seeds}")
        rep = reproduce(engine=a.engine, workers=a.workers, seeds=range(a.seeds),
                        fronts=a.fronts or FRONTS_FILE, progress=progress)  # fmt: skip
        written = write_outputs(rep, a.out)
    except CobotUKError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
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
    print(f"\nwrote {', '.join(p.name for p in written)} into {a.out}/ "
          f"in {time.perf_counter() - t0:.1f} s")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
