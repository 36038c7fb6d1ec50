"""What a run produces: a typed, preallocated log of every control step.

:meth:`RunResult.table` is the log as a table, one column per joint or component, each named
with its unit in brackets: ``time[s]``, ``q[panda_joint1][rad]``, ``qdot[...][rad/s]``,
``tau[...][N m]``, ``current[...][A]``, ``voltage[...][V]``, a controller's signals
(``rho[0][rad/s]``, ``p3[0][N m]``; ``[-]`` where the unit is not known) and an end-effector
task's ``task_error[0][m]``, ``residual[m/s]``, ``ee[x][m]``. The CSV and Parquet logs and
:meth:`RunResult.to_frame` all write it.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cobot_uk.outputs.folder import replaced_atomically

# the unit of each joint series of a run (the table's column "NAME[JOINT][UNIT]")
UNITS = {
    "q_ref": "rad",
    "qdot_ref": "rad/s",
    "q": "rad",
    "qdot": "rad/s",
    "tau_cmd": "N m",
    "tau": "N m",
    "current": "A",
    "current_ref": "A",
    "voltage": "V",
    "friction": "N m",
}
UNKNOWN_UNIT = "-"  # a controller's signal whose unit it does not say
LOG_FORMATS = ("csv", "parquet")
PYARROW_INSTALL = "pip install pyarrow (or pip install 'cobot_uk[parquet]')"
PANDAS_INSTALL = "pip install pandas (or pip install 'cobot_uk[pandas]')"


def require_pyarrow():
    """``pyarrow`` and ``pyarrow.parquet``, or an ImportError saying how to install them."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise ImportError(
            f"writing Parquet needs pyarrow, which is not installed: {PYARROW_INSTALL}"
        ) from None
    return pa, pq


def rate_unit(units) -> str:
    """The unit of the rate of rows in ``units`` ("m" -> "m/s"; rows of mixed units: "-")."""
    kinds = set(units)
    return f"{kinds.pop()}/s" if len(kinds) == 1 else UNKNOWN_UNIT


@dataclass
class TaskLog:
    """What an end-effector task measured on the true state, one row per control step.

    ``units`` per constraint row ("m" or "rad"); ``error`` (N, m) the rows' error ``e``;
    ``residual`` (N,) ``||A qdot - b||`` with the task's own rates; ``position`` and
    ``reference`` (N, 3) the frame's position and the path's [m] (empty without a path);
    ``residual_rows`` (N, m) each row of ``A qdot - b`` of a constraint without error
    coordinates (empty for the others, whose ``error`` has a column per row).
    """

    units: tuple[str, ...]
    error: np.ndarray
    residual: np.ndarray
    position: np.ndarray
    reference: np.ndarray
    residual_rows: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))

    @classmethod
    def allocate(cls, units: tuple[str, ...], steps: int, has_path: bool,
                 residual_rows: int = 0) -> TaskLog:  # fmt: skip
        k = steps if has_path else 0
        return cls(tuple(units), np.zeros((steps, len(units))), np.zeros(steps),
                   np.zeros((k, 3)), np.zeros((k, 3)),
                   np.zeros((steps if residual_rows else 0, residual_rows)))  # fmt: skip

    def cut(self, steps: int) -> TaskLog:
        c = lambda a: a[:steps] if len(a) else a  # noqa: E731
        return TaskLog(self.units, c(self.error), c(self.residual), c(self.position),
                       c(self.reference), c(self.residual_rows))  # fmt: skip

    def series(self) -> list[tuple[str, str, str, np.ndarray]]:
        """(column name, table label, unit, values) of every measured column."""
        out = [(f"task_error[{i}:{u}]", f"task_error[{i}]", u, self.error[:, i])
               for i, u in enumerate(self.units)]  # fmt: skip
        out.append(("residual", "residual", rate_unit(self.units), self.residual))
        for i in range(self.residual_rows.shape[1] if len(self.residual_rows) else 0):
            unit = rate_unit(self.units[i : i + 1]) if i < len(self.units) else UNKNOWN_UNIT
            out.append((f"residual[{i}]", f"residual[{i}]", unit, self.residual_rows[:, i]))
        for name, arr in (("ee", self.position), ("ee_ref", self.reference)):
            if len(arr):
                for i, axis in enumerate("xyz"):
                    out.append((f"{name}[{axis}]", f"{name}[{axis}]", "m", arr[:, i]))
        return out

    def columns(self) -> dict[str, np.ndarray]:
        return {name: arr for name, _, _, arr in self.series()}


@dataclass
class RunResult:
    """Log of one controller on one scenario; arrays have one row per control step.

    ``time`` [s] (N,); ``q_ref``, ``qdot_ref`` (N, n) (empty for task-space constraints);
    ``q`` [rad], ``qdot`` [rad/s], ``tau_cmd`` commanded and ``tau`` delivered joint torque
    [N m], ``current`` q-axis current [A], ``current_ref`` its reference, ``voltage`` q-axis
    voltage [V], ``friction`` true friction torque [N m], all (N, n); ``diagnostics`` maps a
    controller signal name (``rho``, ``iota``, ...) to an (N, k) array, ``diagnostic_units``
    its unit (one, or one per component; ``"-"`` where not given); ``task`` the end-effector
    task's measurements (:class:`TaskLog`, ``None`` for joint tasks).
    """

    controller: str
    robot: str
    joint_names: tuple[str, ...]
    dt: float
    time: np.ndarray
    q_ref: np.ndarray
    qdot_ref: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    tau_cmd: np.ndarray
    tau: np.ndarray
    current: np.ndarray
    current_ref: np.ndarray
    voltage: np.ndarray
    friction: np.ndarray
    voltage_saturated: np.ndarray
    diagnostics: dict[str, np.ndarray] = field(default_factory=dict)
    completed: bool = True
    message: str = ""
    task: TaskLog | None = None
    diagnostic_units: dict[str, str | tuple[str, ...]] = field(default_factory=dict)

    @classmethod
    def allocate(
        cls,
        controller: str,
        robot: str,
        joint_names: tuple[str, ...],
        dt: float,
        steps: int,
        diagnostic_sizes: dict[str, int],
        has_reference: bool = True,
        diagnostic_units: dict[str, str | tuple[str, ...]] | None = None,
    ) -> RunResult:
        n = len(joint_names)
        z = lambda: np.zeros((steps, n))  # noqa: E731
        nref = steps if has_reference else 0
        return cls(
            controller=controller,
            robot=robot,
            joint_names=joint_names,
            dt=dt,
            time=np.arange(steps) * dt,
            q_ref=np.zeros((nref, n)),
            qdot_ref=np.zeros((nref, n)),
            q=z(),
            qdot=z(),
            tau_cmd=z(),
            tau=z(),
            current=z(),
            current_ref=z(),
            voltage=z(),
            friction=z(),
            voltage_saturated=np.zeros((steps, n), dtype=bool),
            diagnostics={k: np.zeros((steps, m)) for k, m in diagnostic_sizes.items()},
            diagnostic_units=dict(diagnostic_units or {}),
        )

    @property
    def steps(self) -> int:
        return len(self.time)

    @property
    def error(self) -> np.ndarray:
        """Tracking error ``q_ref - q`` [rad], (N, n)."""
        return self.q_ref - self.q

    def truncated(self, steps: int, message: str) -> RunResult:
        """The first ``steps`` rows, marked as not completed (a diverged run)."""
        cut = lambda a: a[:steps] if len(a) else a  # noqa: E731
        return RunResult(
            controller=self.controller,
            robot=self.robot,
            joint_names=self.joint_names,
            dt=self.dt,
            time=cut(self.time),
            q_ref=cut(self.q_ref),
            qdot_ref=cut(self.qdot_ref),
            q=cut(self.q),
            qdot=cut(self.qdot),
            tau_cmd=cut(self.tau_cmd),
            tau=cut(self.tau),
            current=cut(self.current),
            current_ref=cut(self.current_ref),
            voltage=cut(self.voltage),
            friction=cut(self.friction),
            voltage_saturated=cut(self.voltage_saturated),
            diagnostics={k: cut(a) for k, a in self.diagnostics.items()},
            completed=False,
            message=message,
            task=None if self.task is None else self.task.cut(steps),
            diagnostic_units=dict(self.diagnostic_units),
        )

    def series(self) -> list[tuple[str, str, str, np.ndarray]]:
        """(column name, table label, unit, values) of every logged column, in the log's
        order: time, the joint series, the controller's signals, the task's measurements."""
        out = [("time", "time", "s", self.time)]
        for key, unit in UNITS.items():
            arr = getattr(self, key)
            if len(arr):
                for j, name in enumerate(self.joint_names):
                    out.append((f"{key}[{name}]", f"{key}[{name}]", unit, arr[:, j]))
        for key, arr in self.diagnostics.items():
            units = self.diagnostic_units.get(key, UNKNOWN_UNIT)
            for j in range(arr.shape[1]):
                unit = units if isinstance(units, str) else units[j]
                out.append((f"{key}[{j}]", f"{key}[{j}]", unit, arr[:, j]))
        if self.task is not None:
            out += self.task.series()
        return out

    def columns(self) -> dict[str, np.ndarray]:
        """Flat named columns (one per joint / component), without units, for NPZ files."""
        return {name: arr for name, _, _, arr in self.series()}

    def table(self) -> dict[str, np.ndarray]:
        """The log as a table: each column (N,) named with its unit, ``time[s]``,
        ``q[panda_joint1][rad]``, ...: what the CSV and Parquet logs and :meth:`to_frame`
        hold."""
        return {f"{label}[{unit}]": arr for _, label, unit, arr in self.series()}

    def to_frame(self):
        """The log as a pandas DataFrame, the columns of :meth:`table` (needs pandas)."""
        try:
            import pandas as pd
        except ImportError:
            raise ImportError(
                f"RunResult.to_frame() needs pandas, which is not installed: {PANDAS_INSTALL}; "
                "RunResult.table() gives the same columns as a dict of arrays without it"
            ) from None
        return pd.DataFrame(self.table())

    def save(self, path: str | Path, fmt: str = "csv") -> Path:
        """The log written as ``fmt`` ("csv" or "parquet") to ``path``, whole or not at all
        (written beside it and renamed into place: a full disk leaves no cut log)."""
        if fmt not in LOG_FORMATS:
            raise ValueError(f"fmt must be one of {', '.join(LOG_FORMATS)}, got {fmt!r}")
        path = Path(path)
        with replaced_atomically(path) as tmp:
            self.save_csv(tmp) if fmt == "csv" else self.save_parquet(tmp)
        return path

    def save_csv(self, path: str | Path) -> Path:
        """The table (:meth:`table`) as CSV: a header of the columns' names with their units,
        then one row per control step."""
        path = Path(path)
        cols = self.table()
        with path.open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(list(cols))
            w.writerows(np.column_stack(list(cols.values())).tolist())
        return path

    def save_parquet(self, path: str | Path) -> Path:
        """The table (:meth:`table`) as Parquet (needs pyarrow), with the run's controller,
        robot, completion and message in the file's metadata."""
        pa, pq = require_pyarrow()
        path = Path(path)
        table = pa.table(self.table())
        meta = {"controller": self.controller, "robot": self.robot,
                "completed": str(self.completed).lower(), "message": self.message}  # fmt: skip
        table = table.replace_schema_metadata({f"cobot_uk.{k}": v for k, v in meta.items()})
        pq.write_table(table, path)
        return path

    def save_npz(self, path: str | Path) -> Path:
        path = Path(path)
        np.savez_compressed(path, **self.columns(), completed=self.completed, message=self.message)
        return path
