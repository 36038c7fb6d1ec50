#!/usr/bin/env python
"""Tune every controller by the same rule and write the gains into the paper scenarios."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cobot_uk.cli.tune_gains import main

if __name__ == "__main__":
    raise SystemExit(main())
