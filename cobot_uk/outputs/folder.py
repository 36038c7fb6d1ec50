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
    # renamed into place, lock released, whether the block raised or not
"""

from __future__ import annotations

import os
import secrets
import shutil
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


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


class FolderLock:
    """``.<name>.lock`` beside ``path`` while a run writes there: a second run is refused
    (naming the first's process); a lock whose process is gone is taken over."""

    def __init__(self, path: Path | str, flag: str = "--out"):
        self.path = Path(path)
        self.flag = flag
        self.lock = self.path.parent / f".{self.path.name}.lock"
        self._locked = False

    def __enter__(self) -> FolderLock:
        try:
            return self._take()
        except OSError as exc:  # a place that cannot be written, whoever runs
            raise ScenarioError(
                f"{self.flag} {self.path}: cannot write there ({exc.strerror or exc})"
            ) from exc

    def _take(self) -> FolderLock:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        for _ in range(2):
            try:
                fd = os.open(self.lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                try:
                    pid = int(self.lock.read_text().strip() or 0)
                except (OSError, ValueError):
                    pid = 0
                if pid and _alive(pid):
                    raise ScenarioError(
                        f"{self.flag} {self.path}: another run (process {pid}) is writing "
                        f"there (lock {self.lock}); wait for it or choose another folder"
                    ) from None
                self.lock.unlink(missing_ok=True)  # a stale lock: its process is gone
                continue
            with os.fdopen(fd, "w") as fh:
                fh.write(f"{os.getpid()}\n")
            self._locked = True
            return self
        raise ScenarioError(f"{self.flag} {self.path}: cannot take the lock {self.lock}")

    def __exit__(self, *exc) -> None:
        if self._locked:
            self.lock.unlink(missing_ok=True)
            self._locked = False


class OutputFolder:
    """A target folder written through a temporary one; see the module's docstring."""

    def __init__(self, path: Path | str, *, overwrite: bool = False, flag: str = "--out"):
        self.path = check_target(path, overwrite=overwrite, flag=flag)
        self.overwrite = overwrite
        self.flag = flag
        self.tmp: Path | None = None
        self.lock = self.path.parent / f".{self.path.name}.lock"
        self._incomplete: list[str] = []
        self._locked = False

    def incomplete(self, reason: str) -> None:
        """Mark the run as not finished, saying why (written to ``INCOMPLETE``)."""
        self._incomplete.append(reason)

    @property
    def is_incomplete(self) -> bool:
        return bool(self._incomplete)

    def _take_lock(self) -> None:
        self._lock = FolderLock(self.path, self.flag).__enter__()
        self._locked = True

    def __enter__(self) -> Path:
        self._take_lock()
        try:
            # re-checked under the lock: another run may have filled it meanwhile
            check_target(self.path, overwrite=self.overwrite, flag=self.flag)
            name = f".{self.path.name}.tmp-{os.getpid()}-{secrets.token_hex(3)}"
            self.tmp = self.path.parent / name
            try:
                self.tmp.mkdir()
            except OSError as exc:
                raise ScenarioError(
                    f"{self.flag} {self.path}: cannot write there ({exc.strerror or exc})"
                ) from exc
        except BaseException:
            self._release()
            raise
        return self.tmp

    def __exit__(self, exc_type, exc, tb) -> None:
        try:
            if exc_type is not None and not self._incomplete:
                why = "interrupted (Ctrl-C)" if issubclass(exc_type, KeyboardInterrupt) else (
                    f"stopped by {exc_type.__name__}: {exc}")  # fmt: skip
                self._incomplete.append(why)
            self._commit()
        finally:
            self._release()

    def _commit(self) -> None:
        tmp = self.tmp
        if tmp is None or not tmp.exists():
            return
        if self._incomplete:
            (tmp / INCOMPLETE_FILE).write_text(
                "This run did not finish. What is here is what finished:\n"
                + "".join(f"- {r}\n" for r in self._incomplete)
            )
        old = None
        if self.path.exists():
            old = self.path.parent / f".{self.path.name}.old-{os.getpid()}-{secrets.token_hex(3)}"
            os.replace(self.path, old)
        os.replace(tmp, self.path)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)

    def _release(self) -> None:
        if self._locked:
            self._lock.__exit__(None, None, None)
            self._locked = False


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


def write_text_atomic(path: Path | str, text: str) -> Path:
    """Write ``text`` to a temporary file beside ``path`` and rename it into place: the file is
    either the old one or the new one, never half of each."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.parent / f".{path.name}.tmp-{os.getpid()}-{secrets.token_hex(3)}"
    try:
        tmp.write_text(text)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path
