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
offending row (rows count the samples from 1; a CSV's also give the line), the file's path and
the column each said once. An ``.npz`` is read as the zip of ``.npy`` arrays it is, never as a
pickle; a CSV is parsed row by row into one array of floats, its header checked in linear time
(200 000 columns at once); a file holding more than :data:`MAX_FILE_BYTES` of data is refused
before it is read (it is read whole into memory).
"""

from __future__ import annotations

import codecs
import csv
import functools
import math
import zipfile
import zlib
from array import array
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cobot_uk.errors import ScenarioError

SUFFIXES = (".csv", ".npz", ".parquet")
TIME = "time"
MAX_MEDIAN_INTERVAL_S = 5.0  # samples further apart than this (median): time not in seconds
MAX_FILE_BYTES = 256 * 2**20  # the most data a reference file may hold (it is read whole)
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
    if suffix == ".csv":
        check_size(path, size, "it holds")
    try:
        table = {".csv": _csv, ".npz": _npz, ".parquet": _parquet}[suffix](path)
    except OSError as exc:  # unreadable (permissions, an I/O error): the system's words, once
        raise ReferenceFileError(path, f"cannot read it: {exc.strerror or exc}") from exc
    check_time(table)
    check_lengths(table)
    return table


def check_size(path: str, nbytes: int, what: str) -> None:
    """Refuse a file whose data (``nbytes``: a CSV's text, the arrays of an .npz or a Parquet
    table, uncompressed) is beyond :data:`MAX_FILE_BYTES`: it is read whole into memory."""
    if nbytes > MAX_FILE_BYTES:
        raise ReferenceFileError(
            path,
            f"{what} {_size(nbytes)}; a reference file is read whole into memory, and holds at "
            f"most {_size(MAX_FILE_BYTES)} (1.5 to 2 million samples of 7 joints' positions "
            "and velocities: over an hour at 400 Hz): resample it or cut it into parts",
        )


def _size(nbytes: int) -> str:
    return f"{nbytes / 2**30:.3g} GiB" if nbytes >= 2**30 else f"{nbytes / 2**20:.3g} MiB"


def check_lengths(table: Table) -> None:
    """Every column as long as ``time`` (an .npz's arrays may differ)."""
    rows = table.rows
    for name, col in table.columns.items():
        if len(col) != rows:
            raise table.error(f"has {len(col)} samples where {TIME!r} has {rows}", name)


def _csv(path: str) -> Table:
    """The header's columns and one float per field, parsed row by row into one flat array
    (8 bytes a field, whatever the text holds)."""
    flat, lines, header = array("d"), array("q"), None
    try:
        # utf-8-sig: Excel's "CSV UTF-8" and many Windows tools start the file with a BOM
        with open(path, newline="", encoding="utf-8-sig") as fh:
            reader = csv.reader(fh)
            for row in reader:
                if not row or row[0].lstrip().startswith("#"):
                    continue
                if header is None:
                    header = [h.strip() for h in row]
                    _check_header(path, header)
                    continue
                if len(row) != len(header):
                    raise ReferenceFileError(
                        path, f"{len(row)} fields where the header names {len(header)}",
                        row=len(lines) + 1, line=reader.line_num)  # fmt: skip
                try:
                    flat.extend(map(float, row))
                except ValueError:
                    _not_a_number(path, header, row, len(lines) + 1, reader.line_num)
                lines.append(reader.line_num)
    except UnicodeDecodeError:
        raise _not_utf8(path) from None
    except csv.Error as exc:
        raise ReferenceFileError(path, f"cannot read it as CSV: {exc}") from exc
    if header is None:
        raise ReferenceFileError(path, "the file is empty (no header, no samples)")
    if not lines:
        raise ReferenceFileError(path, "the file has a header and no samples")
    values = np.frombuffer(flat, dtype=float).reshape(len(lines), len(header))
    columns = {name: values[:, j].copy() for j, name in enumerate(header)}
    return Table(path, columns, tuple(lines))


def _not_a_number(path: str, header: list[str], row: list[str], k: int, line: int):
    """Raise the error of the first field of ``row`` that is not a number."""
    for j, text in enumerate(row):
        try:
            float(text)
        except ValueError:
            shown = text.strip() if len(text.strip()) <= 40 else text.strip()[:37] + "..."
            raise ReferenceFileError(
                path, f"{shown!r} is not a number", header[j], k, line
            ) from None


def _not_utf8(path: str) -> ReferenceFileError:
    """Where a file that is not UTF-8 text first breaks it: its line and byte."""
    data = Path(path).read_bytes()
    try:
        data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        start = exc.start + (3 if data.startswith(codecs.BOM_UTF8) else 0)
        line = data.count(b"\n", 0, start) + 1
        return ReferenceFileError(
            path,
            f"not UTF-8 text: byte {start} (line {line}) is 0x{data[start]:02x}; save it as "
            "UTF-8 (in a spreadsheet: CSV UTF-8)",
        )
    return ReferenceFileError(path, "not UTF-8 text")


def repeated_names(names) -> tuple[str, list[int]] | None:
    """The first name of ``names`` seen a second time, with the positions (from 1) of every
    time ``names`` hold it; None where each is held once. Linear in the number of names (one
    hash a name; a header of 200 000 columns is checked at once)."""
    names = list(names)
    if len(set(names)) == len(names):  # the common case, at C speed
        return None
    first: dict[str, int] = {}
    for k, name in enumerate(names, start=1):
        if first.setdefault(name, k) != k:
            return name, [j for j, other in enumerate(names, start=1) if other == name]
    return None


def _check_names(path: str, names: list[str], what: tuple[str, str]) -> None:
    """Every column named, and named once; ``what`` says what holds the names, one and more
    (``("field", "fields")``)."""
    if not all(names):
        j = next(j for j, name in enumerate(names) if not name)
        raise ReferenceFileError(path, f"{what[0]} {j + 1} is empty: every column needs a name")
    repeated = repeated_names(names)
    if repeated is not None:
        name, where = repeated
        raise ReferenceFileError(
            path, f"named more than once ({what[1]} {', '.join(map(str, where))})", name
        )


_FLOAT_WORDS = {"nan", "inf", "infinity"}  # what float() reads that starts with a letter


def _numbers(names: list[str]) -> list[str]:
    """The names that read as numbers (a row of samples where a header should be); a name
    that starts with a letter is one only if it is nan, inf or infinity, so that a header of
    many columns is read at once (no exception raised and caught for each)."""
    suspects = [n for n in names if not n[:1].isalpha() or n.lower() in _FLOAT_WORDS]
    found = []
    for name in suspects:
        try:
            float(name)
        except ValueError:
            continue
        found.append(name)
    return found


def _check_header(path: str, header: list[str]) -> None:
    if _numbers(header):
        raise ReferenceFileError(
            path,
            f"the first row ({', '.join(header[:3])}, ...) is numbers; the first row must "
            "be a header naming the columns (time and the joints)",
        )
    _check_names(path, header, ("the header's field", "the header's fields"))


def _npz(path: str) -> Table:
    arrays = _npz_arrays(path)
    if not arrays:
        raise ReferenceFileError(path, "the file is empty (no arrays)")
    columns: dict[str, np.ndarray] = {}
    names = arrays.pop("joints", None)
    matrices = {k: arrays.pop(k) for k in list(arrays) if k in ARRAYS}
    time = arrays.get(TIME)
    samples = len(time) if time is not None and time.ndim == 1 else None
    for key, arr in [*matrices.items(), *((k, arrays[k]) for k in POSE_ARRAYS if k in arrays)]:
        if samples is not None and arr.ndim >= 1 and arr.shape[0] != samples:
            raise ReferenceFileError(
                path, f"has {arr.shape[0]} samples (rows) where 'time' has {samples}", key
            )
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
            names = np.atleast_1d(names)
            if names.dtype.kind not in "US" or names.ndim != 1:
                raise ReferenceFileError(
                    path, f"must be the {width} joints' names (strings, 1-D), got "
                    f"{names.dtype} of shape {names.shape}", "joints")  # fmt: skip
            labels = [x.decode("utf-8", "replace") if isinstance(x, bytes) else str(x)
                      for x in names.tolist()]  # fmt: skip
            if len(labels) != width:
                raise ReferenceFileError(
                    path, f"names {len(labels)} joints where 'q' has {width} columns", "joints"
                )
            _check_names(path, labels, ("the entry of 'joints'", "the entries of 'joints'"))
        for key, arr in matrices.items():
            for j, label in enumerate(labels):
                if label + ARRAYS[key] in columns:
                    raise ReferenceFileError(
                        path, f"is given twice, as an array and in {key!r}", label + ARRAYS[key]
                    )
                columns[label + ARRAYS[key]] = _floats(path, key, arr[:, j])
    if TIME in columns:  # time first, as in a CSV
        columns = {TIME: columns.pop(TIME), **columns}
    return Table(path, columns)


def _npz_arrays(path: str) -> dict[str, np.ndarray]:
    """The arrays of an .npz (a zip of .npy files, as ``np.savez`` writes it), by name; never a
    pickle (``allow_pickle=False``); every fault of the file an error naming it (and the
    array)."""
    with open(path, "rb") as fh:
        magic = fh.read(6)
    if magic == b"\x93NUMPY":
        raise ReferenceFileError(
            path, "is a .npy file (one array, as np.save writes it), not an .npz: save the "
            "columns by name, np.savez(path, time=..., panda_joint1=...), or the arrays "
            "time, q (samples, joints) and joints")  # fmt: skip
    if not magic.startswith(b"PK"):
        raise ReferenceFileError(
            path, "is not an .npz file (a zip of .npy arrays, as np.savez writes it)"
        )
    try:
        with zipfile.ZipFile(path) as archive:
            members = archive.infolist()
    except (OSError, zipfile.BadZipFile, ValueError) as exc:
        raise ReferenceFileError(
            path, f"cannot read it as .npz, the zip is damaged or cut short ({exc})"
        ) from exc
    names = [m.filename.removesuffix(".npy") for m in members]
    _check_names(path, names, ("the zip's member", "the zip's members"))
    check_size(path, sum(m.file_size for m in members), "its arrays hold")
    arrays = {}
    try:
        with np.load(path, allow_pickle=False) as npz:
            for name in npz.files:
                try:
                    arrays[name] = npz[name]
                except ValueError as exc:
                    if "allow_pickle" in str(exc):
                        raise ReferenceFileError(
                            path, "holds Python objects (an object array, read only by "
                            "unpickling it, which a reference file never is); save numbers",
                            name) from None  # fmt: skip
                    raise ReferenceFileError(path, f"cannot read the array: {exc}", name) from exc
                if not isinstance(arrays[name], np.ndarray):  # np.load gives a non-.npy's bytes
                    raise ReferenceFileError(
                        path, f"the zip's member {_member(name)!r} is not a .npy array (an .npz "
                        "holds only arrays, as np.savez writes them)")  # fmt: skip
    except ReferenceFileError:
        raise
    except (OSError, ValueError, EOFError, MemoryError, RuntimeError, NotImplementedError,
            zipfile.BadZipFile, zlib.error) as exc:  # fmt: skip
        raise ReferenceFileError(
            path, f"cannot read it as .npz, the zip is damaged or cut short ({exc})"
        ) from exc
    return arrays


def _member(name: str) -> str:
    """The zip member that ``np.load`` names ``name`` (it drops the suffix .npy)."""
    return name if "." in name else name + ".npy"


def _floats(path: str, key: str, arr: np.ndarray) -> np.ndarray:
    if not (np.issubdtype(arr.dtype, np.number) or arr.dtype == bool) or np.iscomplexobj(arr):
        raise ReferenceFileError(path, f"must hold real numbers, got dtype {arr.dtype}", key)
    return np.array(arr, dtype=float)


def _parquet(path: str) -> Table:
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise ReferenceFileError(
            path,
            "reading Parquet needs pyarrow, which is not installed: pip install pyarrow "
            "(or pip install 'cobot_uk[parquet]'), or save the file as CSV or .npz",
        ) from None
    try:
        meta = pq.ParquetFile(path).metadata
        names = list(meta.schema.names)
        _check_names(path, names, ("column", "columns"))
        check_size(path, sum(meta.row_group(k).total_byte_size for k in range(meta.num_row_groups)),
                   "its table holds")  # fmt: skip
        data = pq.read_table(path)
    except ReferenceFileError:
        raise
    except Exception as exc:  # pyarrow raises its own ArrowInvalid, OSError, ...
        # pyarrow's message names the file again: the error's first words already do
        text = str(exc).replace(f" '{path}'", "").replace(path, "the file")
        raise ReferenceFileError(path, f"cannot read it as Parquet: {text}") from exc
    columns = {}
    for name in data.column_names:
        col = data.column(name)
        kind = col.type
        if pa.types.is_decimal(kind):
            col = col.cast(pa.float64())
        elif not (pa.types.is_integer(kind) or pa.types.is_floating(kind)
                  or pa.types.is_boolean(kind)):  # fmt: skip
            hint = (
                " (a time stamp: give the time in seconds from the first sample, as numbers)"
                if pa.types.is_temporal(kind)
                else ""
            )
            raise ReferenceFileError(path, f"must hold real numbers, got {kind}{hint}", name)
        columns[name] = _floats(path, name, col.to_numpy(zero_copy_only=False))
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
