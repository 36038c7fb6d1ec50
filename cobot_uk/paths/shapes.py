"""The shipped path shapes: circle, line (back and forth) and figure eight, in any plane."""

from __future__ import annotations

import math

from cobot_uk import validation as v
from cobot_uk.paths.base import PeriodicPath


class CirclePath(PeriodicPath):
    """A circle of ``radius`` [m] about ``centre``, starting at ``centre + radius u``."""

    def __init__(self, centre, radius: float, plane="yz", period_s: float = 4.0, ramp_s=None):
        super().__init__(centre, plane, period_s, ramp_s)
        self.radius = v.positive("radius", radius)

    def shape(self, phi):
        r, c, s = self.radius, math.cos(phi), math.sin(phi)
        return (r * c, r * s), (-r * s, r * c), (-r * c, -r * s)


class LinePath(PeriodicPath):
    """Back and forth along ``u`` over a segment of ``length`` [m] centred on ``centre``:
    ``centre + (length / 2) sin(phi) u``."""

    def __init__(self, centre, length: float, plane="yz", period_s: float = 4.0, ramp_s=None):
        super().__init__(centre, plane, period_s, ramp_s)
        self.half = 0.5 * v.positive("length", length)

    def shape(self, phi):
        h, c, s = self.half, math.cos(phi), math.sin(phi)
        return (h * s, 0.0), (h * c, 0.0), (-h * s, 0.0)


class FigureEightPath(PeriodicPath):
    """A figure eight (Gerono's lemniscate) of half-width ``size`` [m]:
    ``centre + size (sin(phi) u + sin(phi) cos(phi) w)``, crossing itself at the centre."""

    def __init__(self, centre, size: float, plane="yz", period_s: float = 6.0, ramp_s=None):
        super().__init__(centre, plane, period_s, ramp_s)
        self.size = v.positive("size", size)

    def shape(self, phi):
        a, s, c = self.size, math.sin(phi), math.cos(phi)
        s2, c2 = math.sin(2 * phi), math.cos(2 * phi)
        return (a * s, 0.5 * a * s2), (a * c, a * c2), (-a * s, -2.0 * a * s2)
