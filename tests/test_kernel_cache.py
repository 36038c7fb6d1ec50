"""The compiled kernels' cache: reused by a fresh process, emptied when the source changes."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import textwrap
import time

import numba
import numpy as np
import pytest

from cobot_uk import kernel_cache

RUN = textwrap.dedent("""
    import json
    from cobot_uk.scenario import build_simulation
    from cobot_uk.scenario.defaults import default_scenario
    from cobot_uk.simulation import compiled
    from cobot_uk.controllers import udwadia_kalaba
    sim = build_simulation(default_scenario("panda", "sine"), "uk-arc")
    sim.run(0.05)
    kernels = (compiled._sense, compiled._actuate, udwadia_kalaba._uk_joint_law)
    print(json.dumps({"path": sim.last_path,
                      "misses": sum(sum(k.stats.cache_misses.values()) for k in kernels),
                      "hits": sum(sum(k.stats.cache_hits.values()) for k in kernels)}))
""")


def _fresh_process() -> dict:
    out = subprocess.run([sys.executable, "-c", RUN], capture_output=True, text=True, check=True)
    found = json.loads(out.stdout.strip().splitlines()[-1])
    found["noted"] = NOTE_LINE.findall(out.stderr)
    return found


def test_a_second_fresh_process_compiles_nothing():
    first = _fresh_process()  # compiles where the cache is cold, and says so then only
    assert len(first["noted"]) <= 1 and (first["noted"] or not first["misses"])
    second = _fresh_process()
    assert second["path"] == "compiled"
    assert second["misses"] == 0 and second["hits"] == 3
    assert second["noted"] == []  # every kernel from the cache: no note


NOTE_LINE = re.compile(r"^compiling the fast kernels \(once: .*\) \.\.\. (\d+\.\d) s$", re.M)


def _kernel(module: str):
    """A fresh kernel (compiled at its first call, not cached) defined in ``module``."""
    namespace = {"__name__": module}
    exec("def add_one(x):\n    return x + 1\n", namespace)
    return numba.njit(namespace["add_one"])


def test_a_kernel_that_compiles_in_a_scope_is_noted_once_with_its_time(capsys):
    with kernel_cache.compile_note() as note:
        t0 = time.perf_counter()
        with kernel_cache.compile_note():  # scopes nest: the outermost ends the line
            assert _kernel("cobot_uk.probe")(1) == 2
        assert capsys.readouterr().err == kernel_cache.NOTE  # said as it starts, flushed
        assert _kernel("cobot_uk.probe")(1.5) == 2.5  # a second kernel: the same line
        assert 0 < note.seconds <= time.perf_counter() - t0  # the time spent compiling
        seconds = note.seconds
    line = kernel_cache.NOTE + capsys.readouterr().err
    assert line.count("\n") == 1 and line.endswith("\n")
    assert NOTE_LINE.fullmatch(line.strip()).group(1) == f"{seconds:.1f}"


def test_nothing_is_noted_for_a_loaded_kernel_another_package_or_outside_a_scope(capsys):
    kernel = _kernel("cobot_uk.probe")
    assert kernel(1) == 2  # compiled outside any scope: no note
    with kernel_cache.compile_note():
        assert kernel(2) == 3  # already compiled (as from the cache): no compilation
        assert _kernel("userpkg.kernels")(1) == 2  # a kernel of one's own is not ours
    assert capsys.readouterr().err == ""


def test_the_line_ends_before_the_first_progress_report(capsys):
    reports = []
    with kernel_cache.compile_note() as note:
        progress = note.before(lambda f: reports.append((f, capsys.readouterr().err)))
        assert _kernel("cobot_uk.probe")(1) == 2
        progress(0.0)
        progress(0.5)
    (f0, err0), (f1, err1) = reports
    assert (f0, f1) == (0.0, 0.5) and NOTE_LINE.fullmatch(err0.strip()) and err1 == ""
    assert capsys.readouterr().err == ""  # nothing more at the scope's end
    assert note.before(None) is None


def test_the_cache_is_emptied_when_the_source_changes(tmp_path):
    pkg = tmp_path / "pkg"
    (pkg / "__pycache__").mkdir(parents=True)
    (pkg / "a.py").write_text("x = 1\n")
    stamp = pkg / "__pycache__" / "kernels.stamp"
    kernel = pkg / "__pycache__" / "a.f-1.py311.nbi"
    kernel.write_text("cached")
    assert kernel_cache.check(pkg, stamp)  # no stamp yet: emptied, stamped
    assert not kernel.exists() and stamp.exists()
    kernel.write_text("cached")
    assert not kernel_cache.check(pkg, stamp) and kernel.exists()  # same source: kept
    (pkg / "a.py").write_text("x = 2\n")  # an edit of any file
    assert kernel_cache.check(pkg, stamp) and not kernel.exists()


def test_a_custom_numba_cache_dir_is_emptied_too(tmp_path, monkeypatch):
    from numba.core.caching import _CacheLocator

    pkg, cache = tmp_path / "pkg", tmp_path / "numba-cache"
    (pkg / "__pycache__").mkdir(parents=True)
    (pkg / "a.py").write_text("x = 1\n")
    folder = cache / _CacheLocator.get_suitable_cache_subpath(str(pkg / "a.py"))
    folder.mkdir(parents=True)
    kernel = folder / "a.f-1.py311.nbi"
    kernel.write_text("cached")
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(cache))
    assert kernel_cache.check(pkg, pkg / "__pycache__" / "kernels.stamp")
    assert not kernel.exists()


def test_compiling_the_kernels_first_leaves_the_run_unchanged():
    from cobot_uk.scenario import build_simulation
    from cobot_uk.scenario.defaults import default_scenario

    scenario = default_scenario("joint_module", "sine")
    warmed, plain = (build_simulation(scenario, "uk-arc") for _ in range(2))
    assert warmed.compile_kernels()
    a, b = warmed.run(0.3), plain.run(0.3)
    assert warmed.last_path == plain.last_path == "compiled"
    for name, column in a.columns().items():
        assert np.array_equal(column, b.columns()[name]), name
    python = build_simulation(scenario, "uk-arc")
    python.compiled = False
    assert not python.compile_kernels()  # the Python path compiles in its own first step


@pytest.mark.slow
def test_the_main_jobs_first_run_says_it_compiles_in_one_line_and_the_second_not(tmp_path):
    """A cold cache (a NUMBA_CACHE_DIR of its own): one line before the first run starts,
    with the time; the same command again loads every kernel and says nothing."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"), MPLBACKEND="Agg")
    cmd = [sys.executable, "-m", "cobot_uk", "run", "--robot", "joint_module", "--controller",
           "uk-arc,pid", "--duration", "0.2", "--no-plots", "--no-animation"]  # fmt: skip
    errs = []
    for k in range(2):
        proc = subprocess.run([*cmd, "--out", str(tmp_path / f"out{k}")], env=env, cwd=tmp_path,
                              capture_output=True, text=True, timeout=900)  # fmt: skip
        assert proc.returncode == 0, proc.stderr[-3000:]
        errs.append(proc.stderr)
    lines = errs[0].splitlines()
    (noted,) = [i for i, line in enumerate(lines) if NOTE_LINE.fullmatch(line)]
    assert noted < lines.index("uk-arc: started")  # said before the runs, not during them
    assert float(NOTE_LINE.fullmatch(lines[noted]).group(1)) > 1.0
    assert not NOTE_LINE.search(errs[1]) and "compiling" not in errs[1]
