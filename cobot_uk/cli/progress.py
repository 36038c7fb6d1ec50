"""A dependency-free progress bar on stderr."""

from __future__ import annotations

import sys
import time


class ProgressBar:
    """``bar(fraction)`` redraws ``label [#####.....] 42%``; plain lines when not a terminal."""

    def __init__(self, label: str, width: int = 30, stream=None):
        self.label = label
        self.width = width
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty()
        self.start = time.perf_counter()
        self._last = -1

    def __call__(self, fraction: float) -> None:
        pct = int(100 * min(max(fraction, 0.0), 1.0))
        if pct == self._last:
            return
        self._last = pct
        if self.tty:
            filled = int(self.width * pct / 100)
            bar = "#" * filled + "." * (self.width - filled)
            self.stream.write(f"\r{self.label:<12s} [{bar}] {pct:3d}%")
            if pct == 100:
                self.stream.write(f"  {time.perf_counter() - self.start:.2f} s\n")
            self.stream.flush()
        elif pct in (0, 100):
            state = "started" if pct == 0 else f"done in {time.perf_counter() - self.start:.2f} s"
            self.stream.write(f"{self.label}: {state}\n")
            self.stream.flush()
