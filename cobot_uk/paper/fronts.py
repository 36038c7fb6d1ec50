"""The fronts of the paper comparison: stored file, figure per scenario, table.

``docs/fronts/fronts.json`` holds, per scenario (the tuning one and the held-out ones) and per
controller, every evaluation of the front search (:mod:`cobot_uk.tuning.fronts`) and the point
of the single-score tuned gains, so the claims can be judged on it without re-running it.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from cobot_uk.analysis.metrics import json_text
from cobot_uk.analysis.pareto import best_at
from cobot_uk.data import fronts_file
from cobot_uk.errors import ScenarioError
from cobot_uk.paper.figures import COLORS, LABELS
from cobot_uk.tuning.fronts import Evaluation, Front

FRONTS_FILE = fronts_file()  # docs/fronts/fronts.json of the clone, else the installed copy
TV_LEVELS = (5.0, 10.0, 20.0, 50.0, 100.0, 300.0)  # A/s, the table's matched-chattering levels


# the controllers whose fronts and tuned points the claims are judged on, in every paper
# scenario (cobot_uk.paper.claims: on_fronts compares the UK law or its variant with these)
JUDGED_CONTROLLERS = ("uk-arc", "uk-arc-bl", "pid", "smc", "asmc")
_EVALUATION_KEYS = ("gains", "values", "completed")
_FRONT_KEYS = ("controller", "scenario", "meta", "evaluations")


def _fault(path, key: str, message: str) -> ScenarioError:
    return ScenarioError(f"{path}: {key}: {message}")


def _table(path, key: str, x, what: str = "a table") -> dict:
    if not isinstance(x, dict):
        raise _fault(path, key, f"must be {what}, got {_json_kind(x)}")
    return x


def _json_kind(x) -> str:
    kinds = {dict: "a table", list: "a list", str: "a string", bool: "a boolean",
             type(None): "null", int: "a number", float: "a number"}  # fmt: skip
    text = json.dumps(x) if not isinstance(x, (dict, list, type(None))) else ""
    return kinds.get(type(x), type(x).__name__) + (f" ({text})" if text else "")


def _known(path, key: str, d: dict, allowed: Sequence[str], required: Sequence[str]) -> None:
    unknown = [k for k in d if k not in allowed]
    if unknown:
        raise _fault(path, f"{key}.{unknown[0]}" if key else unknown[0],
                     f"unknown key; allowed: {', '.join(allowed)}")  # fmt: skip
    missing = [k for k in required if k not in d]
    if missing:
        raise _fault(path, f"{key}.{missing[0]}" if key else missing[0], "missing")


def _number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _check_evaluation(path, key: str, e) -> None:
    """One evaluation: ``gains`` (names to finite numbers), ``values`` (3 numbers: steady,
    rms [deg], TV [A/s], finite and not negative where ``completed``; a diverged run's are
    null, or NaN in a file written before the writer was strict), ``completed``."""
    _table(path, key, e)
    _known(path, key, e, _EVALUATION_KEYS, _EVALUATION_KEYS)
    gains = _table(path, f"{key}.gains", e["gains"])
    for name, g in gains.items():
        if not _number(g) or not math.isfinite(g):
            raise _fault(path, f"{key}.gains.{name}", f"must be a finite number, got "
                         f"{_json_kind(g)}")  # fmt: skip
    if not isinstance(e["completed"], bool):
        raise _fault(path, f"{key}.completed", f"must be true or false, got "
                     f"{_json_kind(e['completed'])}")  # fmt: skip
    values = e["values"]
    if isinstance(values, list) and e["completed"] is False:  # a diverged run's: null
        values = [math.nan if x is None else x for x in values]
    if not isinstance(values, list) or len(values) != 3 or not all(map(_number, values)):
        raise _fault(path, f"{key}.values", "must be 3 numbers (steady error, rms error [deg], "
                     f"current TV [A/s]), got {json.dumps(values)[:80]}")  # fmt: skip
    if e["completed"] and not all(math.isfinite(x) for x in values):
        raise _fault(path, f"{key}.values", f"{json.dumps(values)} of a completed run: every "
                     "value must be finite (a diverged run has completed = false)")  # fmt: skip
    if e["completed"] and any(x < 0 for x in values):
        raise _fault(path, f"{key}.values", f"{json.dumps(values)}: an error and a current "
                     "variation are never negative")  # fmt: skip


def check_fronts_doc(doc, path) -> None:
    """Refuse a fronts file's content (``doc``, its JSON) that is not what
    :meth:`FrontSet.to_dict` writes, naming the file and the key: ``fronts`` (scenario ->
    controller -> ``{controller, scenario, meta, evaluations}``), ``tuned`` (scenario ->
    controller -> evaluation), ``meta``; every evaluation as :func:`_check_evaluation`."""
    _table(path, "the file", doc, "a JSON object (meta, fronts, tuned)")
    _known(path, "", doc, ("meta", "fronts", "tuned"), ("fronts", "tuned"))
    if "meta" in doc:
        _table(path, "meta", doc["meta"])
    for part in ("fronts", "tuned"):
        for s, per in _table(path, part, doc[part]).items():
            for c, x in _table(path, f"{part}.{s}", per).items():
                key = f"{part}.{s}.{c}"
                if part == "tuned":
                    _check_evaluation(path, key, x)
                    continue
                _table(path, key, x)
                _known(path, key, x, _FRONT_KEYS, ("evaluations",))
                for k in ("controller", "scenario"):
                    if k in x and not isinstance(x[k], str):
                        raise _fault(path, f"{key}.{k}", f"must be a name, got {_json_kind(x[k])}")
                if "meta" in x:
                    _table(path, f"{key}.meta", x["meta"])
                evaluations = x["evaluations"]
                if not isinstance(evaluations, list):
                    raise _fault(path, f"{key}.evaluations",
                                 f"must be a list, got {_json_kind(evaluations)}")  # fmt: skip
                for k, e in enumerate(evaluations):
                    _check_evaluation(path, f"{key}.evaluations[{k}]", e)


class FrontSet:
    """``scenario -> controller -> Front`` plus the tuned point of each controller."""

    def __init__(
        self,
        fronts: Mapping[str, Mapping[str, Front]],
        tuned: Mapping[str, Mapping[str, Evaluation]],
        meta: Mapping | None = None,
    ):
        self.fronts = {s: dict(per) for s, per in fronts.items()}
        self.tuned = {s: dict(per) for s, per in tuned.items()}
        self.meta = dict(meta or {})

    @property
    def scenarios(self) -> list[str]:
        return list(self.fronts)

    def front(self, scenario: str, controller: str, error: str = "steady_error") -> np.ndarray:
        try:
            return self.fronts[scenario][controller].front(error)
        except KeyError as exc:
            raise ScenarioError(
                f"the fronts file has no front of {controller!r} on {scenario!r}; run "
                "scripts/fronts.py with that controller"
            ) from exc

    def to_dict(self) -> dict:
        return {
            "meta": self.meta,
            "fronts": {
                s: {c: f.to_dict() for c, f in per.items()} for s, per in self.fronts.items()
            },
            "tuned": {s: {c: e.to_dict() for c, e in per.items()} for s, per in self.tuned.items()},
        }

    def check_covers(self, scenarios: Sequence[str], path,
                     controllers: Sequence[str] = JUDGED_CONTROLLERS) -> None:  # fmt: skip
        """Refuse a set that lacks a front (of at least one completed run) or a tuned point
        of one of ``controllers`` on one of ``scenarios``, naming ``path`` and the key: the
        claims are judged on those, and would fail only after every job had run. And one
        whose search cannot be told (:meth:`check_search`)."""
        self.check_search(scenarios, path, controllers)
        for s in scenarios:
            for c in controllers:
                front = self.fronts.get(s, {}).get(c)
                if front is None:
                    raise _fault(path, f"fronts.{s}.{c}", "missing: the claims are judged on "
                                 f"the fronts of {', '.join(controllers)} in every paper "
                                 f"scenario ({', '.join(scenarios)}); make them with the "
                                 "fronts command")  # fmt: skip
                if not any(e.completed for e in front.evaluations):
                    raise _fault(path, f"fronts.{s}.{c}.evaluations", "no completed run: "
                                 "the front is empty; make it with the fronts command")  # fmt: skip
                if c not in self.tuned.get(s, {}):
                    raise _fault(path, f"tuned.{s}.{c}", "missing: the claims are judged at "
                                 "the tuned point of every controller they compare")  # fmt: skip

    def check_search(self, scenarios: Sequence[str], path,
                     controllers: Sequence[str] = JUDGED_CONTROLLERS) -> None:  # fmt: skip
        """Refuse a set whose search the claims cannot be judged fair on, naming ``path`` and
        the key: "at matched chattering" compares fronts searched alike, so ``meta`` (what the
        fronts command writes) must say the scenario searched (``tuned_on``, one of
        ``scenarios``), the controllers searched (``controllers``: every one of
        ``controllers`` and every one with a front in the set) and the budget (``budget``,
        runs per controller), and each judged front on ``tuned_on`` must be of that budget."""
        meta = self.meta
        hint = "the fronts command writes it"
        if not meta:
            raise _fault(path, "meta", "missing: the claims are judged on fronts searched alike, "
                         f"which meta says (tuned_on, controllers, budget; {hint})")  # fmt: skip
        for key in ("tuned_on", "controllers", "budget"):
            if key not in meta:
                raise _fault(path, f"meta.{key}", f"missing: the claims are judged on fronts "
                             f"searched alike, which meta says ({hint})")  # fmt: skip
        if meta["tuned_on"] not in scenarios:
            raise _fault(path, "meta.tuned_on", f"must be one of {', '.join(scenarios)} (the "
                         f"scenario the fronts were searched on), got "
                         f"{_json_kind(meta['tuned_on'])}")  # fmt: skip
        listed = meta["controllers"]
        if not (isinstance(listed, list) and listed and all(isinstance(c, str) for c in listed)
                and len(set(listed)) == len(listed)):  # fmt: skip
            raise _fault(path, "meta.controllers", "must be a list of distinct controller "
                         f"names, got {json.dumps(listed)[:80]}")  # fmt: skip
        budget = meta["budget"]
        if not (isinstance(budget, int) and not isinstance(budget, bool) and budget > 0):
            raise _fault(path, "meta.budget", "must be a whole number of runs above 0, got "
                         f"{_json_kind(budget)}")  # fmt: skip
        unlisted = [c for c in controllers if c not in listed]
        if unlisted:
            raise _fault(path, "meta.controllers", f"does not list {', '.join(unlisted)}, "
                         "whose fronts the claims are judged on: fronts of another search "
                         "cannot be compared with these")  # fmt: skip
        for s, per in self.fronts.items():
            for c in per:
                if c not in listed:
                    raise _fault(path, f"fronts.{s}.{c}", f"{c!r} is not in meta.controllers "
                                 f"({', '.join(listed)}): not of this search")  # fmt: skip
        for c in controllers:
            front = self.fronts.get(meta["tuned_on"], {}).get(c)
            own = front.meta.get("budget", budget) if front is not None else budget
            if own != budget:
                raise _fault(path, f"fronts.{meta['tuned_on']}.{c}.meta.budget",
                             f"{_json_kind(own)}, not meta.budget {budget}: the claims compare "
                             "fronts of the same budget")  # fmt: skip

    @classmethod
    def from_dict(cls, d: dict) -> FrontSet:
        fronts = {
            s: {c: Front.from_dict(f) for c, f in per.items()} for s, per in d["fronts"].items()
        }
        tuned = {
            s: {c: Evaluation.from_dict(e) for c, e in per.items()} for s, per in d["tuned"].items()
        }
        return cls(fronts, tuned, d.get("meta", {}))

    def save(self, path: Path) -> Path:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(path.suffix + ".tmp")
        tmp.write_text(json_text(self.to_dict(), indent=1))  # strict: a NaN value is null
        os.replace(tmp, path)
        return path

    @classmethod
    def load(cls, path: Path = FRONTS_FILE) -> FrontSet:
        try:
            doc = json.loads(Path(path).read_text())
        except FileNotFoundError as exc:
            raise ScenarioError(
                f"fronts file not found: {path} (make it: scripts/fronts.py)"
            ) from exc
        except RecursionError:  # json's parser recurses once a level
            raise ScenarioError(f"{path}: not a fronts file: its JSON nests too deep") from None
        except ValueError as exc:  # not JSON, not UTF-8
            raise ScenarioError(f"{path}: not a fronts file: {exc}") from exc
        check_fronts_doc(doc, path)  # every key named where it is wrong
        return cls.from_dict(doc)


def figure(
    fs: FrontSet, scenario: str, path: Path, controllers: Sequence[str] | None = None
) -> Path:
    """Steady error and rms error against current TV, every controller's front overlaid; the
    single-score tuned point of each marked with a star."""
    names = [c for c in (controllers or LABELS) if c in fs.fronts[scenario]]
    fig, axes = plt.subplots(1, 2, figsize=(12, 5))
    for ax, error, label in zip(axes, ("steady_error", "rms_error"), ("steady error", "rms error"),
                                strict=True):  # fmt: skip
        col = 0 if error == "steady_error" else 1
        for c in names:
            pts = fs.front(scenario, c, error)
            if len(pts):
                ax.step(pts[:, 1], pts[:, 0], where="post", color=COLORS.get(c), lw=1.3,
                        label=LABELS.get(c, c), marker=".", ms=4)  # fmt: skip
            t = fs.tuned.get(scenario, {}).get(c)
            if t is not None and t.completed:
                ax.plot(t.values[2], t.values[col], marker="*", ms=13, color=COLORS.get(c),
                        mec="k", mew=0.6, ls="none")  # fmt: skip
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("current total variation [A/s] (chattering)")
        ax.set_ylabel(f"{label} [deg]")
        ax.grid(alpha=0.3, which="both")
    axes[0].legend(fontsize=8, loc="upper right")
    tuned_on = fs.meta.get("tuned_on", "")
    role = (
        "tuning scenario" if scenario == tuned_on else f"held out (fronts searched on {tuned_on})"
    )
    fig.suptitle(
        f"{scenario}: fronts of accuracy against chattering ({role}); stars: single-score gains"
    )
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def table(fs: FrontSet, controllers: Sequence[str] | None = None) -> str:
    """Markdown: per scenario, the best steady error each controller reaches at matched TV."""
    lines = ["# Fronts: accuracy against chattering", ""]
    meta = fs.meta
    if meta:
        lines += [f"Search: {meta.get('method', '')}; budget {meta.get('budget')} runs per "
                  f"controller on `{meta.get('tuned_on')}` ({meta.get('duration_s')} s), seed "
                  f"{meta.get('seed')}; held-out: the front points run on the other scenarios "
                  f"(full duration). Command: `{meta.get('command', '')}`.", ""]  # fmt: skip
    for s in fs.scenarios:
        names = [c for c in (controllers or LABELS) if c in fs.fronts[s]]
        lines += [f"## {s}", "", "Best steady error [deg] with a current TV of at most ... A/s "
                  "(- : no point of the front is that smooth); the tuned point: steady error, TV.",
                  ""]  # fmt: skip
        head = " | ".join(f"<= {lv:g}" for lv in TV_LEVELS)
        lines += [f"| controller | front points | {head} | tuned point |",
                  "|---" * (len(TV_LEVELS) + 3) + "|"]  # fmt: skip
        for c in names:
            pts = fs.front(s, c)
            cells = []
            for lv in TV_LEVELS:
                b = best_at(pts, lv)
                cells.append("-" if b != b else f"{b:.3g}")
            t = fs.tuned.get(s, {}).get(c)
            tp = f"{t.values[0]:.3g}, {t.values[2]:.3g}" if t is not None and t.completed else "-"
            lines.append(f"| {c} | {len(pts)} | " + " | ".join(cells) + f" | {tp} |")
        lines.append("")
    return "\n".join(lines)
