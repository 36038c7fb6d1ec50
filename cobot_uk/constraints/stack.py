"""Several constraints followed together: their rows stacked, at most one per joint."""

from __future__ import annotations

import numpy as np

from cobot_uk.constraints.base import TaskSpaceConstraint, TaskTerms
from cobot_uk.dynamics.model import RobotState
from cobot_uk.errors import InvalidParameterError


class Stack(TaskSpaceConstraint):
    """The rows of ``parts`` (task-space constraints on the same ``n`` joints), in order.

    ``m = sum of the parts' m`` must not exceed ``n``; rows that contradict each other (a
    point asked to be on two parallel planes) make ``A`` lose rank and are reported by the
    controller's singularity rule, not silently followed. ``posture``: see
    :class:`~cobot_uk.constraints.posture.Posture`.
    """

    def __init__(self, *parts: TaskSpaceConstraint, posture=None):
        if not parts:
            raise InvalidParameterError("a stack needs at least one constraint")
        n = parts[0].n
        for p in parts:
            if not isinstance(p, TaskSpaceConstraint):
                raise InvalidParameterError(
                    f"a stack holds task-space constraints, got {type(p).__name__}"
                )
            if p.n != n:
                raise InvalidParameterError(f"stacked constraints act on {n} joints, got {p.n}")
        m = sum(p.m for p in parts)
        if m > n:
            raise InvalidParameterError(
                f"a stack of {m} constraint rows on {n} joints: at most {n} can be followed "
                f"({', '.join(f'{type(p).__name__} ({p.m})' for p in parts)})"
            )
        kappa = np.concatenate([p.kappa for p in parts])
        units = tuple(u for p in parts for u in p.units)
        frames = tuple(dict.fromkeys(f for p in parts for f in p.frames))
        super().__init__(m, n, kappa, units, frames)
        self.parts = parts
        self.posture = posture
        self._slices = []
        start = 0
        for p in parts:
            self._slices.append(slice(start, start + p.m))
            start += p.m
        self._A = np.zeros((m, n))
        self._vec = [np.zeros(m) for _ in range(4)]

    def task_terms(self, state: RobotState, t: float) -> TaskTerms:
        e, edot, v, a = self._vec
        for part, sl in zip(self.parts, self._slices, strict=True):
            tt = part.task_terms(state, t)
            self._A[sl] = tt.A
            e[sl], edot[sl], v[sl], a[sl] = tt.e, tt.edot, tt.v, tt.a_ref
        return TaskTerms(self._A, e, edot, v, a)

    def reference_position(self, t: float) -> np.ndarray | None:
        """The first part's position reference, if it has one (for plots and the viewer)."""
        for p in self.parts:
            ref = p.reference_position(t)
            if ref is not None:
                return ref
        return None
