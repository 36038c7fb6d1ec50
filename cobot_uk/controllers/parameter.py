"""A searched gain: a name and a log-uniform range (what a controller class declares)."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Parameter:
    """A gain searched log-uniformly over ``[low, high]``; ``unset`` is the value in the range
    that stands for a library default of ``None`` (the tool not used)."""

    name: str
    low: float
    high: float
    unset: float | None = None

    def __post_init__(self) -> None:
        if not (0.0 < self.low < self.high and math.isfinite(self.high)):
            raise ValueError(f"parameter {self.name!r}: need 0 < low < high, got {self.low}, "
                             f"{self.high}")  # fmt: skip

    def to_unit(self, value: float) -> float:
        v = min(max(float(value), self.low), self.high)
        return (math.log(v) - math.log(self.low)) / (math.log(self.high) - math.log(self.low))

    def from_unit(self, u: float) -> float:
        u = min(max(float(u), 0.0), 1.0)
        return math.exp(math.log(self.low) + u * (math.log(self.high) - math.log(self.low)))
