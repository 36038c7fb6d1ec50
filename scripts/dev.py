#!/usr/bin/env python3
"""Set up a local virtual environment and run the main job or the tests (stdlib only).

    python3 scripts/dev.py run [run_arm.py arguments]   # set up, then run the main job
    python3 scripts/dev.py test [pytest arguments]      # set up, then ruff + the whole test suite
    python3 scripts/dev.py setup                        # set up only

The environment lives in ``.venv`` next to ``pyproject.toml`` and is reinstalled when
``pyproject.toml`` changes.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
VENV = ROOT / ".venv"
BIN = VENV / ("Scripts" if os.name == "nt" else "bin")
PY = BIN / ("python.exe" if os.name == "nt" else "python")
STAMP = VENV / ".cobot_uk_installed"


def _call(*cmd: str | Path) -> None:
    print("+", " ".join(str(c) for c in cmd), flush=True)
    subprocess.run([str(c) for c in cmd], cwd=ROOT, check=True)


def setup() -> None:
    digest = hashlib.sha256((ROOT / "pyproject.toml").read_bytes()).hexdigest()
    if STAMP.exists() and STAMP.read_text().strip() == digest and PY.exists():
        return
    if not PY.exists():
        print(f"creating virtual environment {VENV}", flush=True)
        venv.EnvBuilder(with_pip=True).create(VENV)
    _call(PY, "-m", "pip", "install", "--upgrade", "pip")
    _call(PY, "-m", "pip", "install", "-e", ".[dev]")
    STAMP.write_text(digest)


def main(argv: list[str]) -> int:
    if not argv or argv[0] not in {"setup", "run", "test"}:
        print(__doc__)
        return 2
    command, rest = argv[0], argv[1:]
    try:
        setup()
        if command == "run":
            _call(PY, "scripts/run_arm.py", *(rest or ["--task", "sine"]))
        elif command == "test":
            _call(PY, "-m", "ruff", "check", ".")
            _call(PY, "-m", "ruff", "format", "--check", ".")
            # one worker per core (pytest-xdist); the tests of one xdist_group (the Ray
            # ones: one local cluster at a time) share a worker
            _call(PY, "-m", "pytest", "-m", "slow or not slow", "-n", "auto", "--dist", "loadgroup",
                  *rest)  # fmt: skip
    except subprocess.CalledProcessError as exc:
        return exc.returncode or 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
