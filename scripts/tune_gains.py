#!/usr/bin/env python
"""Tune controllers by the same rule; print the gains or write them into the scenarios given.

python scripts/tune_gains.py [--controller A,B] [--write FILE ...] [--write-shipped]
"""

from _entry import launch

if __name__ == "__main__":
    launch("tune_gains")
