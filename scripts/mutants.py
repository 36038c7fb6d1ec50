"""Mutation testing of cobot_uk with cosmic-ray, per module, on a copy of a commit.

``make mutants`` (or ``nice -n 10 .venv/bin/python scripts/mutants.py``) exports a commit
(default ``HEAD``) with ``git archive`` into a scratch folder (default ``/tmp/mutwork``), so the
checkout itself is never mutated, and runs one cosmic-ray session per module there: every mutant
is written into the copy's source file, the module's own test selection (``TARGETS``) runs with
``NUMBA_DISABLE_JIT=1`` (the numba kernels run as plain Python, so they are mutated like any
other code and nothing is compiled per mutant), and the file is restored. One worker: the
mutants of a module run one after the other. At the end it prints killed / total per module and
writes ``summary.json`` and ``survivors.txt`` (file:line, operator, diff) into the scratch folder.

Operators: cosmic-ray's core set, less the binary-operator replacements *to* the integer and bit
operators (``//``, ``%``, ``<<``, ``>>``, ``|``, ``&``, ``^``: on floats and arrays they raise at
once, so they only cost time) and the comparisons *to* ``is`` / ``is not``. Two kinds of mutant
are skipped as the identity by construction: any mutation of a ``@numba.njit(...)`` line (with
``NUMBA_DISABLE_JIT=1`` the decorator and its options are ignored) and any mutation inside a type
annotation (the modules use ``from __future__ import annotations``, so annotations are never
evaluated).

``--module PATH`` (repeatable) picks modules; ``--rerun-survivors`` re-runs only the survivors of
an earlier run in the same scratch folder against a fresh export (after tests were added: a
killed mutant stays killed when tests are only added, since each module's selection only grows).
"""

from __future__ import annotations

import argparse
import ast
import json
import os
import shlex
import shutil
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# Each module's mutants run only the tests that exercise that module.
TARGETS: dict[str, list[str]] = {
    "cobot_uk/actuators/friction.py": [
        "tests/test_friction.py",
        "tests/test_plant_effects.py",
    ],
    "cobot_uk/actuators/pmsm.py": [
        "tests/test_pmsm.py",
        "tests/test_actuator_loop.py",
        "tests/test_joint_module.py",
    ],
    "cobot_uk/actuators/foc.py": ["tests/test_actuator_loop.py", "tests/test_joint_module.py"],
    "cobot_uk/actuators/joint_module.py": [
        "tests/test_actuator_loop.py",
        "tests/test_joint_module.py",
        "tests/test_plant_effects.py",
    ],
    "cobot_uk/actuators/params.py": [
        "tests/test_params.py",
        "tests/test_params_defaults.py",
        "tests/test_joint_module.py",
        "tests/test_plant_effects.py",
    ],
    "cobot_uk/simulation/disturbance.py": ["tests/test_plant_effects.py"],
    "cobot_uk/simulation/plant.py": ["tests/test_plant_effects.py", "tests/test_runner.py"],
    "cobot_uk/simulation/result.py": [
        "tests/test_result.py",
        "tests/test_runner.py",
        "tests/test_metrics.py",
    ],
    "cobot_uk/simulation/runner.py": [
        "tests/test_runner_terms.py",
        "tests/test_runner.py",
        "tests/test_plant_effects.py",
    ],
    "cobot_uk/sensors/encoder.py": ["tests/test_sensors.py"],
    "cobot_uk/analysis/metrics.py": ["tests/test_metrics.py"],
    "cobot_uk/controllers/udwadia_kalaba.py": [
        "tests/test_uk_terms.py",
        "tests/test_udwadia_kalaba.py",
    ],
    "cobot_uk/controllers/base.py": ["tests/test_controller_terms.py", "tests/test_controllers.py"],
    "cobot_uk/controllers/pid.py": ["tests/test_controller_terms.py"],
    "cobot_uk/controllers/sliding_mode.py": ["tests/test_controller_terms.py"],
    "cobot_uk/controllers/adaptive_sliding_mode.py": ["tests/test_controller_terms.py"],
    "cobot_uk/controllers/computed_torque.py": ["tests/test_controller_terms.py"],
    # the closed loop's compiled path and the compiled forms it calls (each checked against
    # the Python method it reproduces)
    "cobot_uk/simulation/compiled.py": ["tests/test_compiled_loop.py"],
    "cobot_uk/controllers/compiled.py": ["tests/test_compiled_loop.py"],
    "cobot_uk/controllers/damping.py": ["tests/test_compiled_loop.py", "tests/test_uk_terms.py"],
}
# every module with a compiled form is also held to its Python twin by the compiled loop's tests
for _module in ("actuators/friction.py", "actuators/joint_module.py", "simulation/plant.py",
                "sensors/encoder.py", "controllers/udwadia_kalaba.py", "controllers/pid.py",
                "controllers/sliding_mode.py", "controllers/adaptive_sliding_mode.py",
                "controllers/computed_torque.py"):  # fmt: skip
    TARGETS["cobot_uk/" + _module].append("tests/test_compiled_loop.py")
# The other modules of the scope: __init__ files only re-export names.
SKIPPED_FILES = ["__init__.py"]

EXCLUDED_OPERATORS = [
    r"core/ReplaceBinaryOperator_.*_(FloorDiv|Mod|RShift|LShift|BitOr|BitAnd|BitXor)$",
    r"core/ReplaceComparisonOperator_.*_(Is|IsNot)$",
]


def sh(cmd: list[str], **kw) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, check=True, **kw)


def export(rev: str, work: Path) -> str:
    """A clean copy of ``rev`` in ``work`` (removed first); returns the commit hash."""
    commit = sh(["git", "rev-parse", rev], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    if work.exists():
        keep = work / ".mutants"
        for child in work.iterdir():
            if child != keep:
                shutil.rmtree(child) if child.is_dir() else child.unlink()
    work.mkdir(parents=True, exist_ok=True)
    archive = subprocess.Popen(["git", "archive", commit], cwd=ROOT, stdout=subprocess.PIPE)
    sh(["tar", "-x", "-C", str(work)], stdin=archive.stdout)
    archive.wait()
    return commit


def test_command(tests: list[str]) -> str:
    # pyproject's addopts deselect the slow tests
    cmd = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *tests]
    return shlex.join(cmd)


def environment(work: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["NUMBA_DISABLE_JIT"] = "1"
    env["PYTHONPATH"] = str(work)
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    return env


def check_copy(work: Path, env: dict[str, str]) -> None:
    """The tests must import the copy, never the checkout."""
    out = subprocess.run(
        [sys.executable, "-c", "import cobot_uk; print(cobot_uk.__file__)"],
        cwd=work, env=env, capture_output=True, text=True, check=True,
    ).stdout.strip()  # fmt: skip
    if not Path(out).resolve().is_relative_to(work.resolve()):
        raise SystemExit(f"cobot_uk resolves to {out}, not to the copy in {work}")


def write_config(path: Path, module: str, tests: list[str], timeout: float) -> None:
    excluded = ", ".join(json.dumps(x) for x in EXCLUDED_OPERATORS)
    path.write_text(
        "[cosmic-ray]\n"
        f"module-path = {json.dumps(module)}\n"
        f"timeout = {timeout}\n"
        "excluded-modules = []\n"
        f"test-command = {json.dumps(test_command(tests))}\n"
        "[cosmic-ray.distributor]\n"
        'name = "local"\n'
        "[cosmic-ray.filters.operators-filter]\n"
        f"exclude-operators = [{excluded}]\n"
    )


def annotation_spans(source: str) -> list[tuple[tuple[int, int], tuple[int, int]]]:
    """(start, end) positions of every type annotation (never evaluated: the modules use
    ``from __future__ import annotations``)."""
    spans = []
    for node in ast.walk(ast.parse(source)):
        found = []
        if isinstance(node, ast.arg | ast.AnnAssign) and node.annotation is not None:
            found.append(node.annotation)
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef) and node.returns is not None:
            found.append(node.returns)
        spans += [((a.lineno, a.col_offset), (a.end_lineno, a.end_col_offset)) for a in found]
    return spans


def skip_by_construction(session: Path, work: Path) -> dict[str, int]:
    """Mark as skipped the mutants that are the identity by construction: any mutation of a
    ``@numba.njit(...)`` decorator line (``NUMBA_DISABLE_JIT=1`` ignores the decorator and its
    options) and any mutation inside a type annotation (never evaluated)."""
    from cosmic_ray.work_db import use_db
    from cosmic_ray.work_item import WorkerOutcome, WorkResult

    counts = {"numba.njit decorator": 0, "type annotation": 0}
    sources: dict[str, tuple[list[str], list]] = {}
    with use_db(str(session)) as db:
        for item in list(db.pending_work_items):
            m = item.mutations[0]
            if str(m.module_path) not in sources:
                text = (work / m.module_path).read_text()
                sources[str(m.module_path)] = (text.splitlines(), annotation_spans(text))
            lines, spans = sources[str(m.module_path)]
            pos = tuple(m.start_pos)
            reason = None
            if lines[pos[0] - 1].lstrip().startswith("@numba.njit"):
                reason = "numba.njit decorator"
            elif any(a <= pos < b for a, b in spans):
                reason = "type annotation"
            if reason:
                db.set_result(
                    item.job_id, WorkResult(output=reason, worker_outcome=WorkerOutcome.SKIPPED)
                )
                counts[reason] += 1
    return counts


def results(session: Path) -> list[dict]:
    con = sqlite3.connect(str(session))
    rows = con.execute(
        "SELECT m.job_id, m.module_path, m.operator_name, m.occurrence, m.start_pos_row, "
        "m.start_pos_col, r.worker_outcome, r.test_outcome, r.diff, r.output "
        "FROM mutation_specs m LEFT JOIN work_results r ON m.job_id = r.job_id"
    ).fetchall()
    con.close()
    keys = ["job_id", "module", "operator", "occurrence", "line", "col", "worker", "test",
            "diff", "output"]  # fmt: skip
    out = [dict(zip(keys, r, strict=True)) for r in rows]
    for r in out:  # enums are stored by name
        for k in ("worker", "test"):
            r[k] = r[k].lower().replace("_", "-") if r[k] else r[k]
    return out


def score(rows: list[dict]) -> dict:
    run = [r for r in rows if r["worker"] not in ("skipped", None)]
    killed = sum(r["test"] != "survived" for r in run if r["worker"] == "normal")
    errors = sum(r["worker"] != "normal" for r in run)
    survived = [r for r in run if r["worker"] == "normal" and r["test"] == "survived"]
    total = len(run)
    return {
        "total": total,
        "killed": killed + errors,
        "survived": len(survived),
        "skipped": sum(r["worker"] == "skipped" for r in rows),
        "pending": sum(r["worker"] is None for r in rows),
        "score_pct": round(100.0 * (killed + errors) / total, 1) if total else None,
    }


def run_module(module: str, tests: list[str], work: Path, env: dict, rerun: bool) -> dict:
    state = work / ".mutants"
    state.mkdir(exist_ok=True)
    tag = module.replace("/", "_").removesuffix(".py")
    config, session = state / f"{tag}.toml", state / f"{tag}.sqlite"
    missing = [t for t in tests if not (work / t).exists()]
    if missing:
        print(f"   WARNING: test files not in this commit, left out: {missing}", flush=True)
        tests = [t for t in tests if t not in missing]
    t0 = time.monotonic()
    base = subprocess.run(shlex.split(test_command(tests)), cwd=work, env=env, capture_output=True)
    baseline = time.monotonic() - t0
    if base.returncode != 0:
        sys.stdout.write(base.stdout.decode()[-3000:])
        raise SystemExit(f"{module}: the unmutated tests fail; fix them first")
    write_config(config, module, tests, timeout=round(max(20.0, 5.0 * baseline), 1))
    cr = [str(Path(sys.executable).parent / x) for x in ("cosmic-ray", "cr-filter-operators")]
    if rerun and session.exists():
        con = sqlite3.connect(str(session))
        con.execute(
            "DELETE FROM work_results WHERE lower(worker_outcome) = 'normal' "
            "AND lower(test_outcome) = 'survived'"
        )
        con.commit()
        con.close()
    else:
        session.unlink(missing_ok=True)
        sh([cr[0], "init", str(config), str(session)], cwd=work, env=env)
        sh([cr[1], str(session), str(config)], cwd=work, env=env, capture_output=True)
        skipped = skip_by_construction(session, work)
        print(f"   skipped by construction: {skipped}", flush=True)
    sh([cr[0], "exec", str(config), str(session)], cwd=work, env=env)
    rows = results(session)
    s = score(rows)
    s.update(module=module, tests=tests, baseline_s=round(baseline, 2))
    s["survivors"] = [
        {k: r[k] for k in ("module", "line", "col", "operator", "occurrence", "diff")}
        for r in rows
        if r["worker"] == "normal" and r["test"] == "survived"
    ]
    return s


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rev", default="HEAD", help="commit to test (default HEAD)")
    ap.add_argument("--work", default="/tmp/mutwork", type=Path, help="scratch folder")
    ap.add_argument("--module", action="append", help="a module of TARGETS (repeatable)")
    ap.add_argument("--rerun-survivors", action="store_true")
    args = ap.parse_args(argv)
    modules = args.module or list(TARGETS)
    unknown = [m for m in modules if m not in TARGETS]
    if unknown:
        raise SystemExit(f"no test selection for {unknown}; known: {list(TARGETS)}")
    work = args.work.resolve()
    commit = export(args.rev, work)
    env = environment(work)
    check_copy(work, env)
    summary_path = work / ".mutants" / "summary.json"
    summary = json.loads(summary_path.read_text()) if summary_path.exists() else {}
    for module in modules:
        print(f"== {module} ({commit[:10]})", flush=True)
        previous = summary.get(module)
        s = run_module(module, TARGETS[module], work, env, args.rerun_survivors)
        s["commit"] = commit  # the commit of this run (of the re-run, with --rerun-survivors)
        s["full_run_commit"] = (
            previous.get("full_run_commit", previous["commit"])
            if args.rerun_survivors and previous
            else commit
        )
        summary[module] = s
        summary_path.write_text(json.dumps(summary, indent=1))
        print(f"   killed {s['killed']} / {s['total']} = {s['score_pct']} %", flush=True)
    lines = []
    print(f"\n{'module':45s} {'killed':>7s} {'total':>6s} {'score':>7s}  full run / this run")
    for module in TARGETS:
        if module in summary:
            s = summary[module]
            print(f"{module:45s} {s['killed']:7d} {s['total']:6d} {s['score_pct']:6.1f}%  "
                  f"{s.get('full_run_commit', s['commit'])[:10]} / {s['commit'][:10]}")  # fmt: skip
            for r in s["survivors"]:
                lines.append(f"{r['module']}:{r['line']} {r['operator']} #{r['occurrence']}")
                lines.append(r["diff"] or "")
    (work / ".mutants" / "survivors.txt").write_text("\n".join(lines) + "\n")
    print(f"\nsurvivors: {work / '.mutants' / 'survivors.txt'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
