"""An installed cobot_uk (``pip install .``, a wheel) runs from any folder: the package carries
the repository's models/, scenarios/ and fronts as package data, and finds them there."""

from __future__ import annotations

import fnmatch
import importlib.metadata
import json
import os
import shutil
import subprocess
import sys
import textwrap
import tomllib
import zipfile
from pathlib import Path

import pytest

from cobot_uk import data

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())
SETUPTOOLS = PYPROJECT["tool"]["setuptools"]


def _source_dir(package: str) -> Path:
    """The repository folder setuptools builds ``package`` from (``package-dir``)."""
    mapping = SETUPTOOLS.get("package-dir", {})
    parts = package.split(".")
    for i in range(len(parts), 0, -1):
        head = ".".join(parts[:i])
        if head in mapping:
            return ROOT / mapping[head] / Path(*parts[i:])
    return ROOT / Path(*parts)


def _shipped_data() -> dict[str, Path]:
    """``cobot_uk/data/...`` path in the wheel -> the repository file it is, by pyproject's
    package-data globs."""
    out = {}
    for package, globs in SETUPTOOLS.get("package-data", {}).items():
        src = _source_dir(package)
        for path in src.iterdir() if src.is_dir() else []:
            if path.is_file() and any(fnmatch.fnmatch(path.name, g) for g in globs):
                out[f"{package.replace('.', '/')}/{path.name}"] = path
    return out


def _data_files() -> list[Path]:
    """The data the package must carry: every file of models/ and scenarios/, and the fronts."""
    found = [p for top in ("models", "scenarios") for p in (ROOT / top).rglob("*") if p.is_file()]
    return [*sorted(found), ROOT / "docs" / "fronts" / "fronts.json"]


def test_pyproject_lists_every_package_and_ships_every_data_file():
    code = {".".join(p.parent.relative_to(ROOT).parts)
            for p in (ROOT / "cobot_uk").rglob("__init__.py")}  # fmt: skip
    listed = set(SETUPTOOLS["packages"])
    assert code <= listed, f"add to [tool.setuptools] packages: {sorted(code - listed)}"
    for package in listed - code:  # the rest are the data folders, mapped to the repository's
        assert package.startswith("cobot_uk.data."), package
        assert _source_dir(package).is_dir(), package
    shipped = set(_shipped_data().values())
    missing = [str(p.relative_to(ROOT)) for p in _data_files() if p not in shipped]
    assert not missing, f"not shipped in the wheel (package-data): {missing}"


def test_a_clone_reads_its_own_folders():
    assert data.repository_root() == ROOT
    assert data.models_dir() == ROOT / "models"
    assert data.scenarios_dir() == ROOT / "scenarios"
    assert data.fronts_file() == ROOT / "docs" / "fronts" / "fronts.json"


def _lay_out_installed(target: Path) -> Path:
    """``target`` as ``pip install --target`` lays out the wheel (by pyproject's mapping: the
    wheel test below builds the real one): the package, and its data under cobot_uk/data."""
    shutil.copytree(ROOT / "cobot_uk", target / "cobot_uk",
                    ignore=shutil.ignore_patterns("__pycache__"))  # fmt: skip
    for inside, src in _shipped_data().items():
        (target / inside).parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(src, target / inside)
    return target


CHECK = textwrap.dedent("""
    import json, sys
    import cobot_uk
    from cobot_uk import data
    from cobot_uk.actuators.params import load_modules
    from cobot_uk.campaigns.store import code_version
    from cobot_uk.paper.fronts import FRONTS_FILE
    from cobot_uk.scenario.defaults import default_scenario, urdf_scenario
    print(json.dumps({
        "package": cobot_uk.__file__, "root": str(data.repository_root()),
        "scenario": default_scenario("panda", "sine").name,
        "urdf_task": urdf_scenario("circle").task.kind,
        "modules": sorted(load_modules()), "fronts": FRONTS_FILE.is_file(),
        "models": str(data.models_dir()), "version": code_version(),
    }))
""")


def _check_in(folder: Path, target: Path) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["PYTHONPATH"] = str(target)  # the installed copy only, not this checkout
    proc = subprocess.run([sys.executable, "-c", CHECK], cwd=folder, env=env,
                          capture_output=True, text=True, timeout=120)  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_an_installed_copy_finds_its_data_from_any_folder(tmp_path):
    target = _lay_out_installed(tmp_path / "site")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    found = _check_in(elsewhere, target)
    assert found["package"] == str(target / "cobot_uk" / "__init__.py")
    assert found["root"] == "None"  # no clone around it: its own package data
    assert found["scenario"] == "panda_sine" and found["urdf_task"] == "circle"
    assert found["modules"] and found["fronts"]
    assert found["models"] == str(target / "cobot_uk" / "data" / "models")
    # the models' data count in the code version there too: an edit changes it
    (target / "cobot_uk" / "data" / "models" / "arms.toml").open("a").write("\n# edited\n")
    assert _check_in(elsewhere, target)["version"] != found["version"]


def test_an_installed_copy_without_its_data_says_so(tmp_path):
    target = _lay_out_installed(tmp_path / "site")
    shutil.rmtree(target / "cobot_uk" / "data" / "scenarios")
    env = dict(os.environ, PYTHONPATH=str(target))
    code = (
        "from cobot_uk.scenario.defaults import default_scenario; default_scenario('panda', 'sine')"
    )
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=120)  # fmt: skip
    assert proc.returncode != 0
    assert "the shipped scenarios are missing" in proc.stderr and "reinstall" in proc.stderr


def _build_wheel(dist: Path, tmp: Path) -> Path:
    """A wheel of this checkout (built from a copy, so that no build/ lands in the clone)."""
    src = tmp / "src"
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(
        ".git", ".venv", "runs", "build", "dist", "*.egg-info", "__pycache__", ".*_cache",
        "tests"))  # fmt: skip
    cmd = [sys.executable, "-m", "pip", "wheel", "--no-deps", "--quiet", "-w", str(dist), "."]
    try:  # without build isolation where this environment has what pyproject asks for
        ok = int(importlib.metadata.version("setuptools").split(".")[0]) >= 77
        importlib.metadata.version("wheel")
    except importlib.metadata.PackageNotFoundError:
        ok = False
    if ok:
        cmd.insert(4, "--no-build-isolation")
    proc = subprocess.run(cmd, cwd=src, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    (wheel,) = dist.glob("cobot_uk-*.whl")
    return wheel


@pytest.mark.slow
def test_a_built_wheel_runs_the_main_job_from_another_folder(tmp_path):
    wheel = _build_wheel(tmp_path / "dist", tmp_path)
    inside = set(zipfile.ZipFile(wheel).namelist())
    expected = {f"cobot_uk/data/{p.relative_to(ROOT).as_posix()}" for p in _data_files()}
    expected = {e.replace("cobot_uk/data/docs/fronts/", "cobot_uk/data/fronts/") for e in expected}
    assert expected <= inside, sorted(expected - inside)
    assert any(n.endswith(".dist-info/licenses/LICENSE") for n in inside)  # the licence travels
    target = tmp_path / "site"
    proc = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "--quiet",
                           "--target", str(target), str(wheel)],
                          capture_output=True, text=True, timeout=300)  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env.update(PYTHONPATH=str(target), MPLBACKEND="Agg")
    job = ["run", "--task", "sine", "--duration", "0.2", "--no-animation", "--controller",
           "uk-arc"]  # fmt: skip
    for out, cmd in (("by_module", [sys.executable, "-m", "cobot_uk"]),
                     ("by_command", [str(target / "bin" / "cobot-uk")])):  # fmt: skip
        proc = subprocess.run([*cmd, *job, "--out", out], cwd=elsewhere, env=env,
                              capture_output=True, text=True, timeout=900)  # fmt: skip
        assert proc.returncode == 0, proc.stderr[-3000:]
        doc = json.loads((elsewhere / out / "metrics.json").read_text())
        assert doc["robot"] == "panda" and doc["status"] == "complete"
    found = _check_in(elsewhere, target)
    assert found["package"] == str(target / "cobot_uk" / "__init__.py")  # not this checkout
    assert found["root"] == "None" and found["scenario"] == "panda_sine"
