"""An output folder that is never seen half-written or mixed.

A run writes into ``.<name>.tmp-<pid>-<random>`` beside its target and renames it to the
target when it stops. Two runs cannot share a target: the first holds the lock file
``.<name>.lock`` (with its process id; a lock whose process is gone is taken over). The target
is the folder the path names once its symbolic links are followed (:func:`resolved`): a link
stays a link and the results go into the folder it points at, and two paths to one folder (a
link and the folder, ``a/../b`` and ``b``) share one lock. A target
that exists and is not empty is refused unless ``overwrite``, which replaces it whole (the old
folder is removed only once the new one is in place). A run that failed or was interrupted is
renamed into place too, with the file ``INCOMPLETE`` saying what did not finish, so that
nothing that finished is lost; where even ``INCOMPLETE`` cannot be written (a full disk) it is
renamed to ``<name>.incomplete-<time>`` beside the target instead, and the error says where.
No failure leaves the lock behind. What a writer killed outright (``kill -9``) left (its
temporary folder, the lock naming its pid and host) is removed by the next run into that
folder, where it is sure the writer is gone (:meth:`FolderLock._clean_left_by`); one killed
between the two renames that put its results in place has them put there by that next run.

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
import glob
import os
import secrets
import shutil
import signal
import socket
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


def resolved(path: Path | str, flag: str = "--out") -> Path:
    """The folder ``path`` names, absolute, its symbolic links followed (the last one too: a
    link to a folder names that folder; a dangling one, the path it points at), or a
    :class:`ScenarioError` naming ``flag`` (a loop of links)."""
    target = Path(os.path.realpath(Path(path)))
    if target.is_symlink():  # realpath stops where the links go round in a loop
        raise ScenarioError(f"{flag} {path}: its symbolic links go round in a loop ({target})")
    return target


def check_target(path: Path | str, *, overwrite: bool = False, flag: str = "--out") -> Path:
    """``path`` as an output folder, or a :class:`ScenarioError` naming ``flag``: not empty, not
    a file, not a non-empty folder (unless ``overwrite``), in a place that can be written."""
    if not str(path).strip():
        raise ScenarioError(f"{flag}: the folder name is empty")
    path = Path(path)
    target = resolved(path, flag)  # a link's folder: what is written
    if target.exists() and not target.is_dir():
        raise ScenarioError(f"{flag} {path}: exists and is not a folder")
    if target.is_dir() and any(target.iterdir()) and not overwrite:
        raise ScenarioError(
            f"{flag} {path}: the folder is not empty; choose another, or add --overwrite to "
            "replace it whole"
        )
    if target == Path.cwd().resolve() or target == Path(target.anchor):
        raise ScenarioError(f"{flag} {path}: give a folder of its own, not the current folder")
    base = _first_existing(target.parent if not target.exists() else target)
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


def why_stopped(exc: BaseException) -> str:
    """Why a run stopped, as ``INCOMPLETE`` and the metrics say it: "interrupted (Ctrl-C)", or
    "stopped by TYPE: message" (the message on one line: ``INCOMPLETE`` lists one a line)."""
    if isinstance(exc, KeyboardInterrupt):
        return "interrupted (Ctrl-C)"
    text = " ".join(str(exc).split())
    return f"stopped by {type(exc).__name__}{': ' * bool(text)}{text}"


class FolderLock:
    """``.<name>.lock`` beside the folder ``path`` names (:func:`resolved`: its links followed,
    so that every path to one folder takes the same lock) while a run writes there, held with
    ``flock``: a second run is refused (naming the first's process); a lock file left by a run
    that is gone holds no ``flock`` and is simply taken. The file is removed, while still held,
    when the run ends; a run that opened the removed file sees that it is no longer the lock
    and retries."""

    def __init__(self, path: Path | str, flag: str = "--out"):
        self.path = Path(path)  # as given: what the errors name
        self.flag = flag
        self.target = resolved(self.path, flag)
        self.lock = self.target.parent / f".{self.target.name}.lock"
        self._fd: int | None = None
        self.cleaned: list[Path] = []  # what a killed writer left, removed (_clean_left_by)
        self.restored: Path | None = None  # its finished folder, put back in place (the same)

    def __enter__(self) -> FolderLock:
        try:
            return self._take()
        except OSError as exc:  # a place that cannot be written, whoever runs
            raise ScenarioError(
                f"{self.flag} {self.path}: cannot write there ({exc.strerror or exc})"
            ) from exc

    def _take(self) -> FolderLock:
        self.target.parent.mkdir(parents=True, exist_ok=True)
        for _ in range(50):
            fd = os.open(self.lock, os.O_CREAT | os.O_RDWR, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                pid = _writer(os.pread(fd, 256, 0))[0]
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
            previous, ours = b"", False
            try:
                previous, written = os.pread(fd, 256, 0), os.fstat(fd).st_mtime
                # a killed writer's left-overs go while the lock still names it: a Ctrl-C in
                # the middle leaves the lock as it was found, and the next run cleans the rest
                cleaned = self._clean_left_by(*_writer(previous), written)
                ours = True
                os.ftruncate(fd, 0)
                os.pwrite(fd, f"{os.getpid()}\n{socket.gethostname()}\n".encode(), 0)
            except BaseException:  # a full disk, Ctrl-C: the lock is released, not left
                if ours or not previous:  # ours, or empty: removed (still held: nobody can
                    with contextlib.suppress(FileNotFoundError):  # take it in between)
                        os.unlink(self.lock)
                os.close(fd)
                raise
            self._fd, self.cleaned = fd, cleaned
            return self
        raise ScenarioError(f"{self.flag} {self.path}: cannot take the lock {self.lock}")

    def _clean_left_by(self, pid: int, host: str, written: float) -> list[Path]:
        """Remove what a writer killed outright (``kill -9``) left beside the folder and in it:
        its temporary folders and files (``.<name>.tmp-<pid>-*``, ``.<name>.old-<pid>-*``,
        ``.<file>.tmp-<pid>-*`` inside). Only where the lock it left names it, on this host,
        and its process is gone (no process of that pid, or one started after the lock was
        written: the pid reused); a writer on another host sharing the folder is left alone
        (its lock may not reach here), and so is anything of another pid. What was removed.

        A writer killed between the two renames that put its results in place (the folder
        moved aside to ``.old-``, the new one not yet renamed to it) left no folder at all:
        its ``.tmp-`` folder, finished (what did not finish is in its ``INCOMPLETE``), is put
        in its place, as the writer was doing (:attr:`restored`); where there is none, the
        newest ``.old-`` one. The folder is then never lost to the cleaning."""
        if not pid or pid == os.getpid() or host != socket.gethostname() or _alive(pid, written):
            return []
        name, parent = glob.escape(self.target.name), self.target.parent
        tmps = sorted(parent.glob(f".{name}.tmp-{pid}-*"), key=_modified)
        olds = sorted(parent.glob(f".{name}.old-{pid}-*"), key=_modified)
        found, removed = [*tmps, *olds], []
        if olds and not os.path.lexists(self.target):  # killed between the two renames
            folders = [p for p in found if p.is_dir() and not p.is_symlink()]
            back = next((p for p in reversed(folders) if p in tmps), None) or next(
                (p for p in reversed(folders) if p in olds), None)  # fmt: skip
            if back is not None:
                os.replace(back, self.target)
                self.restored = back
                found.remove(back)
        if self.target.is_dir():
            found += [p for p in self.target.glob(f".*.tmp-{pid}-*") if p.is_file()]
        for path in found:
            with contextlib.suppress(OSError):
                if path.is_dir() and not path.is_symlink():
                    shutil.rmtree(path)
                else:
                    path.unlink()
                removed.append(path)
        return removed

    def __exit__(self, *exc) -> None:
        if self._fd is not None:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(self.lock)  # still held: nobody can take it in between
            os.close(self._fd)
            self._fd = None


def _modified(path: Path) -> float:
    try:
        return path.lstat().st_mtime
    except OSError:
        return 0.0


def _writer(text: bytes) -> tuple[int, str]:
    """The process id and the host a lock file names (``pid`` and ``host`` lines; 0 and ""
    where it does not say)."""
    lines = text.decode(errors="replace").split("\n")
    try:
        pid = int(lines[0].strip() or 0)
    except ValueError:
        pid = 0
    return pid, lines[1].strip() if len(lines) > 1 else ""


def _alive(pid: int, since: float) -> bool:
    """Whether process ``pid`` may still be the one that wrote a lock at time ``since``: it
    runs and did not start after then (where its start is not known: it may be)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass  # it runs (another user's)
    started = _started(pid)
    return started is None or started <= since + 1.0  # /proc's boot time is to the second


_PROC = Path("/proc")


def _started(pid: int) -> float | None:
    """When process ``pid`` started [s since the epoch]: from Linux's ``/proc/PID/stat`` (field
    22, clock ticks after boot; proc(5)) and ``/proc/stat``'s ``btime``, else from psutil where
    it is installed; None where neither says (the process gone meanwhile too)."""
    try:
        stat = (_PROC / str(pid) / "stat").read_text()
        ticks = int(stat[stat.rindex(")") + 2 :].split()[19])  # after the name, which may hold ")"
        boot = next(int(line.split()[1]) for line in (_PROC / "stat").read_text().splitlines()
                    if line.startswith("btime "))  # fmt: skip
        return boot + ticks / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError, StopIteration):
        pass
    try:
        import psutil

        return psutil.Process(pid).create_time()
    except Exception:  # no psutil, or gone meanwhile
        return None


class OutputFolder:
    """A target folder written through a temporary one; see the module's docstring."""

    def __init__(self, path: Path | str, *, overwrite: bool = False, flag: str = "--out"):
        self.path = check_target(path, overwrite=overwrite, flag=flag)
        self.overwrite = overwrite
        self.flag = flag
        self.tmp: Path | None = None
        self._lock = FolderLock(self.path, flag)
        self.target = self._lock.target  # the folder written (a link's: the link is kept)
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
            name = f".{self.target.name}.tmp-{os.getpid()}-{secrets.token_hex(3)}"
            self.tmp = self.target.parent / name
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
                self._incomplete.append(why_stopped(exc if exc is not None else exc_type()))
            try:
                self._commit()
            except OSError as failed:  # the rename itself failed: say where everything is
                failed.add_note(f"what finished is left in {self.tmp}")
                raise
            if isinstance(exc, OSError) and self.tmp is not None:  # a full disk, say: where
                for attr in ("filename", "filename2"):  # a path in tmp: where it is now
                    with contextlib.suppress(TypeError, ValueError):
                        inside = Path(getattr(exc, attr)).relative_to(self.tmp)
                        setattr(exc, attr, str(self.placed / inside))
                exc.add_note(f"what finished is in {self.placed}, marked incomplete")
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
            try:
                (tmp / INCOMPLETE_FILE).write_text(
                    "This run did not finish. What is here is what finished:\n"
                    + "".join(f"- {r}\n" for r in self._incomplete)
                )
                marked = True
            except OSError:  # a full disk: its name says it instead (a rename needs no space)
                (tmp / INCOMPLETE_FILE).unlink(missing_ok=True)
                marked = False
            if not marked or (self.target.exists() and any(self.target.iterdir())):
                # --overwrite asked to replace finished results with finished ones: an
                # unfinished run goes beside them instead of over them (and beside the target
                # too where INCOMPLETE could not be written: the name marks it)
                stamp = time.strftime("%Y%m%d-%H%M%S")
                target = self.target
                self.placed = target.parent / f"{target.name}.incomplete-{stamp}"
                k = 1
                while self.placed.exists():
                    k += 1
                    self.placed = target.parent / f"{target.name}.incomplete-{stamp}-{k}"
                os.replace(tmp, self.placed)
                return
        old = None
        target = self.target
        if target.exists():
            old = target.parent / f".{target.name}.old-{os.getpid()}-{secrets.token_hex(3)}"
            os.replace(target, old)
        os.replace(tmp, target)
        self.placed = self.path  # as given (a link still leads there)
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
    file or the new one, whole, or absent, never half-written. An ``OSError`` of the
    temporary file (a full disk) names ``path``, the file the user asked for."""
    path = Path(path)
    tmp = path.parent / f".{path.name}.tmp-{os.getpid()}-{secrets.token_hex(3)}"
    try:
        yield tmp
        os.replace(tmp, path)
    except OSError as exc:
        if exc.filename in (tmp, str(tmp)):
            exc.filename = str(path)
        raise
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
