#!/usr/bin/env python
"""Simulate a joint-module robot under the UK controller and baselines (see --help)."""

from _entry import launch

if __name__ == "__main__":
    launch("run_arm")
