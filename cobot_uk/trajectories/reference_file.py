"""Recorded samples read from a file: CSV, NumPy ``.npz`` or Parquet, as named columns.

A file holds a ``time`` column [s] and named columns of samples, one row per sample:

- CSV: a header row naming the columns, then one row per sample; lines starting with ``#``
  and empty lines are skipped.
- ``.npz``: one 1-D array per column (``np.savez(path, time=..., panda_joint1=...)``), or the
  arrays ``q`` (N, n) with optional ``qdot``, ``qddot`` (N, n) and ``joints`` (n names; without
  it the columns are taken in the arm's joint order); an end-effector path's ``position`` (N, 3)
  is the columns ``x, y, z`` and ``quat`` (N, 4) the columns ``q0 .. q3`` (in the order
  ``task.quat_order``, w, x, y, z or x, y, z, w).
- Parquet (``.parquet``): a table of the same columns as the CSV; reading it needs pyarrow.

Every error is a :class:`ReferenceFileError` naming the file, the column and the first
offending row (rows count the samples from 1; a CSV's also give the line).
"""

from __future__ import annotations

import csv
import functools
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cobot_uk.errors import ScenarioError

SUFFIXES = (".csv", ".npz", ".parquet")
TIME = "time"
MAX_MEDIAN_INTERVAL_S = 5.0  # samples further apart than this (median): time not in seconds
ARRAYS = {"q": "", "qdot": "_vel", "qddot": "_acc"}  # .npz arrays -> column suffixes
# .npz arrays of an end-effector path -> their columns (the quaternion's in task.quat_order)
POSE_ARRAYS = {"position": ("x", "y", "z"), "quat": ("q0", "q1", "q2", "q3")}


class ReferenceFileError(ScenarioError):
    """A recorded reference file that cannot be used; ``path``, ``column`` and ``row`` (from 1,
    None where the whole file or column is at fault) say where."""

    def __init__(
        self,
        path,
        message: str,
        column: str | None = None,
        row: int | None = None,
        line: int | None = None,
    ):
        self.path, self.column, self.row = str(path), column, row
        where = [f"column {column!r}"] if column is not None else []
        if row is not None:
            where.append(f"row {row}" + (f" (line {line})" if line is not None else ""))
        super().__init__(f"{path}: {', '.join(where) + ': ' if where else ''}{message}")


@dataclass(frozen=True)
class Table:
    """A file's columns (each a float array (N,)), in the file's order; ``lines`` the CSV line
    of each row (None for other formats)."""

    path: str
    columns: dict[str, np.ndarray]
    lines: tuple[int, ...] | None = None

    @property
    def rows(self) -> int:
        return len(self.columns[TIME]) if TIME in self.columns else 0

    def error(self, message: str, column: str | None = None, index: int | None = None):
        """A :class:`ReferenceFileError` at row ``index`` (from 0) of ``column``."""
        line = None if index is None or self.lines is None else self.lines[index]
        return ReferenceFileError(
            self.path, message, column, None if index is None else index + 1, line
        )


def read_table(path: str | Path) -> Table:
    """The columns of ``path`` (cached while the file is unchanged), with its time checked:
    present, finite, strictly increasing, at least one row."""
    p = Path(path)
    try:
        stat = p.stat()
    except FileNotFoundError:
        raise ReferenceFileError(path, "no such reference file") from None
    except OSError as exc:
        raise ReferenceFileError(path, f"cannot read it: {exc.strerror or exc}") from exc
    if p.is_dir():
        raise ReferenceFileError(path, "is a directory, not a reference file")
    return _read(str(path), p.suffix.lower(), stat.st_mtime_ns, stat.st_size)


@functools.lru_cache(maxsize=16)
def _read(path: str, suffix: str, mtime_ns: int, size: int) -> Table:
    if suffix not in SUFFIXES:
        raise ReferenceFileError(
            path,
            f"unknown format {suffix or '(no suffix)'!r}; a reference file is "
            f"{', '.join(SUFFIXES)}",
        )
    if size == 0:
        raise ReferenceFileError(path, "the file is empty")
    table = {".csv": _csv, ".npz": _npz, ".parquet": _parquet}[suffix](path)
    check_time(table)
    return table


def _csv(path: str) -> Table:
    try:
        # utf-8-sig: Excel's "CSV UTF-8" and many Windows tools start the file with a BOM
        with open(path, newline="", encoding="utf-8-sig") as fh:
            records = [
                (k, row)
                for k, row in enumerate(csv.reader(fh), start=1)
                if row and not row[0].lstrip().startswith("#")
            ]
    except UnicodeDecodeError as exc:
        raise ReferenceFileError(path, f"not UTF-8 text (byte {exc.start})") from exc
    except (OSError, csv.Error) as exc:
        raise ReferenceFileError(path, f"cannot read it as CSV: {exc}") from exc
    if not records:
        raise ReferenceFileError(path, "the file is empty (no header, no samples)")
    header = [h.strip() for h in records[0][1]]
    _check_header(path, header)
    data = records[1:]
    if not data:
        raise ReferenceFileError(path, "the file has a header and no samples")
    values = np.empty((len(data), len(header)))
    for i, (line, row) in enumerate(data):
        if len(row) != len(header):
            raise ReferenceFileError(
                path,
                f"{len(row)} fields where the header names {len(header)}",
                row=i + 1,
                line=line,
            )
        for j, text in enumerate(row):
            try:
                values[i, j] = float(text)
            except ValueError:
                raise ReferenceFileError(
                    path, f"{text.strip()!r} is not a number", header[j], i + 1, line
                ) from None
    columns = {name: values[:, j].copy() for j, name in enumerate(header)}
    return Table(path, columns, tuple(line for line, _ in data))


def _check_header(path: str, header: list[str]) -> None:
    for j, name in enumerate(header):
        if not name:
            raise ReferenceFileError(path, f"the header's field {j + 1} is empty")
        try:
            float(name)
        except ValueError:
            continue
        raise ReferenceFileError(
            path,
            f"the first row ({', '.join(header[:3])}, ...) is numbers; the first row must "
            "be a header naming the columns (time and the joints)",
        )
    repeated = sorted({h for h in header if header.count(h) > 1})
    if repeated:
        raise ReferenceFileError(path, "the header names it more than once", repeated[0])


def _npz(path: str) -> Table:
    try:
        with np.load(path, allow_pickle=False) as npz:
            arrays = {k: npz[k] for k in npz.files}
    except (OSError, ValueError) as exc:
        raise ReferenceFileError(path, f"cannot read it as .npz: {exc}") from exc
    if not arrays:
        raise ReferenceFileError(path, "the file is empty (no arrays)")
    columns: dict[str, np.ndarray] = {}
    names = arrays.pop("joints", None)
    matrices = {k: arrays.pop(k) for k in list(arrays) if k in ARRAYS}
    for key, parts in POSE_ARRAYS.items():
        if key not in arrays:
            continue
        arr = arrays.pop(key)
        if arr.ndim != 2 or arr.shape[1] != len(parts):
            raise ReferenceFileError(
                path, f"must be 2-D (samples, {len(parts)}: {', '.join(parts)}), got shape "
                f"{arr.shape}", key)  # fmt: skip
        for j, name in enumerate(parts):
            if name in arrays:
                raise ReferenceFileError(path, f"is given twice, as an array and in {key!r}", name)
            columns[name] = _floats(path, key, arr[:, j])
    if names is not None and not matrices:
        raise ReferenceFileError(path, "'joints' names the columns of the array 'q'; there is none")
    for key, arr in arrays.items():
        if arr.ndim != 1:
            raise ReferenceFileError(
                path, f"must be 1-D (one value per sample), got shape {arr.shape}", key
            )
        columns[key] = _floats(path, key, arr)
    if matrices and "q" not in matrices:
        raise ReferenceFileError(path, f"{sorted(matrices)[0]!r} needs the positions 'q'")
    width = None
    for key, arr in matrices.items():
        if arr.ndim != 2:
            raise ReferenceFileError(
                path, f"must be 2-D (samples, joints), got shape {arr.shape}", key
            )
        width = arr.shape[1] if width is None else width
        if arr.shape[1] != width:
            raise ReferenceFileError(path, f"has {arr.shape[1]} columns where 'q' has {width}", key)
    if matrices:
        labels = [f"q[{j}]" for j in range(width)]
        if names is not None:
            labels = [str(x) for x in np.atleast_1d(names)]
            if len(labels) != width:
                raise ReferenceFileError(
                    path, f"names {len(labels)} joints where 'q' has {width} columns", "joints"
                )
        for key, arr in matrices.items():
            for j, label in enumerate(labels):
                columns[label + ARRAYS[key]] = _floats(path, key, arr[:, j])
    if TIME in columns:  # time first, as in a CSV
        columns = {TIME: columns.pop(TIME), **columns}
    return Table(path, columns)


def _floats(path: str, key: str, arr: np.ndarray) -> np.ndarray:
    if not (np.issubdtype(arr.dtype, np.number) or arr.dtype == bool) or np.iscomplexobj(arr):
        raise ReferenceFileError(path, f"must hold real numbers, got dtype {arr.dtype}", key)
    return np.array(arr, dtype=float)


def _parquet(path: str) -> Table:
    try:
        import pyarrow.parquet as pq
    except ImportError:
        raise ReferenceFileError(
            path,
            "reading Parquet needs pyarrow, which is not installed: pip install pyarrow "
            "(or pip install 'cobot_uk[parquet]'), or save the file as CSV or .npz",
        ) from None
    try:
        data = pq.read_table(path)
    except Exception as exc:  # pyarrow raises its own ArrowInvalid, OSError, ...
        raise ReferenceFileError(path, f"cannot read it as Parquet: {exc}") from exc
    columns = {}
    for name in data.column_names:
        col = data.column(name)
        try:
            columns[name] = _floats(path, name, col.to_numpy(zero_copy_only=False))
        except (TypeError, ValueError) as exc:
            raise ReferenceFileError(path, f"must hold numbers: {exc}", name) from exc
    if data.num_rows == 0:
        raise ReferenceFileError(path, "the file has columns and no samples")
    return Table(path, columns)


def check_time(table: Table) -> None:
    """``time`` present, finite and strictly increasing, with at least one sample."""
    if TIME not in table.columns:
        if f"{TIME}[s]" in table.columns:  # a run's log, its units in its columns' names
            raise table.error(
                f"no {TIME!r} column [s]: 'time[s]', 'q_ref[JOINT][rad]', ... are a run's log, "
                "not a reference; a reference names its columns time and the joints "
                "(panda_joint1, ...)"
            )
        raise table.error(
            f"no {TIME!r} column [s]; the columns are {', '.join(table.columns) or '(none)'}"
        )
    t = table.columns[TIME]
    if t.size == 0:
        raise table.error("the file has no samples", TIME)
    bad = np.flatnonzero(~np.isfinite(t))
    if bad.size:
        raise table.error(f"{t[bad[0]]} is not a finite time", TIME, int(bad[0]))
    steps = np.flatnonzero(np.diff(t) <= 0)
    if steps.size:
        k = int(steps[0]) + 1
        raise table.error(
            f"time {t[k]:.9g} s does not increase on the previous row's {t[k - 1]:.9g} s "
            "(time must be strictly increasing)",
            TIME,
            k,
        )
    gaps = np.diff(t)
    if gaps.size and np.median(gaps) > MAX_MEDIAN_INTERVAL_S:
        k = int(np.argmax(gaps > MAX_MEDIAN_INTERVAL_S)) + 1
        raise table.error(
            f"the samples are a median {np.median(gaps):.6g} s apart (this one "
            f"{gaps[k - 1]:.6g} s after the previous): the time looks like milliseconds, "
            "microseconds or nanoseconds; time is in seconds",
            TIME,
            k,
        )


def check_finite(table: Table, names) -> None:
    """Every value of the columns ``names`` finite; else the first bad row (of any of them)."""
    first = None
    for name in names:
        bad = np.flatnonzero(~np.isfinite(table.columns[name]))
        if bad.size and (first is None or bad[0] < first[1]):
            first = (name, int(bad[0]))
    if first is not None:
        name, k = first
        raise table.error(f"{table.columns[name][k]} is not a finite number", name, k)


def span(path: str | Path) -> float:
    """Time from the file's first sample to its last [s]."""
    t = read_table(path).columns[TIME]
    return float(t[-1] - t[0])


def first_beyond(values: np.ndarray, limit) -> int | None:
    """Index of the first row where ``|values| > limit`` (in any column), or None."""
    over = np.abs(values) > limit
    rows = np.flatnonzero(over.any(axis=1) if over.ndim > 1 else over)
    return None if rows.size == 0 else int(rows[0])


def looks_like_degrees(values: np.ndarray) -> int | None:
    """The first row whose angle is far outside +-2 pi (one more radian of slack)."""
    return first_beyond(values, 2.0 * math.pi + 1.0)
