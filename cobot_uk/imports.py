"""Objects named by import path, ``"package.module:Name"``: a user's controller, constraint
or factory, from a scenario file or the command line, without editing the library. Modules
are looked up on the Python path (``PYTHONPATH``, installed packages) and in the current
folder."""

from __future__ import annotations

import importlib
import os
import sys
from typing import Any

from cobot_uk.errors import ScenarioError


def is_import_path(name: str) -> bool:
    return isinstance(name, str) and ":" in name


def load_object(path: str, what: str) -> Any:
    """The object ``Name`` of ``package.module`` for ``"package.module:Name"``."""
    if not is_import_path(path):
        raise ScenarioError(f"{what} {path!r}: expected an import path 'package.module:Name'")
    module_name, _, attr = path.partition(":")
    if not module_name or not attr:
        raise ScenarioError(f"{what} {path!r}: expected an import path 'package.module:Name'")
    if os.getcwd() not in sys.path and "" not in sys.path:  # as `python -m` would: the
        sys.path.append(os.getcwd())  # current folder's modules can be named too
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise ScenarioError(
            f"{what} {path!r}: cannot import module {module_name!r} ({exc}); is it on the "
            "Python path (PYTHONPATH, or installed)?"
        ) from exc
    obj = module
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise ScenarioError(f"{what} {path!r}: module {module_name!r} has no {attr!r}")
        obj = getattr(obj, part)
    return obj
