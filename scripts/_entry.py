"""What every thin script shares: the project on the path, then its command.

Each ``scripts/NAME.py`` is ``launch("NAME")``: it runs ``cobot_uk.cli.NAME.main`` through
:func:`cobot_uk.cli.commands.run_module` (what ``cobot-uk COMMAND`` runs too), so a Ctrl-C that
arrives while the libraries load exits 130 with one line, as one during the run does.
"""

import sys
from pathlib import Path


def launch(name: str) -> None:
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    try:
        from cobot_uk.cli.commands import finish, run_module
    except KeyboardInterrupt:  # Ctrl-C while importing: exit status 130, no traceback
        print("\ninterrupted", file=sys.stderr)
        raise SystemExit(130) from None
    finish(lambda: run_module(name))  # a Ctrl-C as the interpreter ends: 130, one line
