"""External disturbance torques applied by the plant (unknown to every controller)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cobot_uk import validation as v
from cobot_uk.errors import InvalidParameterError

KINDS = ("none", "constant", "sine", "step")
RANDOM = "random"


@dataclass(frozen=True)
class Disturbance:
    """Joint torque disturbance [N m]: ``none``, ``constant``, ``step`` (from ``start_s``) or
    ``sine`` (``amplitude sin(2 pi frequency_hz (t - start_s) + phase)``), applied to every joint
    alike or per joint (``amplitude`` a number or a list of n numbers).

    ``phase_deg = "random"`` asks the scenario to draw the sine's phase from its seed (see
    :func:`cobot_uk.scenario.build.plant_streams`); a plant is only built with a number.
    """

    kind: str = "none"
    amplitude: float | tuple[float, ...] = 0.0
    frequency_hz: float = 1.0
    start_s: float = 0.0
    phase_deg: float | str = 0.0

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise InvalidParameterError(
                f"disturbance.kind must be one of {', '.join(KINDS)}, got {self.kind!r}"
            )
        amp = self.amplitude
        if isinstance(amp, (list, tuple)):
            object.__setattr__(self, "amplitude", tuple(v.vector("disturbance.amplitude", amp)))
        else:
            v.real("disturbance.amplitude", amp)
        v.positive("disturbance.frequency_hz", self.frequency_hz)
        v.nonnegative("disturbance.start_s", self.start_s)
        if self.phase_deg != RANDOM:
            v.real("disturbance.phase_deg", self.phase_deg)

    @property
    def random_phase(self) -> bool:
        return self.phase_deg == RANDOM

    def amplitudes(self, n: int) -> np.ndarray:
        amp = self.amplitude
        if isinstance(amp, tuple):
            if len(amp) != n:
                raise InvalidParameterError(
                    f"disturbance.amplitude must have {n} entries, got {len(amp)}"
                )
            return np.array(amp)
        return np.full(n, float(amp))

    def scale(self, t: float) -> float:
        """Time profile multiplying the amplitudes at time ``t`` [s]."""
        if self.kind == "none" or t < self.start_s:
            return 0.0
        if self.kind == "sine":
            phase = math.radians(self.phase_deg)
            return math.sin(2.0 * math.pi * self.frequency_hz * (t - self.start_s) + phase)
        return 1.0
