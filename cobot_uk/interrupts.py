"""Ctrl-C and worker processes: the parent handles it, the workers never see it.

A terminal's Ctrl-C goes to every process of its group: a pool's workers too. A worker that
handled it would print a traceback of its own (one waiting for work has no ``try`` around
the wait) and leave the pool broken under the parent, which stops the workers itself
(it ends them). So a pool's workers are started with Ctrl-C blocked (:func:`sigint_blocked`
around the calls that start them: they inherit the mask) and ignore it from their first line
on (:func:`quiet_worker`, the pool's ``initializer``).
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator


def quiet_worker() -> None:
    """A pool's ``initializer``: Ctrl-C is the parent's to handle."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


@contextlib.contextmanager
def sigint_blocked() -> Iterator[None]:
    """Ctrl-C held back (not lost: it arrives on leaving) while worker processes are started,
    so that they inherit a mask without it and never print a traceback of their own."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
