#!/usr/bin/env python
"""The current TV each source of roughness leaves, one switched off at a time."""

from _entry import launch

if __name__ == "__main__":
    launch("chattering")
