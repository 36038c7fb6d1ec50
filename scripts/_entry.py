"""What every thin script shares: the project on the path, Ctrl-C while importing, exit status.

Each ``scripts/NAME.py`` is ``launch("NAME")``: it runs ``cobot_uk.cli.NAME.main``; a Ctrl-C
that arrives while the libraries load exits 130 with one line, as one during the run does.
"""

import importlib
import sys
from pathlib import Path


def launch(name: str) -> None:
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    try:
        main = importlib.import_module(f"cobot_uk.cli.{name}").main
    except KeyboardInterrupt:  # Ctrl-C while importing: exit status 130, no traceback
        print("\ninterrupted", file=sys.stderr)
        raise SystemExit(130) from None
    raise SystemExit(main())
