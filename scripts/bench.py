#!/usr/bin/env python
"""Cost per control step of cobot_uk's pieces, in microseconds, and real-time factors."""

from _entry import launch

if __name__ == "__main__":
    launch("bench")
