"""The end-effector task measured on the true state, for the log and the metrics.

Controllers see the encoders; the log and the metrics see the truth. For an end-effector
task every controller, whichever way it follows the task (the rows themselves, or a joint
reference from inverse kinematics), is measured the same way: the rows' error ``e`` and
residual ``||A qdot - b|| = ||v + kappa e||`` of the task's own constraint, evaluated with a
kinematic model on the true ``(q, qdot)``.
"""

from __future__ import annotations

import numpy as np

from cobot_uk.constraints.base import Constraint, TaskSpaceConstraint
from cobot_uk.dynamics.model import KinematicModel
from cobot_uk.simulation.result import TaskLog


class TaskMeasurement:
    """Measures a task-space constraint's rows (error and residual), or any other constraint's
    residual ``A qdot - b`` alone (each row, and its norm), on a kinematic state of the true
    ``(q, qdot)``."""

    def __init__(self, constraint: Constraint, kinematics: KinematicModel, frame: str):
        self.constraint = constraint
        self.kinematics = kinematics
        self.frame = frame
        self.rows = isinstance(constraint, TaskSpaceConstraint)
        self.has_path = self.rows and constraint.reference_position(0.0) is not None

    def allocate(self, steps: int) -> TaskLog:
        units = self.constraint.units if self.rows else ()
        rows = 0 if self.rows else int(self.constraint.m)
        return TaskLog.allocate(units, steps, self.has_path, residual_rows=rows)

    def record(self, log: TaskLog, k: int, q: np.ndarray, qdot: np.ndarray, t: float) -> None:
        state = self.kinematics.update(q, qdot, t)
        if not self.rows:
            A, b, _ = self.constraint.evaluate(state, t)
            log.residual_rows[k] = A @ qdot - b
            log.residual[k] = float(np.linalg.norm(log.residual_rows[k]))
            return
        _, e, _, v, _ = self.constraint.task_terms(state, t)
        log.error[k] = e
        log.residual[k] = float(np.linalg.norm(v + self.constraint.kappa * e))
        if self.has_path:
            log.position[k] = state.frame(self.frame).p
            log.reference[k] = self.constraint.reference_position(t)
