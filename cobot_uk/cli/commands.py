"""``cobot-uk COMMAND [ARGS ...]``: every command of the project behind one program.

``cobot-uk run`` is the main job (``scripts/run_arm.py``), ``cobot-uk campaign`` a robustness
campaign, and so on (:data:`COMMANDS`); ``python -m cobot_uk COMMAND`` is the same. Each command
is a module of :mod:`cobot_uk.cli` with a ``main(argv)``; this one only picks it, imports it
(a Ctrl-C while the libraries load exits 130 with one line, as one during the run does) and
passes it the rest of the command line. The ``scripts/*.py`` of a clone are thin wrappers of
the same modules (:func:`run_module`).
"""

from __future__ import annotations

import importlib
import os
import sys
from collections.abc import Callable
from typing import NamedTuple, NoReturn

from cobot_uk.cli.common import EXIT_BAD_INPUT, EXIT_INTERRUPTED, EXIT_OK, EXIT_STATUS_HELP


class Command(NamedTuple):
    module: str  # cobot_uk.cli.<module>.main runs it
    summary: str  # one line of ``cobot-uk --help``
    script: str  # its wrapper in a clone's scripts/


# The registry of subcommands, in the order --help lists them. A new command is a module of
# cobot_uk/cli with a main(argv) and one line here (tests/test_commands.py fails until every
# such module is listed), and a scripts/NAME.py of two lines if the clone should have one.
COMMANDS: dict[str, Command] = {
    "run": Command("run_arm", "simulate an arm under the controllers (the main job)", "run_arm.py"),
    "campaign": Command("campaign", "a robustness campaign over sampled uncertain plants",
                        "campaign.py"),
    "reproduce": Command("reproduce_paper", "the paper's comparison: figures, metrics and a "
                         "verdict per claim", "reproduce_paper.py"),
    "tune": Command("tune_gains", "tune controllers by the same rule; print or write the gains",
                    "tune_gains.py"),
    "fronts": Command("fronts", "accuracy-against-chattering fronts of every controller",
                      "fronts.py"),
    # "identify": a joint module's parameters from a recorded run, once cobot_uk/cli/identify.py
    # exists: Command("identify", "...", "identify.py")
    "bench": Command("bench", "cost per control step of each piece, real-time factors",
                     "bench.py"),
    "chattering": Command("chattering", "the current TV each source of roughness leaves",
                          "chattering.py"),
    "task-space": Command("task_space", "every end-effector task against every kind of "
                          "controller", "task_space.py"),
}  # fmt: skip


def usage(prog: str) -> str:
    from cobot_uk import __version__

    width = max(map(len, COMMANDS))
    lines = [
        f"usage: {prog} COMMAND [ARGS ...]",
        "",
        f"cobot_uk {__version__}: joint-module cobots under Udwadia-Kalaba adaptive robust "
        "control.",
        "",
        "commands:",
        *(f"  {name:{width}s}  {c.summary}" for name, c in COMMANDS.items()),
        "",
        f"'{prog} COMMAND --help' shows a command's flags; '{prog} --version' where the package "
        "and its data are.",
        EXIT_STATUS_HELP,
    ]
    return "\n".join(lines)


def run_module(module: str, argv: list[str] | None = None, prog: str | None = None) -> int:
    """``cobot_uk.cli.<module>.main(argv)``'s exit status; ``prog`` is the name its usage and
    errors show (default: the script's, ``sys.argv[0]``)."""
    try:
        main = importlib.import_module(f"cobot_uk.cli.{module}").main
    except KeyboardInterrupt:  # Ctrl-C while the libraries load: 130, no traceback
        print("\ninterrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    program = sys.argv[0]
    if prog is not None:
        sys.argv[0] = prog  # argparse's prog: 'cobot-uk run' where started as that
    try:
        return main(argv)
    finally:
        sys.argv[0] = program


def main(argv: list[str] | None = None, prog: str | None = None) -> int:
    """``cobot-uk COMMAND [ARGS ...]``: run COMMAND with the rest of the arguments."""
    argv = list(sys.argv[1:] if argv is None else argv)
    prog = prog or os.path.basename(sys.argv[0]) or "cobot-uk"
    if not argv:
        print(usage(prog), file=sys.stderr)
        return EXIT_BAD_INPUT
    name, rest = argv[0], argv[1:]
    if name in ("-h", "--help") or argv == ["help"]:
        print(usage(prog))
        return EXIT_OK
    if name in ("-V", "--version"):
        from cobot_uk import __version__, data

        print(f"cobot_uk {__version__} ({data.describe()})")
        return EXIT_OK
    if name == "help" and rest:  # 'cobot-uk help run' is 'cobot-uk run --help'
        name, rest = rest[0], ["--help"]
    if name not in COMMANDS:
        from cobot_uk.errors import UnknownNameError

        print(f"error: {UnknownNameError('command', name, list(COMMANDS))} ('{prog} --help' "
              "lists them)", file=sys.stderr)  # fmt: skip
        return EXIT_BAD_INPUT
    return run_module(COMMANDS[name].module, rest, prog=f"{prog} {name}")


def finish(call: Callable[[], int]) -> NoReturn:
    """End the process with ``call()``'s exit status (a ``SystemExit`` it raises, as argparse
    does for ``--help`` and its usage errors, gives its status too), through
    :func:`cobot_uk.cli.common.leave`: a Ctrl-C while the interpreter ends (a process pool's
    teardown) exits 130 with one line. The last call of every script and installed command."""
    from cobot_uk.cli.common import leave

    try:
        status = call()
    except SystemExit as exc:
        status = exc.code
    leave(status)


def entry() -> NoReturn:
    """The installed ``cobot-uk`` command: :func:`main`, ended by :func:`finish`."""
    finish(main)


def run_entry() -> NoReturn:
    """The installed ``cobot-uk-run`` command: the main job alone (``cobot-uk run``), ended by
    :func:`finish`."""
    finish(lambda: run_module("run_arm"))
