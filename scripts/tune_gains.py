#!/usr/bin/env python
"""Tune controllers by the same rule; print the gains or write them into the scenarios given.

python scripts/tune_gains.py [--controller A,B] [--write FILE ...] [--write-shipped]
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

try:
    from cobot_uk.cli.tune_gains import main
except KeyboardInterrupt:  # Ctrl-C while the library loads: the same one line as later
    print("\ninterrupted", file=sys.stderr)
    raise SystemExit(130) from None

if __name__ == "__main__":
    raise SystemExit(main())
