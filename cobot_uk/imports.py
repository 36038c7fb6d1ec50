"""Objects named by import path, ``"package.module:Name"``: a user's controller, constraint
or factory, from a scenario file or the command line, without editing the library. Modules
are looked up on the Python path (``PYTHONPATH``, installed packages) and in the current
folder.

:func:`user_sources` names the files a user's module is made of (its own file and the modules
of the user's own package or folder it imports), so that a result can be keyed by their
content (:func:`sources_digest`); a module whose files changed since this process imported it,
or that was imported before :func:`load_object` first saw it (an ``import`` in a notebook), is
imported afresh by :func:`load_object` (under every name it was imported as), so that a
long-lived process never runs the old code under the new content's key (an installed package
is never reloaded: one changed under the process is refused).

A user's code that fails where it is imported or built (a module that does not parse or raises
at import, a class that cannot be made, a factory that raises) is bad input: :func:`user_error`
makes of it one :class:`~cobot_uk.errors.ScenarioError` line naming what the user named, the
file and line of the user's code it was raised at, and the exception (the package's own errors
too, where the user's code raised them); :func:`user_code` does so for a block.
"""

from __future__ import annotations

import ast
import contextlib
import hashlib
import importlib
import importlib.util
import os
import re
import sys
import sysconfig
import traceback
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from cobot_uk.errors import CobotUKError, ScenarioError, message_of

# a string that names an object by import path: dotted identifiers, a colon, dotted identifiers
_IMPORT_PATH = re.compile(r"^[A-Za-z_]\w*(\.[A-Za-z_]\w*)*:[A-Za-z_]\w*(\.[A-Za-z_]\w*)*$")
# the library's own modules: a result is keyed by them already (the code's version)
_LIBRARY = "cobot_uk"
# the hash of each user module's file when this process last imported it, by the module's
# name in sys.modules (a file imported under two names is two modules, each tracked)
_IMPORTED: dict[str, str] = {}
_PARSED: dict[tuple[Path, int, int], list[str]] = {}  # a file's imports, by its stat
_LIBRARY_DIR = Path(__file__).resolve().parent
MAX_MESSAGE = 300  # characters of a user's exception message shown on the error line


def is_import_path(name: str) -> bool:
    return isinstance(name, str) and ":" in name


def import_paths_in(obj: Any) -> list[str]:
    """Every string in ``obj`` (a scenario's mapping: dicts, lists, strings) that is an import
    path ``package.module:Name``, sorted, each once."""
    found: set[str] = set()
    stack = [obj]
    while stack:
        x = stack.pop()
        if isinstance(x, dict):
            stack.extend(x.values())
        elif isinstance(x, (list, tuple)):
            stack.extend(x)
        elif isinstance(x, str) and _IMPORT_PATH.match(x):
            found.add(x)
    return sorted(found)


def _cwd_on_path() -> None:
    if os.getcwd() not in sys.path and "" not in sys.path:  # as `python -m` would: the
        sys.path.append(os.getcwd())  # current folder's modules can be named too


def _shared_root(root: Path) -> bool:
    """A folder of installed packages or of the standard library: there only the named
    module's own package is the user's, not its neighbours."""
    paths = sysconfig.get_paths()
    shared = {Path(paths[k]).resolve() for k in ("stdlib", "platstdlib", "purelib", "platlib")
              if k in paths}  # fmt: skip
    return root in shared or root.name in ("site-packages", "dist-packages")


def _root_of(top: str) -> tuple[Path, Path | None] | None:
    """The folder that holds the top-level module or package ``top``, and its file (None for a
    namespace package); None where it is not found or is not made of files."""
    try:
        spec = importlib.util.find_spec(top)  # a top-level name: found, not run
    except (ImportError, ValueError):
        return None
    if spec is None:
        return None
    if spec.submodule_search_locations:  # a package: its folder's parent holds it
        folder = Path(next(iter(spec.submodule_search_locations))).resolve()
        init = folder / "__init__.py"
        return folder.parent, init if init.is_file() else None
    if spec.origin and Path(spec.origin).is_file():
        origin = Path(spec.origin).resolve()
        return origin.parent, origin
    return None


def _module_file(root: Path, dotted: str) -> Path | None:
    base = root.joinpath(*dotted.split("."))
    for candidate in (base / "__init__.py", base.with_name(base.name + ".py")):
        if candidate.is_file():
            return candidate
    return None


def _imported_names(tree: ast.AST, module: str, is_package: bool) -> list[str]:
    """The dotted names a module's import statements may refer to (relative ones resolved)."""
    package = module if is_package else module.rpartition(".")[0]
    names = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = package.split(".") if package else []
                keep = len(parts) - (node.level - 1)
                if keep < 1:
                    continue  # beyond the top-level package
                base = ".".join(parts[:keep] + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            if base:
                names.append(base)
            names += [f"{base}.{a.name}" if base else a.name for a in node.names if a.name != "*"]
    return names


def _sources(module_name: str) -> tuple[Path | None, list[Path]]:
    """The folder on the Python path that holds the module, and :func:`user_sources`."""
    top = module_name.split(".")[0]
    if top == _LIBRARY:
        return None, []
    _cwd_on_path()
    found = _root_of(top)
    if found is None:
        return None, []
    root, _ = found
    neighbours = not _shared_root(root)

    def own(dotted: str) -> Path | None:
        first = dotted.split(".")[0]
        if first == _LIBRARY or (first != top and not neighbours):
            return None
        return _module_file(root, dotted)

    order: list[Path] = []
    seen: set[Path] = set()

    def visit(dotted: str, path: Path) -> None:
        if path in seen:
            return
        seen.add(path)
        for name in _imports_of(path, dotted):
            parts = name.split(".")
            for k in range(1, len(parts) + 1):  # importing a.b.c runs a and a.b first
                file = own(".".join(parts[:k]))
                if file is not None:
                    visit(".".join(parts[:k]), file)
        order.append(path)

    parts = module_name.split(".")
    for k in range(1, len(parts) + 1):  # a submodule's packages run when it is imported
        file = _module_file(root, ".".join(parts[:k]))
        if file is None and len(parts) == 1 and found[1] is not None:
            file = found[1]  # a top-level module that is not a plain .py (an extension)
        if file is not None:
            visit(".".join(parts[:k]), file)
    return root, order


def user_sources(module_name: str) -> list[Path]:
    """The files the user's module ``module_name`` is made of: its own file and, found by
    reading their import statements (nothing is run), every module of the user's own it
    imports, directly or not. The user's own are the modules of its top-level package and,
    unless that lives among installed packages, the other modules beside it (in its folder on
    the Python path). The library (``cobot_uk``) and modules found elsewhere (installed
    packages, the standard library) are not included, nor modules imported by
    ``importlib.import_module`` at run time. Dependencies come before the modules that import
    them; empty for a module not made of source files."""
    return _sources(module_name)[1]


def _imports_of(path: Path, dotted: str) -> list[str]:
    """The names ``path``'s import statements refer to (cached while the file is unchanged)."""
    if path.suffix != ".py":
        return []
    stat = path.stat()
    key = (path, stat.st_mtime_ns, stat.st_size)
    if key not in _PARSED:
        try:
            tree = ast.parse(path.read_bytes(), filename=str(path))
        except (SyntaxError, ValueError):  # its import fails anyway; its bytes are hashed
            _PARSED[key] = []
        else:
            _PARSED[key] = _imported_names(tree, dotted, path.name == "__init__.py")
    return _PARSED[key]


def _digest_files(root: Path, files: list[Path]) -> str:
    h = hashlib.sha256()
    for path in sorted(files):
        h.update(path.relative_to(root).as_posix().encode())  # not where the folder lies
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def sources_digest(path: str) -> str:
    """A hash of the source files of the module an import path (or a module name) names and of
    the user's own modules it imports (:func:`user_sources`); ``""`` for the library's own
    modules (the code's version covers them) and for a module not found as files."""
    root, files = _sources(path.partition(":")[0])
    return _digest_files(root, files) if files else ""


def _module_names(files: list[Path]) -> list[tuple[str, Path]]:
    """Every module in ``sys.modules`` made from one of ``files`` (a file imported under two
    names gives both), in the order of ``files``; never the running script (``__main__``, or
    ``__mp_main__`` in a worker), which reloading would run again."""
    by_file: dict[Path, list[str]] = {}
    for name, module in list(sys.modules.items()):
        file = getattr(module, "__file__", None)
        if file and name not in ("__main__", "__mp_main__"):
            by_file.setdefault(Path(file).resolve(), []).append(name)
    return [(name, f) for f in files for name in by_file.get(f, [])]


def _file_digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _import_fresh(module_name: str) -> Any:
    """``module_name`` imported, afresh where one of the user's modules it is made of (its
    :func:`user_sources`) may be older than its file: one edited since this process imported
    it, or one imported before this process first asked for it here (by an ``import`` in a
    notebook: what it was made from is not known). Then every one of them is reloaded,
    dependencies first, their bytecode removed. An installed package (among site-packages)
    is never reloaded (a package such as NumPy does not survive it): one imported before is
    taken as it is, and one whose files changed since (an upgrade) is refused."""
    before = set(sys.modules)
    module = importlib.import_module(module_name)
    root, files = _sources(module_name)
    if not files:
        return module
    installed = _shared_root(root)
    digests = {f: _file_digest(f) for f in files}
    loaded = _module_names(files)
    for name, file in loaded:
        if name not in before or (installed and name not in _IMPORTED):  # as it is now
            _IMPORTED[name] = digests[file]
    if any(_IMPORTED.get(name) != digests[file] for name, file in loaded):
        if installed:
            raise ScenarioError(
                f"module {module_name!r} is installed ({root}) and its files changed since "
                "this process imported it (an upgrade?); an installed package is not "
                "imported afresh: start a new process"
            )
        importlib.invalidate_caches()
        for file in files:
            cached = Path(importlib.util.cache_from_source(str(file)))
            if cached.exists():  # an edit within the second of its bytecode could reuse it
                cached.unlink(missing_ok=True)
        for name, file in loaded:
            importlib.reload(sys.modules[name])
            _IMPORTED[name] = digests[file]
        module = sys.modules[module_name]
    return module


def _stdlib_file(path: Path) -> bool:
    paths = sysconfig.get_paths()
    roots = {Path(paths[k]).resolve() for k in ("stdlib", "platstdlib") if k in paths}
    return any(parent in roots for parent in path.parents)


def _installed_file(path: Path) -> bool:
    return any(_shared_root(parent) for parent in path.parents)


def _user_frame(exc: BaseException) -> traceback.FrameSummary | None:
    """The innermost frame of ``exc``'s traceback in the user's code: not the library's, the
    standard library's or the import machinery's; one in an installed package only where the
    traceback has no other (the user's module may be installed)."""
    frames = []
    for frame in traceback.extract_tb(exc.__traceback__):
        path = Path(frame.filename).resolve()
        if not (frame.filename.startswith("<") or _LIBRARY_DIR in path.parents
                or _stdlib_file(path)):  # fmt: skip
            frames.append((frame, _installed_file(path)))
    own = [f for f, installed in frames if not installed]
    return (own or [f for f, _ in frames] or [None])[-1]


def _one_line(text: str) -> str:
    text = " ".join(str(text).split())
    return text if len(text) <= MAX_MESSAGE else text[: MAX_MESSAGE - 3] + "..."


def user_error(what: str, exc: BaseException, doing: str) -> ScenarioError:
    """``exc``, raised by a user's code while ``doing`` (``"importing module 'pkg.mod'"``,
    ``"calling factory(robot)"``), as one line: ``what`` (the import path as given, with the
    field or flag that named it), the exception and where the user's code raised it:
    ``controller 'pkg.mod:C': C(context, gains) raised ValueError: kp < 0 (pkg/mod.py, line 12,
    in __init__)``. A SyntaxError names its own file and line."""
    name = type(exc).__name__
    if isinstance(exc, SyntaxError):
        where = f"{exc.filename}, line {exc.lineno}" if exc.filename else None
        message = exc.msg
    else:
        frame = _user_frame(exc)
        where = f"{frame.filename}, line {frame.lineno}, in {frame.name}" if frame else None
        message = message_of(exc) if not isinstance(exc, SystemExit) else f"exit status {exc.code}"
    text = f"{name}: {_one_line(message)}" if message else name
    error = ScenarioError(f"{what}: {doing} raised {text}" + (f" ({where})" if where else ""))
    error.users_code = True  # named already: an enclosing user_code leaves it as it is
    return error


def _users(exc: BaseException) -> bool:
    """``exc`` is the user's code failing: any exception (``sys.exit()``, a BaseException of
    the user's own) but Ctrl-C, an error :func:`user_error` made already (a user's gains
    failing within the user's ``__init__``: named once, innermost) and one of the package's
    own errors raised by the library alone (its check of what the user gave: no frame of the
    user's code in its traceback)."""
    if isinstance(exc, KeyboardInterrupt) or getattr(exc, "users_code", False):
        return False
    if isinstance(exc, CobotUKError):
        return _user_frame(exc) is not None
    return True


@contextlib.contextmanager
def user_code(what: str, doing: str) -> Iterator[None]:
    """Within the block, an exception raised by a user's code (``sys.exit()``, a
    BaseException of the user's own and the package's own errors raised through it included,
    Ctrl-C not) becomes
    :func:`user_error`'s ScenarioError, naming ``what``, ``doing`` and the user's line."""
    try:
        yield
    except BaseException as exc:
        if not _users(exc):
            raise
        raise user_error(what, exc, doing) from exc


def _not_found(exc: ImportError, module_name: str) -> bool:
    """``exc`` says that ``module_name`` itself (or a package above it) is not to be found,
    not that the module, found, failed in an import of its own."""
    missing = getattr(exc, "name", None)
    return (
        isinstance(exc, ModuleNotFoundError)
        and missing is not None
        and (module_name == missing or module_name.startswith(missing + "."))
    )


def load_object(path: str, what: str) -> Any:
    """The object ``Name`` of ``package.module`` for ``"package.module:Name"``. A module that is
    not found, does not parse, or raises at import (an import of its own that fails included)
    is a :class:`~cobot_uk.errors.ScenarioError` naming ``what``, the path, the file, the line
    and the exception."""
    if not is_import_path(path):
        raise ScenarioError(f"{what} {path!r}: expected an import path 'package.module:Name'")
    module_name, _, attr = path.partition(":")
    if not module_name or not attr:
        raise ScenarioError(f"{what} {path!r}: expected an import path 'package.module:Name'")
    _cwd_on_path()
    named = f"{what} {path!r}"
    try:
        module = _import_fresh(module_name)
    except ImportError as exc:
        if not _not_found(exc, module_name):
            raise user_error(named, exc, f"importing module {module_name!r}") from exc
        raise ScenarioError(
            f"{named}: cannot import module {module_name!r} ({exc}); is it on the "
            "Python path (PYTHONPATH, or installed)?"
        ) from exc
    except BaseException as exc:  # the user's module failing: its line (Ctrl-C passes)
        if not _users(exc):
            raise
        raise user_error(named, exc, f"importing module {module_name!r}") from exc
    obj = module
    for part in attr.split("."):
        with user_code(named, f"reading {attr!r} of module {module_name!r}"):
            found = hasattr(obj, part)  # a module's own __getattr__ may raise
            if found:
                obj = getattr(obj, part)
        if not found:
            raise ScenarioError(f"{named}: module {module_name!r} has no {attr!r}")
    return obj
