"""Numba's on-disk cache of the compiled kernels, kept in step with the source.

Numba keys each cached kernel by the timestamp of the file that defines it, but a kernel that
calls one from another file (the closed loop's ``_actuate`` calls the friction model's) keeps
the callee it was compiled with: after an edit of ``friction.py`` alone it would run the old
friction law. :func:`check` stamps the cache with a hash of the package's source and empties
it where the hash changed (next to the source, and under ``NUMBA_CACHE_DIR`` where that is
set), so the next call compiles afresh (a few seconds, once). It runs when the package is
imported.

Limits: a process that imported the package before an edit and compiles a kernel after it
writes that kernel from the old source, under the new stamp (restart long-lived processes,
or delete the cache, after editing the source); an installed copy whose folder is read-only
leaves numba its own user-wide cache, which this does not reach.

Compiling takes seconds (the main job's kernels: 25-60 s on a busy 2-core machine), so the run
that compiles says so: :func:`compile_note` writes one line on stderr, ``compiling the fast
kernels (...) ... 41.3 s``, where a kernel of the package compiles inside it (numba's own
``numba:compile`` event, which a kernel loaded from the cache does not raise), and nothing where
every kernel comes from the cache. :meth:`Simulation.run` is such a scope (the line ends before
its first progress report); the run command opens one around its builds and their
:meth:`Simulation.compile_kernels`, so that its first run says it in one line, before any run.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

ROOT = Path(__file__).resolve().parent
STAMP = ROOT / "__pycache__" / "kernels.stamp"


def source_hash(root: Path = ROOT) -> str:
    """A hash of every Python file of the package (its path and its bytes)."""
    h = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        h.update(str(path.relative_to(root)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def _cache_folders(root: Path) -> list[Path]:
    """Where numba keeps this package's kernels: next to the source, and under
    ``NUMBA_CACHE_DIR`` where that is set (one folder per source folder, named by numba)."""
    folders = [root]
    custom = os.environ.get("NUMBA_CACHE_DIR")
    if custom:
        from numba.core.caching import _CacheLocator  # numba's own naming of those folders

        for source in {p.parent for p in root.rglob("*.py")}:
            name = _CacheLocator.get_suitable_cache_subpath(str(source / "x.py"))
            if (Path(custom) / name).is_dir():
                folders.append(Path(custom) / name)
    return folders


def check(root: Path = ROOT, stamp: Path = STAMP) -> bool:
    """Empty the kernel cache under ``root`` if the source changed since it was stamped;
    True where it was emptied."""
    digest = source_hash(root)
    with contextlib.suppress(OSError):
        if stamp.read_text() == digest:
            return False
    for folder in _cache_folders(root):
        for pattern in ("*.nbi", "*.nbc"):
            for path in folder.rglob(pattern):
                with contextlib.suppress(OSError):
                    path.unlink()
    with contextlib.suppress(OSError):
        stamp.parent.mkdir(exist_ok=True)
        stamp.write_text(digest)
    return True


NOTE = "compiling the fast kernels (once: the next runs load them from the cache) ..."


class CompileNote:
    """The line :func:`compile_note` writes: opened (on stderr, flushed) when the first kernel
    of the package starts compiling inside the outermost scope, ended with the seconds spent
    compiling when that scope ends or the run's first progress report is due."""

    def __init__(self) -> None:
        self.scopes = 0  # compile_note scopes entered and not left
        self.depth = 0  # compilations in progress (a kernel compiles the kernels it calls)
        self.started: float | None = None  # when the outermost compilation of ours started
        self.seconds = 0.0  # spent compiling since the line was opened
        self.stream = None  # where the open line is, None when none is open

    def on_start(self, dispatcher) -> None:
        self.depth += 1
        module = getattr(getattr(dispatcher, "py_func", None), "__module__", "") or ""
        if self.depth == 1 and self.scopes and module.split(".")[0] == __package__:
            self.started = time.perf_counter()
            if self.stream is None:
                self.stream = sys.stderr
                self.stream.write(NOTE)
                self.stream.flush()

    def on_end(self) -> None:
        self.depth = max(0, self.depth - 1)
        if self.depth == 0 and self.started is not None:
            self.seconds += time.perf_counter() - self.started
            self.started = None

    def end_line(self) -> None:
        """End the open line with the time it took (nothing where none is open)."""
        if self.stream is not None:
            self.stream.write(f" {self.seconds:.1f} s\n")
            self.stream.flush()
            self.stream, self.seconds = None, 0.0

    def before(self, progress: Callable[[float], None] | None):
        """``progress`` that ends the open line first (a progress bar then starts a line of its
        own); ``None`` stays ``None``."""
        if progress is None:
            return None

        def report(fraction: float) -> None:
            self.end_line()
            progress(fraction)

        return report


_NOTE = CompileNote()
_LISTENING: list[bool] = []


def _listen() -> None:
    """Hear numba's compilations (once per process; numba is imported by then)."""
    if _LISTENING:
        return
    from numba.core import event

    class Listener(event.Listener):
        def on_start(self, ev) -> None:
            _NOTE.on_start(ev.data.get("dispatcher"))

        def on_end(self, ev) -> None:
            _NOTE.on_end()

    event.register("numba:compile", Listener())
    _LISTENING.append(True)


@contextlib.contextmanager
def compile_note() -> Iterator[CompileNote]:
    """Within: the one line on stderr where a kernel of the package compiles (see the module's
    docstring); scopes nest, the outermost ends the line. Also a decorator."""
    _listen()
    _NOTE.scopes += 1
    try:
        yield _NOTE
    finally:
        _NOTE.scopes -= 1
        if not _NOTE.scopes:
            _NOTE.end_line()
