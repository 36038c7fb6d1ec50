#!/usr/bin/env python
"""A robustness campaign over sampled uncertain plants (see --help)."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

try:
    from cobot_uk.cli.campaign import main
except KeyboardInterrupt:  # Ctrl-C while importing: exit status 130, no traceback
    print("\ninterrupted", file=sys.stderr)
    raise SystemExit(130) from None

if __name__ == "__main__":
    raise SystemExit(main())
