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

import _thread
import argparse
import contextlib
import functools
import os
import re
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator
from concurrent.futures.process import BrokenProcessPool
from typing import NoReturn

from cobot_uk import validation
from cobot_uk.errors import CobotUKError, ControllerError, ScenarioError, one_line, raised_at
from cobot_uk.outputs.folder import deferred_interrupt

__all__ = ["EXIT_BAD_INPUT", "EXIT_FAILED", "EXIT_INTERRUPTED", "EXIT_OK", "EXIT_STATUS_HELP",
           "RunFailedError", "deferred_interrupt", "description", "error", "guarded",
           "interrupts_not_lost", "leave", "name_list", "positive_int", "seed_int"]  # fmt: skip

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


def error(message: str | BaseException, notes_of: BaseException | None = None) -> None:
    """One line on stderr; an exception's notes (where it was raised, where what finished
    is) in brackets: ``message``'s, or ``notes_of``'s where the line is written for it."""
    notes = getattr(message if notes_of is None else notes_of, "__notes__", None)
    text = str(message) + (f" ({'; '.join(notes)})" if notes else "")
    print(f"error: {text}", file=sys.stderr, flush=True)


def guarded(main: Callable[[list[str] | None], int]) -> Callable[[list[str] | None], int]:
    """``main`` with the exit statuses above: bad input (``CobotUKError``, an ``OSError`` on a
    named path) is 2, a :class:`RunFailedError` or a controller's own error
    (:class:`~cobot_uk.errors.ControllerError`) 1, Ctrl-C 130; each with one line on stderr.
    Any other exception (a bug, of cobot_uk or of code it calls) is 1 too, its one line naming
    the exception and where it was raised: never a traceback. A Ctrl-C that lands where Python
    cannot raise it (see :func:`interrupts_not_lost`) still stops ``main``."""

    @functools.wraps(main)
    def wrapper(argv: list[str] | None = None) -> int:
        try:
            with interrupts_not_lost():
                return _statuses(main, argv)
        except KeyboardInterrupt:  # one delivered again just as main ended
            print("\ninterrupted", file=sys.stderr, flush=True)
            return EXIT_INTERRUPTED

    return wrapper


class InterruptSaid(KeyboardInterrupt):
    """Ctrl-C, whose line the command has printed already (what it kept, how to go on): the
    exit status 130 without a second line "interrupted"."""


def _statuses(main: Callable[[list[str] | None], int], argv: list[str] | None) -> int:
    try:
        return main(argv)
    except InterruptSaid:
        return EXIT_INTERRUPTED
    except KeyboardInterrupt:
        print("\ninterrupted", file=sys.stderr, flush=True)
        return EXIT_INTERRUPTED
    except (RunFailedError, ControllerError) as exc:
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
        error(f"{where}{exc.strerror or exc} (the run could not write its results)", exc)
        return EXIT_FAILED
    except Exception as exc:  # nobody foresaw it: still one line, the exception named
        error(f"{one_line(exc)} (unexpected: raised at "
              f"{raised_at(exc) or 'an unknown place'}; please report it with the command "
              "that gave it)")  # fmt: skip
        return EXIT_FAILED


def leave(status: int | str | None) -> NoReturn:
    """End the process with ``status``, a command's once its ``main`` returned (a script's or
    the ``cobot-uk`` command's last call; never in a process that goes on). A Ctrl-C from then
    on comes while the interpreter ends (a process pool's threads joined, the atexit
    callbacks), where Python would print "Exception ignored ... KeyboardInterrupt" with a
    traceback and exit with ``status``, 0 too: here it exits 130 with one line, what the
    command wrote being whole. Where Ctrl-C is ignored (nohup) it stays so."""

    def late(signum, frame) -> None:
        with contextlib.suppress(Exception):
            sys.stdout.flush()
        print("\ninterrupted (after the command had finished: what it wrote is whole)",
              file=sys.stderr, flush=True)  # fmt: skip
        os._exit(EXIT_INTERRUPTED)

    if (threading.current_thread() is threading.main_thread()
            and signal.getsignal(signal.SIGINT) is not signal.SIG_IGN):  # fmt: skip
        signal.signal(signal.SIGINT, late)
    raise SystemExit(status)


@contextlib.contextmanager
def interrupts_not_lost(poll_s: float = 0.02) -> Iterator[None]:
    """Ctrl-C delivered again where it landed in code that cannot raise it.

    Python raises Ctrl-C's ``KeyboardInterrupt`` in whatever code runs when it comes; where
    that is a finalizer (``__del__``, a weakref callback: a process pool shutting down) or a
    ctypes callback (numba compiling its kernels), Python prints "Exception ignored ...
    KeyboardInterrupt" with a traceback and goes on, as if there had been no Ctrl-C: the run
    finishes and exits 0 with a traceback. Here such an interrupt prints nothing and is
    delivered again within ``poll_s`` [s], in the code that runs then (again, until it lands
    where it is raised). Other ignored exceptions are printed as before. Main thread only.

    The hook only sets a flag (no call after it: nothing there can be interrupted again); a
    thread that looks at the flag every ``poll_s`` delivers the interrupt again, once the
    main thread has left the code that swallowed it. On leaving, the thread is stopped under
    a lock (it cannot deliver one after the block has ended), and an interrupt swallowed in
    the block's last ``poll_s`` is raised there.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = sys.unraisablehook
    lost, active, turn = [False], [True], threading.Lock()

    def hook(unraisable) -> None:
        kind = unraisable.exc_type
        if isinstance(kind, type) and issubclass(kind, KeyboardInterrupt):
            lost[0] = True
            return
        previous(unraisable)

    def deliver_again() -> None:
        while active[0]:
            time.sleep(poll_s)
            with turn:  # not while the block is left: delivered in it, or not at all
                if lost[0] and active[0]:
                    lost[0] = False
                    _thread.interrupt_main()  # raised in the block (its finally at the latest)

    watcher = threading.Thread(target=deliver_again, name="interrupts-not-lost", daemon=True)
    sys.unraisablehook = hook
    watcher.start()
    try:
        yield
    finally:
        try:
            with turn:
                active[0] = False
        finally:
            active[0] = False
            sys.unraisablehook = previous
        if lost[0]:  # swallowed in the block's last poll_s: the watcher had no turn
            raise KeyboardInterrupt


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


def name_list(flag: str, text: str, what: str = "name") -> tuple[str, ...]:
    """A flag's comma-separated names (``pid,ctc``), each stripped: an empty entry (``pid,,ctc``,
    a trailing comma) or a name given twice is a :class:`~cobot_uk.errors.ScenarioError`
    naming ``flag``."""
    names = tuple(part.strip() for part in text.split(","))
    if not all(names):
        raise ScenarioError(
            f"{flag} {text!r}: an empty {what} between commas; give {what}s separated by "
            "single commas (A,B,C)"
        )
    try:
        validation.distinct(flag, names)
    except CobotUKError as exc:
        raise ScenarioError(str(exc)) from None
    return names


def description(doc: str) -> str:
    """A command's ``--help`` description, from its module's docstring: the first line, without
    the script's name it starts with (``campaign.py``: ...), as ``cobot-uk COMMAND --help`` and
    the script's own ``--help`` both show it."""
    first = re.sub(r"^``[\w.-]+``:\s*", "", doc.strip().split("\n")[0])
    return first[:1].upper() + first[1:]


def seed_int(flag: str):
    """An argparse type: a random seed, an integer in [0, 2**63 - 1] (what a scenario file's
    TOML integer holds), the error naming ``flag``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{flag} must be an integer, got {text!r}") from None
        try:
            return validation.seed(flag, value)
        except CobotUKError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    return parse
