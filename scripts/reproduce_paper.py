#!/usr/bin/env python
"""Reproduce the paper's single-joint comparison: figures, metrics and a verdict per claim."""

from _entry import launch

if __name__ == "__main__":
    launch("reproduce_paper")
