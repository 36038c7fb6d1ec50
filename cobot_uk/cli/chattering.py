"""``chattering.py``: the current TV each source of roughness leaves, one switched off at a time.

Runs :func:`cobot_uk.paper.chattering.study` on the paper's sine (tuned gains) and on the
Panda main job (library defaults) and writes the tables as markdown (``--out``).
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace
from pathlib import Path

from cobot_uk.cli.common import EXIT_STATUS_HELP, description, guarded, positive_int
from cobot_uk.data import scenarios_dir
from cobot_uk.outputs import check_file_target, write_text_atomic

CASES = (  # (shipped scenario, title, at the library default gains)
    ("paper_sine.toml", "paper_sine: single joint, gains of the fair rule", False),
    ("panda_sine.toml", "panda_sine: the main job, library default gains", True),
)


@guarded
def main(argv: list[str] | None = None) -> int:
    from cobot_uk.experiments.campaign import default_workers

    p = argparse.ArgumentParser(description=description(__doc__),
                                epilog=EXIT_STATUS_HELP)  # fmt: skip
    p.add_argument("--out", type=Path, default=Path("docs/chattering_runs.md"))
    p.add_argument("--workers", type=positive_int("--workers"), default=default_workers())
    a = p.parse_args(argv)
    check_file_target(a.out)
    from cobot_uk.paper import chattering
    from cobot_uk.scenario import load_scenario

    t0 = time.perf_counter()
    parts = [
        "# Sources of current roughness, one switched off at a time",
        "",
        "Made by `python scripts/chattering.py`; read with docs/chattering.md.",
        "",
    ]
    for path, title, defaults in CASES:
        sc = load_scenario(scenarios_dir() / path)
        if defaults:  # the library's default gains, not the arm's tuned ones
            sc = replace(sc, controllers={c: {} for c in sc.controllers})
        table = chattering.study(sc, workers=a.workers)
        parts.append(chattering.markdown(title, table, chattering.CONTROLLERS))
        print(parts[-1], flush=True)
    write_text_atomic(a.out, "\n".join(parts))
    print(f"wrote {a.out} in {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
