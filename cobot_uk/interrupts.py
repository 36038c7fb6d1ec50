"""Ctrl-C and worker processes: the parent handles it, the workers never see it.

A terminal's Ctrl-C goes to every process of its group: a pool's workers too. A worker that
handled it would print a traceback of its own (one waiting for work has no ``try`` around
the wait) and leave the pool broken under the parent, which stops the workers itself
(it ends them). So a pool's workers are started with Ctrl-C blocked (:func:`sigint_blocked`
around the calls that start them: they inherit the mask) and ignore it from their first line
on (:func:`quiet_worker`, from the pool's ``initializer``). A worker also ends when the process
that started it is gone, however that died (:func:`watch_parent`, from the same initializer).
:func:`worker_pool` is the one place such a pool is made.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
import threading
import time
from collections.abc import Iterator
from concurrent.futures import Future, ProcessPoolExecutor


def quiet_worker() -> None:
    """In a worker process: Ctrl-C is the parent's to handle."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def worker_initializer() -> None:
    """A pool's ``initializer``: Ctrl-C ignored (:func:`quiet_worker`) and the worker ended
    when its parent is gone (:func:`watch_parent`), from before its first job."""
    quiet_worker()
    watch_parent()


def watch_parent(period_s: float = 0.5) -> None:
    """In a worker process: end it (``os._exit``) within ``period_s`` of the process that
    started it being gone, however that died (``kill -9`` included: no worker goes on running
    the queue, and the resource tracker the workers hold ends with them). The parent is the
    one :mod:`multiprocessing` recorded when it started the worker, so a worker whose parent
    died before this ran (an orphan already, its parent now init or a subreaper) ends at once.
    Started once per process, by the pool's initializer (:func:`worker_initializer`); only in
    a process that :mod:`multiprocessing` started (a Ray worker's life is Ray's)."""
    global _WATCHING
    started_by = multiprocessing.parent_process()
    if _WATCHING or started_by is None or started_by.pid is None:
        return
    _WATCHING = True
    parent = started_by.pid

    def watch() -> None:
        while os.getppid() == parent:  # an orphan is given another parent (init, a subreaper)
            time.sleep(period_s)
        os._exit(1)

    threading.Thread(target=watch, name="cobot-uk-parent-watch", daemon=True).start()


_WATCHING = False


class _WorkerPool(ProcessPoolExecutor):
    """A :class:`ProcessPoolExecutor` whose workers (started as jobs are submitted) start with
    Ctrl-C blocked, and are never left half started: a Ctrl-C that reaches the parent while a
    worker starts (through another of its threads, a BLAS thread: only the main thread's is
    blocked) is raised once it has started, not between starting its process and sending it
    what it is to run (it would die of an ``EOFError`` traceback of its own, or wait)."""

    def submit(self, fn, /, *args, **kwargs) -> Future:
        from cobot_uk.outputs.folder import deferred_interrupt

        with sigint_blocked(), deferred_interrupt():
            return super().submit(fn, *args, **kwargs)


def worker_pool(workers: int) -> ProcessPoolExecutor:
    """The pool of worker processes a campaign or a tune runs on: ``spawn``ed (no state
    inherited from the caller, threads included), Ctrl-C the parent's (the workers start with
    it blocked and ignore it), each worker ending when its parent is gone."""
    return _WorkerPool(
        max_workers=max(1, workers),
        mp_context=multiprocessing.get_context("spawn"),
        initializer=worker_initializer,
    )


@contextlib.contextmanager
def sigint_blocked() -> Iterator[None]:
    """Ctrl-C held back (not lost: it arrives on leaving) while worker processes are started,
    so that they inherit a mask without it and never print a traceback of their own.
    multiprocessing's resource tracker is started first: starting it unblocks SIGINT (its
    launch blocks it and then unblocks it), which inside this block would start the workers
    with Ctrl-C unblocked. (The disposition is not set to ignore it here: it is the whole
    process's, and a Ctrl-C delivered meanwhile to another thread, a BLAS thread, would be
    lost to the parent.)"""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    from multiprocessing import resource_tracker

    with contextlib.suppress(Exception):  # (it starts a process: a failure shows in the pool)
        resource_tracker.ensure_running()
    with sigint_masked():
        yield


@contextlib.contextmanager
def sigint_masked() -> Iterator[None]:
    """Ctrl-C held back in this thread (not lost: it arrives on leaving, or meanwhile in
    another thread of the process), and so in every process started within the block, which
    inherits the mask: a Ctrl-C to the whole group never reaches those. (Only the main
    thread's mask matters to Python's handler; elsewhere it does nothing.)"""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    before = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, before)  # a held Ctrl-C arrives now
