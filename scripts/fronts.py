#!/usr/bin/env python
"""Accuracy-against-chattering fronts of every controller (same search, same budget)."""

from _entry import launch

if __name__ == "__main__":
    launch("fronts")
