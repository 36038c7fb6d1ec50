#!/usr/bin/env python
"""Every end-effector task against every kind of controller, as one table."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cobot_uk.cli.task_space import main

if __name__ == "__main__":
    raise SystemExit(main())
