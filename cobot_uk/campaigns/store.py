"""The finished runs of a campaign, one JSON line each, appended as they finish.

A run is keyed by a hash of what it ran: the plant's scenario, the controller, the gains it ran
with (the library's defaults included), the duration, the code's version (a hash of the
package's source) and the source of every module of the user's that the run imports (a
controller, a constraint factory named by import path: :func:`cobot_uk.imports.sources_digest`),
so that a resumed campaign redoes nothing that finished and never mixes in a run made by other
code (the library's or the user's), other gains or another plant.
Every append is one whole line, synced: a write that fails (a full disk) is cut back to the
lines before it, and a torn last line (a kill mid-write) is cut off before the next append or
when a campaign resumes (and said so). A line cut short anywhere else is ignored (and said so)
when the store is read back, and a run appended twice (two campaigns that wrote into one
folder at once) is read once: the first of its lines.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import json
import os
from pathlib import Path
from typing import Any

import numpy as np

import cobot_uk
from cobot_uk.data import models_dir

STORE_FILE = "runs.jsonl"


# parts of the package that do not change a run's numbers: the command lines, the viewer, the
# reports of a campaign
NOT_IN_VERSION = ("cli", "viewer", "campaigns/report.py")


@functools.cache
def code_version(models: Path | None = None) -> str:
    """The package version and a hash of what makes a run's numbers: the package's source
    files (all but :data:`NOT_IN_VERSION`), the module and arm data (``models/*.toml``) and
    the versions of MuJoCo, Pinocchio, example-robot-data and NumPy."""
    root = Path(cobot_uk.__file__).resolve().parent
    h = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        rel = path.relative_to(root).as_posix()
        if any(rel == part or rel.startswith(f"{part}/") for part in NOT_IN_VERSION):
            continue
        h.update(str(path.relative_to(root)).encode())
        h.update(path.read_bytes())
    models = models or models_dir()  # module and arm data: they make the plant too
    for path in sorted(models.glob("*.toml")) if models.is_dir() else []:
        h.update(path.name.encode())
        h.update(path.read_bytes())
    from importlib.metadata import PackageNotFoundError, version

    for dist in ("mujoco", "pin", "example-robot-data", "numpy"):
        with contextlib.suppress(PackageNotFoundError):
            h.update(f"{dist}={version(dist)}".encode())
    return f"{getattr(cobot_uk, '__version__', '0')}+{h.hexdigest()[:12]}"


def plain(obj: Any) -> Any:
    """``obj`` in the types JSON holds: NumPy arrays and scalars as lists and numbers, tuples
    as lists (a controller's gains as a record stores them)."""
    if isinstance(obj, np.ndarray):
        return plain(obj.tolist())
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, dict):
        return {str(k): plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [plain(v) for v in obj]
    return obj


def _canonical(obj: Any) -> Any:
    obj = plain(obj)
    if isinstance(obj, dict):
        return {k: _canonical(v) for k, v in sorted(obj.items())}
    if isinstance(obj, (list, tuple)):
        return [_canonical(v) for v in obj]
    if isinstance(obj, float):
        return repr(obj)
    return obj


def run_key(scenario_dict: dict, controller: str, gains: dict, duration_s: float,
            user_code: dict[str, str] | None = None) -> str:  # fmt: skip
    """The key of a run: ``gains`` are those it runs with (defaults included), ``user_code``
    maps each import path of the user's the run imports to the hash of its sources."""
    doc = {"scenario": scenario_dict, "controller": controller, "gains": gains,
           "duration_s": duration_s, "code": code_version()}  # fmt: skip
    if user_code:  # (absent, the key is that of a run of the library's own code alone)
        doc["user_code"] = dict(user_code)
    text = json.dumps(_canonical(doc), sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


class RunStore:
    """``runs.jsonl`` in a campaign folder: :meth:`done` keys, :meth:`append` a finished run."""

    def __init__(self, folder: Path):
        self.path = Path(folder) / STORE_FILE
        self.skipped_lines = 0  # lines cut short by a kill (ignored)
        self.repeated_lines = 0  # lines of a run already read (ignored: each run counts once)
        self.repaired_lines = 0  # torn last lines cut off the file (:meth:`repair`)

    def records(self) -> list[dict]:
        """The finished runs, one per key (the first line of each), in the order written."""
        if not self.path.exists():
            return []
        out, seen, self.skipped_lines, self.repeated_lines = [], set(), 0, 0
        with self.path.open() as fh:
            for line in fh:
                try:
                    rec = json.loads(line)
                except json.JSONDecodeError:  # a line cut by a kill
                    self.skipped_lines += 1
                    continue
                if isinstance(rec, dict) and isinstance(rec.get("key"), str):
                    if rec["key"] in seen:
                        self.repeated_lines += 1
                        continue
                    seen.add(rec["key"])
                    out.append(rec)
        return out

    def done(self) -> set[str]:
        return {r["key"] for r in self.records()}

    def repair(self) -> int:
        """Cut a torn last line (a write that a kill or a full disk cut short) off the file,
        so that it holds whole lines only; the number of lines cut (0 or 1), also counted in
        :attr:`repaired_lines`. Truncating needs no free space: it works on a full disk."""
        if not self.path.exists():
            return 0
        fd = os.open(self.path, os.O_RDWR)
        try:
            size = os.fstat(fd).st_size
            whole = _whole_lines_end(fd, size)
            if whole == size:
                return 0
            os.ftruncate(fd, whole)
            os.fsync(fd)
        finally:
            os.close(fd)
        self.repaired_lines += 1
        return 1

    def append(self, record: dict) -> None:
        """Append ``record`` as one whole line, synced to disk: a torn last line is cut off
        first (:meth:`repair`), and a write that fails (a full disk) is cut back to the lines
        before it, so the file never keeps half a line."""
        line = (json.dumps(record, allow_nan=False) + "\n").encode()
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.repair()
        fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
        try:
            start = os.fstat(fd).st_size
            try:
                view = memoryview(line)
                while view:
                    view = view[os.write(fd, view) :]
                os.fsync(fd)
            except OSError:
                with contextlib.suppress(OSError):
                    os.ftruncate(fd, start)  # back to the whole lines before it
                raise
        finally:
            os.close(fd)


def _whole_lines_end(fd: int, size: int, chunk: int = 1 << 16) -> int:
    """The size of the file ``fd`` (``size`` bytes) up to and with its last newline: what of it
    is whole lines (0 where it holds none)."""
    end = size
    while end > 0:
        start = max(0, end - chunk)
        block = os.pread(fd, end - start, start)
        k = block.rfind(b"\n")
        if k >= 0:
            return start + k + 1
        end = start
    return 0
