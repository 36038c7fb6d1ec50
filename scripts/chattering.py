#!/usr/bin/env python
"""The current TV each source of roughness leaves, one switched off at a time."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cobot_uk.cli.chattering import main

if __name__ == "__main__":
    raise SystemExit(main())
