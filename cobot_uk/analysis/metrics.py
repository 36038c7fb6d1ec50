"""Tracking metrics of a run, as a typed value and in the ``metrics.json`` schema.

Definitions (joint tasks, errors in degrees, over all joints and control steps):

* ``rms_error``: root mean square of ``q_ref - q``;
* ``max_error``: largest ``|q_ref - q|``;
* ``steady_error``: largest ``|q_ref - q|`` over the last 25 % of the run;
* ``rms_current_A``: root mean square of the q-axis current;
* ``current_tv_A_per_s``: total variation of the q-axis current, ``sum_k |i_k+1 - i_k|``,
  per second of run, averaged over joints (a chattering measure);
* step tasks also get ``rise_time_s`` (10 % to 90 % of the step, slowest joint),
  ``settling_time_s`` (last time the error leaves a 2 % band, slowest joint) and
  ``overshoot_pct`` (largest overshoot beyond the target, % of the step). A time never
  reached (a joint that never rises to 90 % of its step, or is still outside the band at the
  end of the run) is infinite in :class:`StepMetrics`; in ``metrics.json`` (and every other
  JSON file, strict JSON has no ``Infinity``) it is ``null`` and its key is listed in
  ``not_reached``: ``"rise_time_s": null, "not_reached": ["rise_time_s"]``.

End-effector tasks (a run with a :class:`~cobot_uk.simulation.result.TaskLog`) are measured on
their rows instead: ``rms_error`` / ``max_error`` / ``steady_error`` of the position error's
norm in millimetres (every row in metres; for a constraint with no error coordinates, of its
residual ``||A qdot - b||`` in its own units), ``per_joint_*`` per row (mm or deg), and in
``extra`` the orientation error's norm in degrees (``orientation_rms_deg``, ``_max_deg``,
``_steady_deg``, where the task has orientation rows), the residual ``||A qdot - b||``
(``residual_rms``, ``residual_max``) and, where the controller logs it, the smallest singular
value of ``A Mbar^-1/2`` over the run (``sigma_min``).
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field

import numpy as np

from cobot_uk.simulation.result import RunResult


@dataclass(frozen=True)
class StepMetrics:
    rise_time_s: float
    settling_time_s: float
    overshoot_pct: float


@dataclass(frozen=True)
class TrackingMetrics:
    rms_error: float
    max_error: float
    steady_error: float
    rms_current_A: float
    current_tv_A_per_s: float
    per_joint_rms_error: tuple[float, ...]
    per_joint_max_error: tuple[float, ...]
    completed: bool = True
    duration_s: float = 0.0
    step: StepMetrics | None = None
    extra: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict:
        d = asdict(self)
        step = d.pop("step")
        if step is not None:
            never = [k for k, v in step.items() if v == math.inf]  # not reached: null, listed
            d.update({k: None if k in never else v for k, v in step.items()})
            if never:
                d["not_reached"] = never
        d.update(d.pop("extra"))
        return d


def _finite(x: float) -> float:
    return float(x) if math.isfinite(x) else float("nan")


def step_metrics(result: RunResult, start: np.ndarray, target: np.ndarray) -> StepMetrics:
    """Rise time, settling time (2 % band) and overshoot of a step from ``start`` to ``target``."""
    t, q = result.time, result.q
    span = target - start
    rise, settle, over = [], [], []
    for j in range(q.shape[1]):
        if abs(span[j]) < 1e-12:
            continue
        frac = (q[:, j] - start[j]) / span[j]  # 0 at start, 1 at target
        i10 = np.flatnonzero(frac >= 0.1)
        i90 = np.flatnonzero(frac >= 0.9)
        rise.append(t[i90[0]] - t[i10[0]] if len(i10) and len(i90) else math.inf)
        outside = np.flatnonzero(np.abs(1.0 - frac) > 0.02)
        if len(outside) == 0:
            settle.append(0.0)
        elif outside[-1] == len(t) - 1:
            settle.append(math.inf)
        else:
            settle.append(t[outside[-1] + 1])
        over.append(max(0.0, float(frac.max()) - 1.0) * 100.0)
    return StepMetrics(
        rise_time_s=max(rise) if rise else 0.0,
        settling_time_s=max(settle) if settle else 0.0,
        overshoot_pct=max(over) if over else 0.0,
    )


def _norm_stats(x: np.ndarray) -> tuple[float, float, float]:
    """rms, max and steady (max over the last 25 %) of a series of error norms."""
    tail = x[math.floor(0.75 * len(x)) :]
    return (_finite(np.sqrt(np.mean(x**2))), _finite(x.max()), _finite(tail.max()))


def task_metrics(result: RunResult) -> TrackingMetrics:
    """Metrics of an end-effector run, on the rows measured on the true state (module doc)."""
    log = result.task
    units = np.array(log.units, dtype=object)
    n_steps = len(log.error)
    duration = n_steps * result.dt
    cur = result.current
    tv = np.abs(np.diff(cur, axis=0)).sum(axis=0) / duration if n_steps > 1 else np.zeros(1)
    pos, rot = units == "m", units == "rad"
    scale = np.where(pos, 1e3, 180.0 / math.pi)  # rows in mm and deg
    rows = log.error * scale
    nan3 = (float("nan"),) * 3
    p = _norm_stats(np.linalg.norm(rows[:, pos], axis=1)) if pos.any() and n_steps else nan3
    if not len(units) and n_steps:  # a constraint with no error coordinates: its residual
        p = _norm_stats(log.residual)
    extra: dict[str, float] = {}
    if rot.any() and n_steps:
        o = _norm_stats(np.linalg.norm(rows[:, rot], axis=1))
        extra.update(
            orientation_rms_deg=o[0], orientation_max_deg=o[1], orientation_steady_deg=o[2]
        )
    if n_steps:
        extra.update(residual_rms=_finite(np.sqrt(np.mean(log.residual**2))),
                     residual_max=_finite(log.residual.max()))  # fmt: skip
    sigma = result.diagnostics.get("sigma_min")
    if sigma is not None and np.isfinite(sigma).any():
        extra["sigma_min"] = float(np.nanmin(sigma))
    return TrackingMetrics(
        rms_error=p[0],
        max_error=p[1],
        steady_error=p[2],
        rms_current_A=_finite(np.sqrt(np.mean(cur**2))) if n_steps else float("nan"),
        current_tv_A_per_s=_finite(float(np.mean(tv))),
        per_joint_rms_error=tuple(float(x) for x in np.sqrt(np.mean(rows**2, axis=0)))
        if n_steps
        else (float("nan"),) * len(units),
        per_joint_max_error=tuple(float(x) for x in np.abs(rows).max(axis=0))
        if n_steps
        else (float("nan"),) * len(units),  # a run stopped before its first step finished
        completed=result.completed,
        duration_s=float(duration),
        extra=extra,
    )


def joint_limit_margin(result: RunResult, lower, upper) -> tuple[str, float]:
    """The joint that came closest to a limit over the run, and how close [deg]."""
    q = result.q
    if not len(q):  # a run stopped before its first step finished
        return "", float("nan")
    margin = np.minimum(q - np.asarray(lower), np.asarray(upper) - q).min(axis=0)
    j = int(np.argmin(margin))
    return result.joint_names[j], float(np.rad2deg(margin[j]))


TASK_UNITS = {"position": "mm", "orientation": "deg", "residual": "m/s or rad/s (SI)"}
# a constraint with no error coordinates is measured by its residual alone
RESIDUAL_UNITS = {"residual": "SI (A qdot - b)"}


def metrics_unit(result: RunResult):
    """The unit entry of a run's metrics: "deg" (joint task), :data:`TASK_UNITS` (rows with
    error coordinates) or :data:`RESIDUAL_UNITS` (a constraint measured by its residual)."""
    if result.task is None:
        return "deg"
    return TASK_UNITS if len(result.task.units) else RESIDUAL_UNITS


def tracking_metrics(
    result: RunResult,
    *,
    unit: str = "deg",
    step: tuple[np.ndarray, np.ndarray] | None = None,
) -> TrackingMetrics:
    """Metrics of a run; ``step=(start, target)`` adds the step metrics. End-effector runs are
    measured on their task's rows (:func:`task_metrics`)."""
    if result.task is not None:
        return task_metrics(result)
    if not len(result.q_ref) and len(result.time):
        from cobot_uk.errors import InvalidParameterError

        raise InvalidParameterError(
            f"run of {result.controller!r} has neither a joint reference nor a measured task: "
            "build it with build_simulation (which measures every task) to get metrics"
        )
    scale = 180.0 / math.pi if unit == "deg" else 1.0
    e = result.error * scale
    n_steps = len(e)
    tail = e[math.floor(0.75 * n_steps) :] if n_steps else e
    duration = n_steps * result.dt
    cur = result.current
    tv = np.abs(np.diff(cur, axis=0)).sum(axis=0) / duration if n_steps > 1 else np.zeros(1)
    nan_joints = (float("nan"),) * e.shape[1]
    per_rms = tuple(float(x) for x in np.sqrt(np.mean(e**2, axis=0))) if n_steps else nan_joints
    per_max = tuple(float(x) for x in np.abs(e).max(axis=0)) if n_steps else nan_joints
    return TrackingMetrics(
        rms_error=_finite(np.sqrt(np.mean(e**2))) if n_steps else float("nan"),
        max_error=_finite(np.abs(e).max()) if n_steps else float("nan"),
        steady_error=_finite(np.abs(tail).max()) if n_steps else float("nan"),
        rms_current_A=_finite(np.sqrt(np.mean(cur**2))) if n_steps else float("nan"),
        current_tv_A_per_s=_finite(float(np.mean(tv))),
        per_joint_rms_error=per_rms,
        per_joint_max_error=per_max,
        completed=result.completed,
        duration_s=float(duration),
        step=step_metrics(result, *step) if step is not None and n_steps else None,
    )


def metrics_document(
    robot: str, task: str, metrics: dict[str, TrackingMetrics], unit: str | dict = "deg", **extra
) -> dict:
    """The ``metrics.json`` schema: ``{"robot", "task", "unit", "controllers": {NAME: {...}}}``."""
    doc = {"robot": robot, "task": task, "unit": unit}
    doc.update(extra)
    doc["controllers"] = {name: m.to_dict() for name, m in metrics.items()}
    return doc


def json_text(doc, indent: int | None = 2) -> str:
    """``doc`` as strict JSON text (never ``NaN`` nor ``Infinity``, which JSON has not):
    numpy values and dataclasses by :func:`json_default`, a missing number (a non-finite
    float: a metric of a run with no step) as ``null``, never a stand-in zero. The one form in
    which the package writes a JSON file (``indent=None``: one line, a ``.jsonl`` record)."""

    def clean(x):
        if isinstance(x, dict):
            return {k: clean(v) for k, v in x.items()}
        if isinstance(x, (list, tuple)):
            return [clean(v) for v in x]
        if isinstance(x, float) and not math.isfinite(x):
            return None
        return x

    plain = json.loads(json.dumps(doc, default=json_default))  # (numpy and tuples as JSON's)
    return json.dumps(clean(plain), indent=indent, allow_nan=False)


def json_default(obj):
    """``json.dumps(default=...)`` for numpy values, tuples and dataclasses in results."""
    from dataclasses import asdict, is_dataclass

    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer, np.bool_)):
        return obj.item()
    if isinstance(obj, tuple):
        return list(obj)
    if is_dataclass(obj):
        return asdict(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")
