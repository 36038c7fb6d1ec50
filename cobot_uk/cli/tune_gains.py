"""``tune_gains.py``: the documented gain rule, applied to every controller alike.

Runs :func:`cobot_uk.tuning.tune` (same objective, same search, same budget) for each
controller on the tuning scenario, prints the gains and, with ``--write FILE ...``, writes them
with a note saying how they were obtained into those scenario files (below their ``# --- gains``
marker line). Only the tuned controllers' ``[controllers.NAME]`` tables and their entries in
``[tuning.score]`` / ``[tuning.default_score]`` change; every other line of the file (the other
controllers' gains and scores, comments) stays as it was.

Every ``--write`` file is checked before any tuning runs, and the files are written all or none:
each new text is made (and loaded as a scenario) first, then each is put beside its file and
moved over it. The project's shipped scenarios are written only with ``--write-shipped``.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import signal
import stat
import tempfile
import time
import tomllib
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path

import tomlkit
from tomlkit.exceptions import TOMLKitError
from tomlkit.items import InlineTable, Table

from cobot_uk import data
from cobot_uk.cli.common import (
    EXIT_STATUS_HELP,
    RunFailedError,
    description,
    guarded,
    positive_int,
    seed_int,
)
from cobot_uk.controllers import CONTROLLERS
from cobot_uk.errors import CobotUKError, ControllerError, ScenarioError
from cobot_uk.experiments.campaign import default_workers
from cobot_uk.interrupts import worker_pool
from cobot_uk.outputs.folder import deferred_interrupt
from cobot_uk.scenario import Scenario, load_scenario, scenario_from_mapping
from cobot_uk.tuning import Objective, SearchResult, space_for, tune
from cobot_uk.tuning.search import DESCRIPTION

MARKER = "# --- gains: written by scripts/tune_gains.py; do not edit below this line by hand ---"
# the project's own scenarios: the clone's scenarios/, or the installed copy's (never written)
SHIPPED_DIR = data.scenarios_dir()
DEFAULT_TUNE_ON = SHIPPED_DIR / "paper_step.toml"
RULE = ("objective", "budget", "seed", "tuned_on")  # what makes two tunings the same rule
SCORE_TABLES = {
    "score": "J of the tuned gains on the tuning scenario",
    "default_score": "J of the library default gains",
}


def rule_meta(tuned_on: str, budget: int, seed: int, plants: int = 0, plant_seed: int = 1000,
              tune_on_path: str | None = None) -> dict:  # fmt: skip
    """The ``[tuning]`` table written with the gains: how they were obtained."""
    if plants:
        tuned_on = (f"{tuned_on} on {plants} training plants (the campaigns' distributions, "
                    f"seed {plant_seed}; evaluation campaigns use other seeds)")  # fmt: skip
    command = f"python scripts/tune_gains.py --budget {budget} --seed {seed}"
    if tune_on_path:
        command += f" --tune-on {tune_on_path}"
    if plants:
        command += f" --train-plants {plants} --train-seed {plant_seed}"
    return {
        "note": "Every controller's gains come from the same rule: the same search, with "
        "the same budget, on the same tuning scenario, through the same actuator and limits.",
        "method": DESCRIPTION,
        "objective": Objective().describe(),
        "tuned_on": tuned_on,
        "budget": budget,
        "seed": seed,
        "command": command,
    }


def kept_results(
    scenario: Scenario, names: list[str], meta: dict, where: str | None = None
) -> list[SearchResult]:
    """The tuned gains already in ``scenario`` for every controller not re-tuned now.

    Only kept when they were obtained by the same rule (objective, budget, seed and tuning
    scenario): a new controller can then be tuned alone and joins the others on equal terms.
    Otherwise a :class:`ScenarioError` names ``where`` (the file) and every such controller.
    """
    old = scenario.tuning
    scores = old.get("score", {}) if isinstance(old.get("score"), dict) else {}
    defaults = old.get("default_score", {}) if isinstance(old.get("default_score"), dict) else {}
    others = [c for c in scenario.controllers if c not in names and c in scores]
    differ = [k for k in RULE if old.get(k) != meta[k]]
    if others and differ:
        said = ", ".join(f"{k} {old.get(k)!r} there, {meta[k]!r} now" for k in differ)
        raise ScenarioError(
            f"{where or scenario.name}: the gains of {', '.join(others)} were tuned by another "
            f"rule ({said}); re-tune them too: --controller {','.join([*names, *others])}"
        )
    budget = int(old.get("budget", 0))
    kept = []
    for c in others:
        default = float(defaults.get(c, math.nan))
        kept.append(
            SearchResult(c, dict(scenario.controllers[c]), float(scores[c]), default, budget)
        )
    return kept


# --- checking the input, all of it before any tuning ------------------------------------------


def controller_names(text: str) -> list[str]:
    names = list(dict.fromkeys(c.strip() for c in text.split(",") if c.strip()))
    if not names:
        raise ScenarioError("--controller: no controller named")
    for name in names:
        try:
            space_for(name)
        except CobotUKError as exc:
            raise ScenarioError(f"--controller: {exc}") from None
    return names


def _scenario_of_text(text: str, path: Path) -> Scenario:
    """The scenario ``text`` would be as the file ``path`` (as :func:`load_scenario` reads it)."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}") from None
    return scenario_from_mapping(data, where=str(path), base=path.resolve().parent)


def read_tune_on(path: Path) -> Scenario:
    if not path.exists():
        raise ScenarioError(f"--tune-on {path}: no such file")
    if not path.is_file():
        raise ScenarioError(f"--tune-on {path}: not a regular file")
    try:
        return load_scenario(path)
    except OSError as exc:
        raise ScenarioError(f"--tune-on {path}: cannot read ({exc.strerror or exc})") from None


@dataclass(frozen=True)
class Target:
    """A ``--write`` file, read and checked."""

    path: Path  # as given (what messages name)
    real: Path  # the file itself (a link resolved): what is replaced
    raw: bytes
    text: str
    scenario: Scenario


def is_shipped(path: Path) -> bool:
    return path.resolve().is_relative_to(SHIPPED_DIR.resolve())


def refuse_installed(where: str) -> None:
    """The shipped scenarios are written in a clone only: an installed copy's are package data,
    which the next install replaces."""
    if data.repository_root() is None:
        raise ScenarioError(
            f"{where}: this cobot_uk is an installed copy, whose shipped scenarios "
            f"({SHIPPED_DIR}) are package data that the next install replaces; write them in a "
            "clone of the repository (python scripts/tune_gains.py there), or --write a copy "
            "of the scenario"
        )


def read_target(path: Path, *, write_shipped: bool = False) -> Target:
    """Check that ``path`` can take the gains: a readable, writable UTF-8 scenario file with
    the marker line (and, if it is one of the project's own, that ``--write-shipped`` says so)."""
    where = f"--write {path}"
    if not path.exists():
        raise ScenarioError(f"{where}: no such file")
    if not path.is_file():
        raise ScenarioError(f"{where}: not a regular file")
    real = path.resolve()
    if is_shipped(real):
        refuse_installed(where)
    if is_shipped(real) and not write_shipped:
        raise ScenarioError(
            f"{where}: one of the project's shipped scenarios ({SHIPPED_DIR}); "
            "pass --write-shipped to write into it"
        )
    if not os.access(real, os.R_OK):
        raise ScenarioError(f"{where}: not readable")
    if not os.access(real, os.W_OK) or not os.access(real.parent, os.W_OK | os.X_OK):
        raise ScenarioError(f"{where}: not writable (the file or its folder {real.parent})")
    try:
        raw = real.read_bytes()
    except OSError as exc:
        raise ScenarioError(f"{where}: cannot read ({exc.strerror or exc})") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{where}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    if MARKER not in (line.strip() for line in text.splitlines()):
        raise ScenarioError(f"{where}: no line {MARKER!r} to write the gains below")
    try:
        tomlkit.parse(text)
    except TOMLKitError as exc:
        raise ScenarioError(f"{where}: not valid TOML: {exc}") from None
    try:
        scenario = _scenario_of_text(text, path)
    except CobotUKError as exc:
        raise ScenarioError(f"{where}: {exc}") from None
    return Target(path, real, raw, text, scenario)


def read_targets(paths: list[Path], *, write_shipped: bool) -> list[Target]:
    targets, seen = [], set()
    for path in paths:
        target = read_target(path, write_shipped=write_shipped)
        if target.real not in seen:
            seen.add(target.real)
            targets.append(target)
    return targets


# --- the new texts ---------------------------------------------------------------------------


def _table(values: dict, comment: str | None = None):
    table = tomlkit.table()
    if comment:
        table.comment(comment)
        table.trivia.comment_ws = "  "
    for k, v in values.items():
        table[k] = v
    return table


def _set_gains(controllers, name: str, gains: dict) -> None:
    """``[controllers.NAME]`` holds ``gains`` and nothing else; an existing table is changed in
    place (its comments and order kept), a new one added."""
    table = controllers.get(name)
    if not isinstance(table, (Table, InlineTable)):
        controllers[name] = _table(gains)
        return
    for key in [k for k in table if k not in gains]:
        del table[key]
    for key, value in gains.items():
        table[key] = value


def _score(x: float) -> float:
    return float(f"{x:.6g}")


def updated_text(target: Target, results: list[SearchResult], meta: dict) -> str:
    """``target``'s text with the tuned controllers' gains and scores replaced (or added) and
    the ``[tuning]`` note set; nothing else changes. The new text is loaded as a scenario and
    checked to hold what was meant, before anything is written."""
    doc = tomlkit.parse(target.text)
    if "tuning" not in doc:
        doc["tuning"] = tomlkit.table()
    tuning = doc["tuning"]
    for k, v in meta.items():
        tuning[k] = v
    for key, comment in SCORE_TABLES.items():
        if key not in tuning:
            tuning[key] = _table({}, comment)
    for r in results:
        tuning["score"][r.controller] = _score(r.score)
        tuning["default_score"][r.controller] = _score(r.default_score)
    if "controllers" not in doc:
        doc["controllers"] = tomlkit.table(is_super_table=True)
    for r in results:
        _set_gains(doc["controllers"], r.controller, r.gains)
    text = tomlkit.dumps(doc)

    where = f"--write {target.path}"
    try:
        new = _scenario_of_text(text, target.path)
    except CobotUKError as exc:
        raise ScenarioError(f"{where}: the gains would not load: {exc}") from None
    tuned = {r.controller: r for r in results}
    old = target.scenario
    for c in set(old.controllers) | set(new.controllers):
        want = dict(tuned[c].gains) if c in tuned else old.controllers.get(c)
        if new.controllers.get(c) != want:
            raise ScenarioError(f"{where}: the new text would hold other gains of {c!r}")
    for key in SCORE_TABLES:
        before, after = old.tuning.get(key, {}), new.tuning.get(key, {})
        for c in set(before) | set(after):
            if c not in tuned and before.get(c) != after.get(c):
                raise ScenarioError(f"{where}: the new text would change {key} of {c!r}")
    return text


# --- tuning ----------------------------------------------------------------------------------


def training_set(scenario: Scenario, plants: int, seed: int) -> list[Scenario]:
    """The scenario itself (``plants = 0``), or ``plants`` plants sampled from it with the
    campaigns' default distributions and seed ``seed`` (keep that seed apart from the
    evaluation campaigns' so that their plants stay held out)."""
    if plants == 0:
        return [scenario]
    from cobot_uk.campaigns import CampaignSpec, sample_plants
    from cobot_uk.scenario.build import resolve_robot

    spec = CampaignSpec(samples=plants, seed=seed)
    return [p.scenario for p in sample_plants(spec, scenario, resolve_robot(scenario))]


def _tune_one(args) -> SearchResult:
    scenario_path, controller, budget, seed, plants, plant_seed = args
    train = training_set(load_scenario(scenario_path), plants, plant_seed)
    return tune(train, controller, budget=budget, seed=seed)


def _children(pid: int) -> list[int]:
    """The processes ``pid`` started (Linux; none known elsewhere)."""
    out = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        with contextlib.suppress(OSError, ValueError):
            out += [int(c) for c in (task / "children").read_text().split()]
    return out


def _stop(pool: ProcessPoolExecutor) -> None:
    """End the workers now (a run in progress would otherwise be waited for), and any helper
    process one had started (mujoco's import runs one, which would print a traceback)."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    for proc in procs:  # held still, so that it starts nothing more
        with contextlib.suppress(Exception):
            os.kill(proc.pid, signal.SIGSTOP)
    for proc in procs:
        for child in _children(proc.pid):
            with contextlib.suppress(OSError):
                os.kill(child, signal.SIGKILL)
        with contextlib.suppress(Exception):
            proc.kill()
    pool.shutdown(wait=False, cancel_futures=True)


def tune_all(tune_on: Path, names: list[str], budget: int, seed: int, workers: int,
             plants: int = 0, plant_seed: int = 1000):  # fmt: skip
    """Tune each controller in a worker process; one line per controller as it finishes.

    A worker's :class:`CobotUKError` is bad input (exit 2), any other error or a worker that
    died a failed run (exit 1), each with its own message naming the controller."""
    pool = worker_pool(min(workers, len(names)))
    try:
        futures: dict[str, Future] = {
            name: pool.submit(_tune_one, (tune_on, name, budget, seed, plants, plant_seed))
            for name in names
        }
        results = []
        for name, future in futures.items():
            try:
                r = future.result()
            except ControllerError as exc:  # the controller's own code failed: a failed run
                raise RunFailedError(f"tuning {name} failed ({exc}); nothing was written") from None
            except CobotUKError as exc:
                raise ScenarioError(f"tuning {name} on {tune_on}: {exc}") from None
            except BrokenProcessPool:
                raise RunFailedError(
                    f"tuning {name}: a worker process died; nothing was written"
                ) from None
            except Exception as exc:
                raise RunFailedError(
                    f"tuning {name} failed ({type(exc).__name__}: {exc}); nothing was written"
                ) from None
            print(f"{r.controller:8s} J = {r.score:.4g} (default {r.default_score:.4g}) "
                  f"after {r.evaluations} runs: {r.gains}", flush=True)  # fmt: skip
            results.append(r)
        pool.shutdown(wait=True)
    except BaseException:
        _stop(pool)
        raise
    return results


# --- writing, all or none --------------------------------------------------------------------


def _temp_beside(path: Path, data: bytes) -> Path:
    fd, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    tmp = Path(name)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, stat.S_IMODE(path.stat().st_mode))
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return tmp


def write_all(texts: list[tuple[Target, str]]) -> None:
    """Write every new text or none: each goes to a temporary file beside its target first,
    then all are moved over their targets (those already moved are put back on a failure)."""
    for target, _ in texts:  # a file edited while the tuning ran is not overwritten
        try:
            same = target.real.read_bytes() == target.raw
        except OSError:
            same = False
        if not same:
            raise ScenarioError(
                f"--write {target.path}: changed while the tuning ran; no file was changed"
            )
    temps: list[Path] = []
    try:
        for target, text in texts:
            try:
                temps.append(_temp_beside(target.real, text.encode("utf-8")))
            except OSError as exc:
                raise ScenarioError(
                    f"--write {target.path}: cannot write ({exc.strerror or exc}); "
                    "no file was changed"
                ) from None
        done: list[Target] = []
        with deferred_interrupt():  # all moved or none; a Ctrl-C then is raised after
            for (target, _), tmp in zip(texts, temps, strict=True):
                try:
                    os.replace(tmp, target.real)
                except OSError as exc:
                    for back in done:  # put back what was already moved
                        with contextlib.suppress(OSError):
                            os.replace(_temp_beside(back.real, back.raw), back.real)
                    raise ScenarioError(
                        f"--write {target.path}: cannot write ({exc.strerror or exc}); "
                        "no file was changed"
                    ) from None
                done.append(target)
    finally:
        for tmp in temps:
            tmp.unlink(missing_ok=True)


# --- the command -----------------------------------------------------------------------------


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        description=description(__doc__),
        epilog=EXIT_STATUS_HELP + ". Nothing is written unless every controller was tuned and "
        "every --write file checked.",
    )
    p.add_argument("--tune-on", type=Path, default=DEFAULT_TUNE_ON, metavar="FILE",
                   help="the tuning scenario (default: scenarios/paper_step.toml)")  # fmt: skip
    p.add_argument(
        "--write", type=Path, nargs="+", default=[], metavar="FILE",
        help="scenario files to write the gains into, below their gains marker line; only the "
        "tuned controllers' tables and scores change (default: none, the gains are printed)",
    )  # fmt: skip
    p.add_argument(
        "--write-shipped",
        action="store_true",
        help=f"allow --write into the project's own scenarios ({SHIPPED_DIR})",
    )
    p.add_argument("--controller", default=",".join(CONTROLLERS), metavar="A,B,...",
                   help="controllers to tune (default: every registered one)")  # fmt: skip
    p.add_argument("--budget", type=positive_int("--budget"), default=200,
                   help="closed-loop runs per controller (default: 200)")  # fmt: skip
    p.add_argument("--seed", type=seed_int("--seed"), default=0,
                   help="the search's seed (default: 0)")  # fmt: skip
    p.add_argument("--train-plants", type=positive_int("--train-plants", minimum=0), default=0,
                   help="tune on this many sampled plants (mean score) instead of the tuning "
                   "scenario's one plant (default 0: the scenario itself)")  # fmt: skip
    p.add_argument("--train-seed", type=seed_int("--train-seed"), default=1000,
                   help="campaign seed of the training plants (default 1000; keep evaluation "
                   "campaigns on other seeds)")  # fmt: skip
    p.add_argument("--workers", type=positive_int("--workers"), default=default_workers(),
                   help="worker processes (default: %(default)s)")  # fmt: skip
    return p


def _display(path: Path) -> str:
    """A path as the command that made the gains shows it (relative to the project)."""
    try:
        return path.resolve().relative_to(SHIPPED_DIR.parent).as_posix()
    except ValueError:
        return str(path)


@guarded
def main(argv: list[str] | None = None) -> int:
    a = parser().parse_args(argv)
    if a.write_shipped:
        refuse_installed("--write-shipped")
    names = controller_names(a.controller)
    scenario = read_tune_on(a.tune_on)
    shipped = a.tune_on.resolve() == DEFAULT_TUNE_ON.resolve()
    meta = rule_meta(scenario.name, a.budget, a.seed, a.train_plants, a.train_seed,
                     None if shipped else _display(a.tune_on))  # fmt: skip
    if a.train_plants:
        training_set(scenario, a.train_plants, a.train_seed)  # checked before any tuning
    targets = read_targets(a.write, write_shipped=a.write_shipped)
    for target in targets:  # gains of another rule must not be left beside the new ones
        kept_results(target.scenario, names, meta, where=f"--write {target.path}")

    t0 = time.perf_counter()
    results = tune_all(a.tune_on, names, a.budget, a.seed, a.workers, a.train_plants,
                       a.train_seed)  # fmt: skip
    texts = [(t, updated_text(t, results, meta)) for t in targets]  # all made before any write
    write_all(texts)
    for target, _ in texts:
        print(f"wrote the gains of {', '.join(names)} into {target.path}")
    if not targets:
        doc = tomlkit.document()
        doc["controllers"] = tomlkit.table(is_super_table=True)
        for r in results:
            doc["controllers"][r.controller] = _table(r.gains)
        print("\n# nothing written (no --write); the tuned gains:\n" + tomlkit.dumps(doc).strip())
    print(f"done in {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
