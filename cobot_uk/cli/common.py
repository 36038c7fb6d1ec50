"""What every command-line script shares: its exit statuses and how errors reach the user.

    0   done
    1   a run failed or diverged (its log is kept)
    2   bad input (a flag, a scenario file, module data, an output folder): one error line
        naming the field, before any output is made
    130 interrupted (Ctrl-C): one line; what had finished is kept

:func:`guarded` wraps a script's ``main`` so that no traceback reaches the user for any of
these, and so that every script says the same thing the same way.
"""

from __future__ import annotations

import argparse
import functools
import re
import sys
from collections.abc import Callable
from concurrent.futures.process import BrokenProcessPool

from cobot_uk.errors import CobotUKError
from cobot_uk.outputs.folder import deferred_interrupt

__all__ = ["EXIT_BAD_INPUT", "EXIT_FAILED", "EXIT_INTERRUPTED", "EXIT_OK", "EXIT_STATUS_HELP",
           "RunFailedError", "deferred_interrupt", "description", "error", "guarded",
           "positive_int"]  # fmt: skip

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130

EXIT_STATUS_HELP = (
    "exit status: 0 done, 1 a run failed or diverged (its log is kept), 2 bad input (one error "
    "naming the field, nothing written), 130 interrupted (what finished is kept)"
)


class RunFailedError(CobotUKError):
    """A run failed after its input was accepted (exit status 1)."""


def error(message: str | BaseException) -> None:
    """One line on stderr; an exception's notes (where it was raised) in brackets."""
    notes = getattr(message, "__notes__", None)
    text = str(message) + (f" ({'; '.join(notes)})" if notes else "")
    print(f"error: {text}", file=sys.stderr, flush=True)


def guarded(main: Callable[[list[str] | None], int]) -> Callable[[list[str] | None], int]:
    """``main`` with the exit statuses above: bad input (``CobotUKError``, an ``OSError`` on a
    named path) is 2, a :class:`RunFailedError` 1, Ctrl-C 130; each with one line on stderr."""

    @functools.wraps(main)
    def wrapper(argv: list[str] | None = None) -> int:
        try:
            return main(argv)
        except KeyboardInterrupt:
            print("\ninterrupted", file=sys.stderr, flush=True)
            return EXIT_INTERRUPTED
        except RunFailedError as exc:
            error(exc)
            return EXIT_FAILED
        except CobotUKError as exc:
            error(exc)
            return EXIT_BAD_INPUT
        except BrokenProcessPool as exc:
            error(f"a worker process died ({exc}); nothing of it could be kept")
            return EXIT_FAILED
        except OSError as exc:  # inputs are checked first: this is the system failing a run
            where = f"{exc.filename}: " if exc.filename else ""
            error(f"{where}{exc.strerror or exc} (the run could not write its results)")
            return EXIT_FAILED

    return wrapper


def positive_int(flag: str, *, minimum: int = 1):
    """An argparse type: an integer >= ``minimum``, the error naming ``flag``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{flag} must be an integer, got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"{flag} must be >= {minimum}, got {value}")
        return value

    return parse


def description(doc: str) -> str:
    """A command's ``--help`` description, from its module's docstring: the first line, without
    the script's name it starts with (``campaign.py``: ...), as ``cobot-uk COMMAND --help`` and
    the script's own ``--help`` both show it."""
    first = re.sub(r"^``[\w.-]+``:\s*", "", doc.strip().split("\n")[0])
    return first[:1].upper() + first[1:]
