#!/usr/bin/env python
"""A robustness campaign over sampled uncertain plants (see --help)."""

from _entry import launch

if __name__ == "__main__":
    launch("campaign")
