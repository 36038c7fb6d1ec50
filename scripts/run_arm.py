#!/usr/bin/env python
"""Simulate a joint-module robot under the UK controller and baselines (see --help)."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cobot_uk.cli.run_arm import main

if __name__ == "__main__":
    raise SystemExit(main())
