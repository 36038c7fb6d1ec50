"""The compiled kernels' cache: reused by a fresh process, emptied when the source changes."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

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
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_a_second_fresh_process_compiles_nothing():
    _fresh_process()  # compiles where the cache is cold
    second = _fresh_process()
    assert second["path"] == "compiled"
    assert second["misses"] == 0 and second["hits"] == 3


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
