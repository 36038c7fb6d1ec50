"""An output folder that is never seen half-written or mixed.

A run writes into ``.<name>.tmp-<pid>-<random>`` beside its target and renames it to the
target when it stops. Two runs cannot share a target: the first holds the lock file
``.<name>.lock`` (with its process id; a lock whose process is gone is taken over). A target
that exists and is not empty is refused unless ``overwrite``, which replaces it whole (the old
folder is removed only once the new one is in place). A run that failed or was interrupted is
renamed into place too, with the file ``INCOMPLETE`` saying what did not finish, so that
nothing that finished is lost.

    folder = OutputFolder(path, overwrite=False)   # checks only: nothing is created
    with folder as tmp:                             # the lock, the temporary folder
        ...write into tmp...
        folder.incomplete("controller pid diverged")   # optional, before leaving
        folder.done()          # or: all written, a late Ctrl-C leaves it whole
    # renamed into place, lock released, whether the block raised or not
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import secrets
import shutil
import signal
import threading
import time
from collections.abc import Iterator
from pathlib import Path

from cobot_uk.errors import ScenarioError

INCOMPLETE_FILE = "INCOMPLETE"


def _first_existing(path: Path) -> Path:
    for parent in [path, *path.parents]:
        if parent.exists():
            return parent
    return Path(".")


def check_target(path: Path | str, *, overwrite: bool = False, flag: str = "--out") -> Path:
    """``path`` as an output folder, or a :class:`ScenarioError` naming ``flag``: not empty, not
    a file, not a non-empty folder (unless ``overwrite``), in a place that can be written."""
    if not str(path).strip():
        raise ScenarioError(f"{flag}: the folder name is empty")
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ScenarioError(f"{flag} {path}: exists and is not a folder")
    if path.is_dir() and any(path.iterdir()) and not overwrite:
        raise ScenarioError(
            f"{flag} {path}: the folder is not empty; choose another, or add --overwrite to "
            "replace it whole"
        )
    if path.resolve() == Path.cwd().resolve() or path.resolve() == Path(path.anchor).resolve():
        raise ScenarioError(f"{flag} {path}: give a folder of its own, not the current folder")
    base = _first_existing(path.parent if not path.exists() else path)
    if not base.is_dir():
        raise ScenarioError(f"{flag} {path}: {base} is a file, not a folder")
    if not os.access(base, os.W_OK | os.X_OK):
        raise ScenarioError(f"{flag} {path}: cannot write into {base} (permission denied)")
    return path


@contextlib.contextmanager
def deferred_interrupt() -> Iterator[None]:
    """Hold Ctrl-C back while a step that must not be cut in half runs (writing a file,
    moving a folder into place), then raise it: the step is either done whole or not begun.
    Where Ctrl-C is ignored (a process started by ``nohup`` or as a background job) it stays
    ignored: nothing is held back, nothing raised after."""
    if (threading.current_thread() is not threading.main_thread()
            or signal.getsignal(signal.SIGINT) is signal.SIG_IGN):  # fmt: skip
        yield
        return
    caught: list[int] = []
    previous = signal.signal(signal.SIGINT, lambda sig, frame: caught.append(sig))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if caught:
        raise KeyboardInterrupt


class FolderLock:
    """``.<name>.lock`` beside ``path`` while a run writes there, held with ``flock``: a second
    run is refused (naming the first's process); a lock file left by a run that is gone holds
    no ``flock`` and is simply taken. The file is removed, while still held, when the run
    ends; a run that opened the removed file sees that it is no longer the lock and retries."""

    def __init__(self, path: Path | str, flag: str = "--out"):
        self.path = Path(path)
        self.flag = flag
        self.lock = self.path.parent / f".{self.path.name}.lock"
        self._fd: int | None = None

    def __enter__(self) -> FolderLock:
        try:
            return self._take()
        except OSError as exc:  # a place that cannot be written, whoever runs
            raise ScenarioError(
                f"{self.flag} {self.path}: cannot write there ({exc.strerror or exc})"
            ) from exc

    def _take(self) -> FolderLock:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        for _ in range(50):
            fd = os.open(self.lock, os.O_CREAT | os.O_RDWR, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                try:
                    pid = int(os.pread(fd, 32, 0).decode().strip() or 0)
                except (OSError, ValueError):
                    pid = 0
                os.close(fd)
                who = f"process {pid}" if pid else "another process"
                raise ScenarioError(
                    f"{self.flag} {self.path}: another run ({who}) is writing there (lock "
                    f"{self.lock}); wait for it or choose another folder"
                ) from None
            try:
                ours = os.stat(self.lock).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                ours = False
            if not ours:  # removed by the run that held it, after we opened it: try again
                os.close(fd)
                continue
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
            self._fd = fd
            return self
        raise ScenarioError(f"{self.flag} {self.path}: cannot take the lock {self.lock}")

    def __exit__(self, *exc) -> None:
        if self._fd is not None:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(self.lock)  # still held: nobody can take it in between
            os.close(self._fd)
            self._fd = None


class OutputFolder:
    """A target folder written through a temporary one; see the module's docstring."""

    def __init__(self, path: Path | str, *, overwrite: bool = False, flag: str = "--out"):
        self.path = check_target(path, overwrite=overwrite, flag=flag)
        self.overwrite = overwrite
        self.flag = flag
        self.tmp: Path | None = None
        self._lock = FolderLock(self.path, flag)
        self._incomplete: list[str] = []
        self._done = False
        self.placed = self.path  # where the results end up (beside it: see _move_into_place)

    def incomplete(self, reason: str) -> None:
        """Mark the run as not finished, saying why (written to ``INCOMPLETE``)."""
        self._incomplete.append(reason)

    def done(self) -> None:
        """Everything the run promised is written: an exception or a Ctrl-C from here on (on
        the way out of the block) leaves the folder whole, with no ``INCOMPLETE``."""
        self._done = True

    def __enter__(self) -> Path:
        self._lock.__enter__()
        try:
            # re-checked under the lock: another run may have filled it meanwhile
            check_target(self.path, overwrite=self.overwrite, flag=self.flag)
            name = f".{self.path.name}.tmp-{os.getpid()}-{secrets.token_hex(3)}"
            self.tmp = self.path.parent / name
            try:
                self.tmp.mkdir()
            except OSError as exc:
                self.tmp = None
                raise ScenarioError(
                    f"{self.flag} {self.path}: cannot write there ({exc.strerror or exc})"
                ) from exc
            return self.tmp
        except BaseException:  # Ctrl-C too: nothing left behind, the lock released
            if self.tmp is not None:
                shutil.rmtree(self.tmp, ignore_errors=True)
                self.tmp = None
            self._lock.__exit__(None, None, None)
            raise

    def __exit__(self, exc_type, exc, tb) -> None:
        try:
            if exc_type is not None and not self._incomplete and not self._done:
                why = "interrupted (Ctrl-C)" if issubclass(exc_type, KeyboardInterrupt) else (
                    f"stopped by {exc_type.__name__}: {exc}")  # fmt: skip
                self._incomplete.append(why)
            self._commit()
        finally:
            self._lock.__exit__(None, None, None)

    def _commit(self) -> None:
        with deferred_interrupt():  # a second Ctrl-C does not cut the renames in half
            self._move_into_place()

    def _move_into_place(self) -> None:
        tmp = self.tmp
        if tmp is None or not tmp.exists():
            return
        if self._incomplete:
            (tmp / INCOMPLETE_FILE).write_text(
                "This run did not finish. What is here is what finished:\n"
                + "".join(f"- {r}\n" for r in self._incomplete)
            )
            if self.path.exists() and any(self.path.iterdir()):
                # --overwrite asked to replace finished results with finished ones: an
                # unfinished run goes beside them instead of over them
                stamp = time.strftime("%Y%m%d-%H%M%S")
                self.placed = self.path.parent / f"{self.path.name}.incomplete-{stamp}"
                k = 1
                while self.placed.exists():
                    k += 1
                    self.placed = self.path.parent / f"{self.path.name}.incomplete-{stamp}-{k}"
                os.replace(tmp, self.placed)
                return
        old = None
        if self.path.exists():
            old = self.path.parent / f".{self.path.name}.old-{os.getpid()}-{secrets.token_hex(3)}"
            os.replace(self.path, old)
        os.replace(tmp, self.path)
        self.placed = self.path
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)


def check_file_target(path: Path | str, flag: str = "--out") -> Path:
    """``path`` as an output file: not empty, not a folder, in a place that can be written."""
    if not str(path).strip():
        raise ScenarioError(f"{flag}: the file name is empty")
    path = Path(path)
    if path.is_dir():
        raise ScenarioError(f"{flag} {path}: is a folder; give a file name")
    base = _first_existing(path.parent)
    if not base.is_dir():
        raise ScenarioError(f"{flag} {path}: {base} is a file, not a folder")
    if not os.access(base, os.W_OK | os.X_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise ScenarioError(f"{flag} {path}: cannot be written (permission denied)")
    return path


@contextlib.contextmanager
def replaced_atomically(path: Path | str) -> Iterator[Path]:
    """A temporary path beside ``path`` for the block to write, renamed to ``path`` when the
    block ends without error and removed otherwise (an error, Ctrl-C): ``path`` is the old
    file or the new one, whole, or absent, never half-written."""
    path = Path(path)
    tmp = path.parent / f".{path.name}.tmp-{os.getpid()}-{secrets.token_hex(3)}"
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def write_text_atomic(path: Path | str, text: str) -> Path:
    """Write ``text`` to a temporary file beside ``path`` and rename it into place: the file is
    either the old one or the new one, never half of each."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with replaced_atomically(path) as tmp:
        tmp.write_text(text)
    return path
