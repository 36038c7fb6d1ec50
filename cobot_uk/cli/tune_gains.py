"""``tune_gains.py``: the documented gain rule, applied to every controller alike.

Runs :func:`cobot_uk.tuning.tune` (same objective, same search, same budget) for each
controller on the tuning scenario and writes the gains, with a note saying how they were
obtained, into the scenario files given (below their ``# --- gains`` marker line).
"""

from __future__ import annotations

import argparse
import multiprocessing
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from cobot_uk.controllers import CONTROLLERS
from cobot_uk.errors import CobotUKError, ScenarioError
from cobot_uk.experiments.campaign import default_workers
from cobot_uk.scenario import load_scenario
from cobot_uk.tuning import Objective, SearchResult, tune
from cobot_uk.tuning.search import DESCRIPTION

MARKER = "# --- gains: written by scripts/tune_gains.py; do not edit below this line by hand ---"


def _toml_value(x) -> str:
    if isinstance(x, str):
        return '"' + x.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in x) + "]"
    return repr(float(x)) if isinstance(x, float) else str(x)


def gains_block(results: list[SearchResult], meta: dict) -> str:
    lines = [MARKER, "[tuning]"]
    lines += [f"{k} = {_toml_value(v)}" for k, v in meta.items()]
    lines += ["", "[tuning.score]  # J of the tuned gains on the tuning scenario"]
    lines += [f"{r.controller} = {r.score:.6g}" for r in results]
    lines += ["", "[tuning.default_score]  # J of the library default gains"]
    lines += [f"{r.controller} = {r.default_score:.6g}" for r in results]
    for r in results:
        lines += ["", f"[controllers.{r.controller}]"]
        lines += [f"{k} = {_toml_value(v)}" for k, v in r.gains.items()]
    return "\n".join(lines) + "\n"


def write_gains(path: Path, block: str) -> None:
    text = path.read_text()
    if MARKER not in text:
        raise ScenarioError(f"{path}: no line {MARKER!r} to write the gains below")
    path.write_text(text[: text.index(MARKER)] + block)
    load_scenario(path)  # the file must still parse


def kept_results(scenario, names: list[str], meta: dict) -> list[SearchResult]:
    """The tuned gains already in ``scenario`` for every controller not re-tuned now.

    Only kept when they were obtained by the same rule (objective, budget, seed and tuning
    scenario): a new controller can then be tuned alone and joins the others on equal terms.
    """
    old = scenario.tuning
    same_rule = all(old.get(k) == meta[k] for k in ("objective", "budget", "seed", "tuned_on"))
    kept = []
    for c, gains in scenario.controllers.items():
        if c in names or c not in old.get("score", {}):
            continue
        if not same_rule:
            raise ScenarioError(
                f"{scenario.name}: the gains of {c!r} were tuned by another rule (objective, "
                "budget, seed or scenario differ); re-tune every controller (omit --controller)"
            )
        kept.append(SearchResult(c, dict(gains), float(old["score"][c]),
                                 float(old["default_score"][c]), int(old["budget"])))  # fmt: skip
    return kept


def _tune_one(args) -> SearchResult:
    scenario_path, controller, budget, seed = args
    return tune(load_scenario(scenario_path), controller, budget=budget, seed=seed)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="tune_gains.py", description=__doc__.split("\n")[0])
    p.add_argument("--tune-on", type=Path, default=Path("scenarios/paper_step.toml"))
    p.add_argument(
        "--write", type=Path, nargs="*", default=sorted(Path("scenarios").glob("paper_*.toml"))
    )
    p.add_argument("--controller", default=",".join(CONTROLLERS))
    p.add_argument("--budget", type=int, default=200)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=int, default=default_workers())
    a = p.parse_args(argv)
    try:
        names = [c for c in a.controller.split(",") if c]
        scenario = load_scenario(a.tune_on)
        meta = {
            "note": "Every controller's gains come from the same rule: the same search, with "
            "the same budget, on the same tuning scenario, through the same actuator and limits.",
            "method": DESCRIPTION,
            "objective": Objective().describe(),
            "tuned_on": scenario.name,
            "budget": a.budget,
            "seed": a.seed,
            "command": f"python scripts/tune_gains.py --budget {a.budget} --seed {a.seed}",
        }
        kept = kept_results(scenario, names, meta)  # checked before any run
        t0 = time.perf_counter()
        jobs = [(a.tune_on, name, a.budget, a.seed) for name in names]
        ctx = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=a.workers, mp_context=ctx) as pool:
            results = []
            for r in pool.map(_tune_one, jobs):
                print(f"{r.controller:8s} J = {r.score:.4g} (default {r.default_score:.4g}) "
                      f"after {r.evaluations} runs: {r.gains}", flush=True)  # fmt: skip
                results.append(r)
        order = {c: i for i, c in enumerate(CONTROLLERS)}
        results = sorted(kept + results,
                         key=lambda r: order.get(r.controller, len(order)))  # fmt: skip
        block = gains_block(results, meta)
        for path in a.write:
            write_gains(path, block)
            print(f"wrote gains into {path}")
        print(f"done in {time.perf_counter() - t0:.1f} s")
        return 0
    except CobotUKError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
