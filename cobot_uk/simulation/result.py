"""What a run produces: a typed, preallocated log of every control step."""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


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

    def columns(self) -> dict[str, np.ndarray]:
        cols = {f"task_error[{i}:{u}]": self.error[:, i] for i, u in enumerate(self.units)}
        cols["residual"] = self.residual
        if len(self.residual_rows):
            cols.update({f"residual[{i}]": self.residual_rows[:, i]
                         for i in range(self.residual_rows.shape[1])})  # fmt: skip
        for name, arr in (("ee", self.position), ("ee_ref", self.reference)):
            if len(arr):
                for i, axis in enumerate("xyz"):
                    cols[f"{name}[{axis}]"] = arr[:, i]
        return cols


@dataclass
class RunResult:
    """Log of one controller on one scenario; arrays have one row per control step.

    ``time`` [s] (N,); ``q_ref``, ``qdot_ref`` (N, n) (empty for task-space constraints);
    ``q`` [rad], ``qdot`` [rad/s], ``tau_cmd`` commanded and ``tau`` delivered joint torque
    [N m], ``current`` q-axis current [A], ``current_ref`` its reference, ``voltage`` q-axis
    voltage [V], ``friction`` true friction torque [N m], all (N, n); ``diagnostics`` maps a
    controller signal name (``rho``, ``iota``, ...) to an (N, k) array; ``task`` the
    end-effector task's measurements (:class:`TaskLog`, ``None`` for joint tasks).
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
        )

    def columns(self) -> dict[str, np.ndarray]:
        """Flat named columns (one per joint / component) for CSV and NPZ files."""
        cols: dict[str, np.ndarray] = {"time": self.time}
        series = {
            "q_ref": self.q_ref,
            "qdot_ref": self.qdot_ref,
            "q": self.q,
            "qdot": self.qdot,
            "tau_cmd": self.tau_cmd,
            "tau": self.tau,
            "current": self.current,
            "current_ref": self.current_ref,
            "voltage": self.voltage,
            "friction": self.friction,
        }
        for key, arr in series.items():
            if len(arr):
                for j, name in enumerate(self.joint_names):
                    cols[f"{key}[{name}]"] = arr[:, j]
        for key, arr in self.diagnostics.items():
            for j in range(arr.shape[1]):
                cols[f"{key}[{j}]"] = arr[:, j]
        if self.task is not None:
            cols.update(self.task.columns())
        return cols

    def save_csv(self, path: str | Path) -> Path:
        path = Path(path)
        cols = self.columns()
        with path.open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(list(cols))
            w.writerows(np.column_stack(list(cols.values())).tolist())
        return path

    def save_npz(self, path: str | Path) -> Path:
        path = Path(path)
        np.savez_compressed(path, **self.columns(), completed=self.completed, message=self.message)
        return path
