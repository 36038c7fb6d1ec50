"""Where the data shipped with the package lives: the one place that locates it.

The module and arm data (``models/``), the scenarios (``scenarios/``, with ``campaigns/``,
``recorded/`` and ``urdf/``) and the stored fronts of the paper comparison
(``docs/fronts/fronts.json``) are folders of the repository. An installed copy (``pip install
.``, a wheel) carries those very files as package data under ``cobot_uk/data/`` (the mapping is
``[tool.setuptools.package-dir]`` in pyproject.toml), so the package runs from any folder.

In a clone (the package's folder beside the repository's ``pyproject.toml``: run from the
clone, or installed editable as ``scripts/dev.py`` does) the repository's own folders are used,
so an edit of a scenario counts at once; anywhere else, the installed copy's
(:func:`importlib.resources.files`).
"""

from __future__ import annotations

import functools
from importlib.resources import files
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parents[1]  # the cobot_uk folder


@functools.cache
def repository_root() -> Path | None:
    """The clone the package runs from (the folder holding ``pyproject.toml``, ``models/``
    and ``scenarios/`` of cobot_uk), ``None`` for an installed copy."""
    root = PACKAGE_DIR.parent
    try:
        project = (root / "pyproject.toml").read_text(errors="replace")
    except OSError:
        return None
    if 'name = "cobot_uk"' not in project:
        return None
    if not ((root / "models").is_dir() and (root / "scenarios").is_dir()):
        return None
    return root


def _installed(*parts: str) -> Path:
    found = files("cobot_uk.data").joinpath(*parts)
    return Path(str(found))  # a folder on disk: a wheel is installed unzipped


def models_dir() -> Path:
    """The joint-module, arm and motion-limit data (``models/*.toml``)."""
    root = repository_root()
    return root / "models" if root else _installed("models")


def scenarios_dir() -> Path:
    """The shipped scenarios (``scenarios/``: ``<robot>_<task>.toml``, ``paper_*.toml``,
    ``campaigns/``, ``recorded/``, ``urdf/``)."""
    root = repository_root()
    return root / "scenarios" if root else _installed("scenarios")


def fronts_file() -> Path:
    """The stored fronts of the paper comparison (``docs/fronts/fronts.json``, made by the
    ``fronts`` command), which ``reproduce`` judges the claims on."""
    root = repository_root()
    return root / "docs" / "fronts" / "fronts.json" if root else _installed("fronts", "fronts.json")


def describe() -> str:
    """Where the package and its data are, in words (``cobot-uk --version``)."""
    root = repository_root()
    where = f"the clone {root}" if root else f"the installed package ({_installed()})"
    return f"package {PACKAGE_DIR}; models and scenarios from {where}"
