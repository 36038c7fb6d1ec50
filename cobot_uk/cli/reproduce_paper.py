"""``reproduce_paper.py``: the paper's comparison as one command.

Runs the four paper scenarios with all seven controllers (gains from the fair rule, stored in
the scenario files), then writes figures, metrics.json, claims.json and claims.md.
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
    a = p.parse_args(argv)
    from cobot_uk.paper.reproduce import reproduce, write_outputs

    t0 = time.perf_counter()

    def progress(done, total, jr):
        flag = "" if jr.result.completed else "  (diverged: log kept)"
        print(f"[{done:2d}/{total}] {jr.job.scenario.name:18s} {jr.job.controller:8s}"
              f" {time.perf_counter() - t0:6.1f} s{flag}", file=sys.stderr, flush=True)  # fmt: skip

    try:
        rep = reproduce(engine=a.engine, workers=a.workers, progress=progress)
        written = write_outputs(rep, a.out)
    except CobotUKError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    n_ok = sum(c.reproduced for c in rep.claims)
    print(f"\n{n_ok} of {len(rep.claims)} claims of the paper reproduced:")
    for c in rep.claims:
        print(f"  [{'yes' if c.reproduced else ' no'}] {c.claim}")
    print(f"\nwrote {', '.join(p.name for p in written)} into {a.out}/ "
          f"in {time.perf_counter() - t0:.1f} s")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
