"""``campaign.py``: a robustness campaign, every controller on N sampled uncertain plants.

    python scripts/campaign.py --robot panda --task sine --samples 200 --out runs/campaign
    python scripts/campaign.py --campaign scenarios/campaigns/panda_sine.toml --out DIR

The plants' distributions are data (a campaign file, or the defaults: payload 0 to the arm's
rating, links +-20 %, friction +-50 %, motor R, L, k_t +-10 %, a sine disturbance of drawn
amplitude and frequency, the encoders' offsets from each plant's seed). Runs are appended to
``DIR/runs.jsonl`` as they finish: running the same command again resumes, redoing nothing
that finished (a run is keyed by its plant, its controller's effective gains, the duration, the
code's version and the sources of the user's modules it imports). A folder only grows: more
``--samples`` or another ``--controller`` extend it, keeping every finished run; fewer than it
holds are reported in full (and said so), and only the runs asked for are run; another robot,
task, seed, duration, bound or distribution is another campaign (refused, naming what differs,
unless ``--overwrite``).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import re
import shutil
import sys
import time
from dataclasses import replace
from pathlib import Path

from cobot_uk.analysis.metrics import json_text
from cobot_uk.cli.common import InterruptSaid, description, guarded, name_list, positive_int
from cobot_uk.errors import ScenarioError
from cobot_uk.outputs import FolderLock, check_target, resolved, write_text_atomic

BACKENDS = ("process", "ray", "serial")
CAMPAIGN_EXIT_HELP = (
    "exit status: 0 done (a plant-run that diverges, leaves the error bound or whose "
    "controller raises is a result, counted and listed in summary.json), 1 the campaign "
    "failed (a full disk: where its finished runs are is said), 2 bad input (one error naming "
    "the field), 130 interrupted (the finished runs are kept; run the same command to resume)"
)


def build_parser() -> argparse.ArgumentParser:
    from cobot_uk.experiments.campaign import default_workers

    p = argparse.ArgumentParser(description=description(__doc__),
                                epilog=CAMPAIGN_EXIT_HELP)  # fmt: skip
    p.add_argument("--campaign", type=Path, help="campaign TOML file ([campaign], "
                   "[distributions]); the flags below override it")  # fmt: skip
    p.add_argument("--robot")
    p.add_argument("--task")
    p.add_argument("--controller", "--controllers", dest="controllers", metavar="NAMES",
                   help="comma-separated names or import paths package.module:Class (default: "
                   "uk-arc,uk-arc-bl,pid,smc,asmc,ctc); --controllers is the same flag; "
                   "naming more than a campaign folder holds extends it")  # fmt: skip
    p.add_argument("--samples", type=positive_int("--samples"), help="plants (default 20)")
    p.add_argument("--seed", type=positive_int("--seed", minimum=0), help="campaign seed")
    p.add_argument("--duration", type=float, help="seconds per run (default: the scenario's)")
    p.add_argument(
        "--error-bound",
        type=float,
        help="max error beyond which a run counts as failed (deg or mm; default 5)",
    )
    p.add_argument("--out", type=Path, required=True, help="campaign folder (resumed if it "
                   "holds this campaign)")  # fmt: skip
    p.add_argument("--overwrite", action="store_true",
                   help="start afresh in a folder that holds another campaign")  # fmt: skip
    p.add_argument(
        "--backend",
        choices=BACKENDS,
        default="process",
        help="local processes on all cores (default), Ray, or one process",
    )
    p.add_argument("--address", help="with --backend ray: an existing cluster's address")
    p.add_argument("--workers", type=positive_int("--workers"), default=default_workers())
    p.add_argument("--no-plots", action="store_true")
    p.add_argument("--throughput", action="store_true",
                   help="at the end, time 4 plants afresh with 1 and 2 workers and print the "
                   "plant-runs per minute of each")  # fmt: skip
    return p


def resolve_spec(a: argparse.Namespace):
    from cobot_uk.campaigns import CampaignSpec, load_campaign

    spec = load_campaign(a.campaign) if a.campaign is not None else CampaignSpec()
    changes = {}
    for flag, key in (("robot", "robot"), ("task", "task"), ("samples", "samples"),
                      ("seed", "seed"), ("duration", "duration_s"),
                      ("error_bound", "error_bound")):  # fmt: skip
        if getattr(a, flag) is not None:
            changes[key] = getattr(a, flag)
    if a.controllers is not None:
        changes["controllers"] = name_list("--controller", a.controllers, "controller name")
    try:
        spec = replace(spec, **changes)
    except Exception as exc:  # the spec's own checks, named by their field
        raise ScenarioError(f"campaign: {exc}") from exc
    if a.address and a.backend != "ray":
        raise ScenarioError("--address goes with --backend ray")
    return spec


# the campaign's keys that a flag sets (the flag overrides the campaign file's key)
FLAGS = {"robot": "--robot", "task": "--task", "controllers": "--controller",
         "samples": "--samples", "seed": "--seed", "duration_s": "--duration",
         "error_bound": "--error-bound"}  # fmt: skip
_KEY = re.compile(r"\b(campaign|distributions)\.([A-Za-z_]+)")


def flags_given(a: argparse.Namespace) -> set[str]:
    """The campaign's keys set by a flag of this call (see :data:`FLAGS`)."""
    dest = {"duration_s": "duration", "error_bound": "error_bound"}
    return {key for key in FLAGS if getattr(a, dest.get(key, key)) is not None}


@contextlib.contextmanager
def named_origin(campaign: Path | None, flags: set[str]):
    """A refusal raised in this block (bad input: exit 2) that concerns a key of the
    campaign (``campaign.samples``, ``distributions.payload_kg``, an unknown robot, task or
    controller) says where that key was given: the flag that set it, else the campaign
    file (``campaign``, None where the campaign is the flags' and the defaults')."""
    from cobot_uk.errors import InvalidParameterError, UnknownNameError

    try:
        yield
    except (ScenarioError, InvalidParameterError, UnknownNameError) as exc:
        text = str(exc)
        if campaign is not None and text.startswith(f"{campaign}:"):
            raise  # it names the file already
        kind = getattr(exc, "kind", None)
        named = {"robot": "robot", "task": "task", "controller": "controllers"}.get(kind)
        found = _KEY.search(text)
        key = named or (found and f"{found[1]}.{found[2]}")
        if not key:
            raise
        if named:  # the message names the value, not the key
            text = f"campaign.{key}: {text}"
            key = f"campaign.{key}"
        table, field = key.split(".")
        if table == "campaign" and field in flags:
            where = FLAGS[field]
        elif campaign is not None:
            where = str(campaign)
        elif named:
            where = "campaign"  # the defaults' robot, task or controllers (never unknown)
        else:
            raise
        raise ScenarioError(f"{where}: {text}") from exc


def prepare_folder(out: Path, spec, overwrite: bool):
    """``out`` ready for ``spec``: ``("new", spec, [])``, or ``("resume", grown, notes)`` where
    it holds the same campaign (``grown``: ``spec`` grown to the plants and controllers the
    folder holds, :func:`~cobot_uk.campaigns.spec.grown`); another campaign there is refused,
    naming what differs, unless ``overwrite``."""
    from cobot_uk.campaigns.spec import differences, grown

    meta = out / "campaign.json"
    check_target(out, overwrite=True)  # not a file, not the current folder, writable
    if out.is_dir() and any(out.iterdir()):
        if not meta.is_file():  # never removed, --overwrite or not: it is not a campaign's
            raise ScenarioError(f"--out {out}: the folder is not empty and holds no campaign; "
                                "choose another folder")  # fmt: skip
        try:
            old = json.loads(meta.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            old = None
            if not overwrite:
                raise ScenarioError(f"--out {out}: its campaign.json cannot be read ({exc}); "
                                    "add --overwrite to start afresh") from exc  # fmt: skip
        diff = differences(old, spec) if isinstance(old, dict) else ["campaign.json"]
        if not diff:
            spec, notes = grown(old, spec)
            return "resume", spec, notes
        if not overwrite:
            raise ScenarioError(f"--out {out} holds another campaign (it differs in "
                                f"{'; '.join(diff)}); choose another folder or add "
                                "--overwrite to start afresh")  # fmt: skip
        shutil.rmtree(resolved(out))  # a link's folder: the link is kept
    resolved(out).mkdir(parents=True, exist_ok=True)
    return "new", spec, []


def _plan_folder(out: Path, asked, grown):
    """The plan of the folder's campaign (``grown``: ``asked`` grown to all it holds), where a
    controller the folder holds and the call does not name no longer resolves, an error that
    says it is the folder's."""
    from cobot_uk.campaigns.run import plan
    from cobot_uk.errors import CobotUKError

    try:
        return plan(grown)
    except CobotUKError as exc:
        theirs = [c for c in grown.controllers if c not in asked.controllers]
        if not theirs:
            raise
        raise ScenarioError(
            f"--out {out} also holds the runs of {', '.join(theirs)} (reported "
            f"with those asked), and: {exc} Or choose another folder."
        ) from exc


@contextlib.contextmanager
def _runs_kept(out: Path):
    """A write that fails while the campaign runs (a full disk), memory running out and a bug
    of the package's own code (:class:`~cobot_uk.errors.PackageBugError`) are the campaign
    failing (exit 1), with one line that says where its finished runs are and how to go on;
    the lock is released all the same (it is taken outside this block)."""
    from cobot_uk.errors import PackageBugError

    try:
        yield
    except (OSError, MemoryError, PackageBugError) as exc:
        from cobot_uk.campaigns.store import STORE_FILE, RunStore
        from cobot_uk.cli.common import RunFailedError
        from cobot_uk.errors import one_line

        try:
            kept = f"the {len(RunStore(out).records())} finished runs are kept"
        except OSError:
            kept = "the finished runs are kept"
        kept = f"{kept} in {out / STORE_FILE}"
        resume = "run the same command to resume (nothing finished is redone)"
        if isinstance(exc, PackageBugError):
            raise RunFailedError(f"{exc}; {kept}") from exc
        if isinstance(exc, MemoryError):
            raise RunFailedError(f"out of memory ({one_line(exc)}); {kept}: free memory (or "
                                 f"use fewer --workers) and {resume}") from exc  # fmt: skip
        what = f" writing {exc.filename}" if exc.filename else ""
        raise RunFailedError(
            f"--out {out}: {exc.strerror or exc}{what}; {kept}: make room and {resume}"
        ) from exc


@guarded
def main(argv: list[str] | None = None) -> int:
    a = build_parser().parse_args(argv)
    from cobot_uk.campaigns.report import failed, write_report
    from cobot_uk.campaigns.run import campaign_size, plan, run_robustness
    from cobot_uk.campaigns.size import check as check_size
    from cobot_uk.campaigns.spec import spec_doc
    from cobot_uk.campaigns.store import RunStore

    spec = resolve_spec(a)
    with named_origin(a.campaign, flags_given(a)):  # a refusal names the file or flag
        spec, plants, planned = plan(spec)  # every name, distribution and plant checked first
        unit = "mm" if planned and planned[0].plant.scenario.task.task_space else "deg"
        check_target(a.out, overwrite=True)  # before the lock makes the folder's parents
        size = campaign_size(planned, len(plants), a.out, workers=a.workers, engine=a.backend,
                             address=a.address)  # fmt: skip
        check_size(size, a.out)  # the memory and disk it needs fit, before anything is written
    with FolderLock(a.out), _runs_kept(a.out):
        mode, grown_spec, notes = prepare_folder(a.out, spec, a.overwrite)
        # the runs this call asks for, by plant and controller: only those are run
        asked = {(p.plant.index, p.controller) for p in planned}
        shape = (spec.samples, len(spec.controllers))
        if grown_spec != spec:  # more plants or controllers than asked are in the folder:
            spec, plants, planned = _plan_folder(a.out, spec, grown_spec)  # all reported
        for note in notes:
            print(f"note: {note}", file=sys.stderr, flush=True)
        write_text_atomic(a.out / "campaign.json", json_text(spec_doc(spec)))
        stored = RunStore(a.out).done()
        done = sum(p.key in stored for p in planned if (p.plant.index, p.controller) in asked)
        total = len(asked)
        print(
            f"{spec.robot} / {spec.task}: {shape[0]} plants x {shape[1]} controllers = {total} "
            f"runs, {a.backend} backend, {a.workers} workers"
            + (f"; resuming: {done} already done" if mode == "resume" else ""),
            flush=True,
        )
        if size.new:
            print(f"estimated: {size.describe()}", flush=True)
        todo = total - done
        t0 = time.perf_counter()

        judged = spec.judged_on  # the metric a run's failure is judged on, shown as it runs

        def progress(k, n, record, elapsed):
            left = elapsed / k * (n - k)
            value = record["metrics"].get(judged)
            value = float("nan") if value is None else value
            if record.get("raised"):
                flag = f"  (failed: {record['message']})"
            elif not record["completed"]:
                flag = "  (diverged)"
            else:
                flag = "  (failed)" if failed(record, spec.error_bound, judged) else ""
            print(
                f"[{done + k}/{total}] plant {record['plant']:4d} {record['controller']:10s} "
                f"{judged.removesuffix('_error')} {value:8.3g} {unit}{flag}   "
                f"{elapsed:6.0f} s, ~{left:.0f} s left",
                file=sys.stderr,
                flush=True,
            )

        try:
            run = run_robustness(spec, a.out, engine=a.backend, workers=a.workers,
                                 address=a.address, progress=progress, only=asked)  # fmt: skip
        except KeyboardInterrupt:
            from cobot_uk.campaigns.run import CampaignRun

            records = [r for r in RunStore(a.out).records() if r["key"] in
                       {p.key for p in planned}]  # fmt: skip
            partial = CampaignRun(spec, plants, planned, records, 0, 0.0, a.workers)
            if records:
                write_report(partial, a.out, unit, plots=False)
            print(f"\ninterrupted: {len(records)} of {len(planned)} runs are kept in {a.out}/"
                  "runs.jsonl; run the same command to resume", file=sys.stderr)  # fmt: skip
            raise InterruptSaid from None  # one line
        wall = time.perf_counter() - t0
        if run.cut_lines:
            print(f"note: {run.cut_lines} line(s) of runs.jsonl cut short (by a kill or a full "
                  "disk) were dropped and their runs redone", file=sys.stderr)  # fmt: skip
        if run.repeated_lines:
            print(f"note: {run.repeated_lines} line(s) of runs.jsonl repeat a run it already "
                  "holds (two campaigns wrote into the folder at once): each run is counted "
                  "once", file=sys.stderr)  # fmt: skip
        if not run.complete:  # runs of the folder's campaign that this call did not ask for
            finished = len({r["key"] for r in run.records})
            print(f"note: {len(planned) - finished} of the folder's {len(planned)} runs are not "
                  f"finished (this call did not ask for them): the tables cover the {finished} "
                  f"that are; run with --samples {spec.samples} --controller "
                  f"{','.join(spec.controllers)} to finish them", file=sys.stderr)  # fmt: skip
        written = write_report(run, a.out, unit, plots=not a.no_plots)
    print((a.out / "summary.md").read_text())
    if run.ran_now:
        rate = run.ran_now / wall * 60.0
        print(f"{run.ran_now} plant-runs in {wall:.0f} s: {rate:.1f} plant-runs per minute with "
              f"{a.workers} worker(s) ({a.backend})")  # fmt: skip
    else:
        print(f"nothing to run: all {total} runs were done ({todo} left)")
    print(f"wrote {', '.join(p.name for p in written)} into {a.out}/")
    if a.throughput:
        from cobot_uk.campaigns.run import measure_throughput

        rates = measure_throughput(spec, engine="ray" if a.backend == "ray" else "process")
        print("throughput: " + ", ".join(f"{w} worker(s) {r.overall:.1f} plant-runs/min "
                                         f"({r.steady:.1f} once started)"
                                         for w, r in rates.items())
              + f" (ratio {rates[2].overall / rates[1].overall:.2f}, once started "
                f"{rates[2].steady / rates[1].steady:.2f})")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
