"""Live viewing: a meshcat server, fed a run at real time.

Which server:

* by default a meshcat server of our own, started as a local subprocess;
* an existing one when its ZeroMQ address is given: ``open_viewer(zmq_url="tcp://host:6000")``
  or, when no address is passed, the environment variable ``COBOT_UK_MESHCAT_URL`` (e.g. a
  server started by hand with ``python -m meshcat.servers.zmqserver``, which prints its
  ``zmq_url``).

Nothing blocks for ever and nothing is left behind: a server of our own must start within
``start_timeout_s`` (a fresh Python process importing meshcat and tornado: seconds on an idle
machine, more on a busy one), and the server must answer within ``timeout_s`` (and each later
command too), else :class:`~cobot_uk.errors.ViewerUnavailableError`
is raised; a server of our own is ended when the viewer is closed (:func:`close_viewer`, or
leaving :func:`live_viewer`), when it fails to start or to answer, and at interpreter exit.
:func:`stream` stops on Ctrl-C (``KeyboardInterrupt`` goes on to the caller) or when its
``stop`` event is set; the viewer stays usable after either.
"""

from __future__ import annotations

import atexit
import contextlib
import os
import re
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator

import numpy as np

from cobot_uk.errors import InvalidParameterError, ViewerUnavailableError
from cobot_uk.simulation.result import RunResult
from cobot_uk.viewer.scene import RobotScene

MESHCAT_URL_ENV = "COBOT_UK_MESHCAT_URL"
DEFAULT_TIMEOUT_S = 15.0
DEFAULT_START_TIMEOUT_S = 60.0

_OPEN: set = set()  # windows not yet closed: closed at interpreter exit
_OPEN_LOCK = threading.Lock()

# The server, run as meshcat's own start_zmq_server_as_subprocess runs it (``-u``: its two
# address lines unbuffered), after asking Linux to end it should this process die without
# running its exit handlers (SIGKILL, a crash). The signal follows the thread that started the
# child, so it is asked for only when the main thread starts it.
_SERVER_MAIN = """
import os, runpy, signal, sys
parent = int(sys.argv.pop(1))
if parent and sys.platform.startswith("linux"):
    try:
        import ctypes
        ctypes.CDLL(None).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except Exception:
        pass
    if os.getppid() != parent:  # the parent died before the request was made
        sys.exit(0)
runpy.run_module("meshcat.servers.zmqserver", run_name="__main__", alter_sys=True)
"""


def _server_command() -> list[str]:
    """The command line that starts a meshcat server printing ``zmq_url=...`` and
    ``web_url=...`` on its standard output."""
    on_main = threading.current_thread() is threading.main_thread()
    return [sys.executable, "-u", "-c", _SERVER_MAIN, str(os.getpid() if on_main else 0)]


def _end_process(proc: subprocess.Popen | None) -> None:
    """End ``proc`` (SIGTERM, then SIGKILL after 3 s) and reap it."""
    if proc is None:
        return
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=3.0)
        except subprocess.TimeoutExpired:
            proc.kill()
    proc.wait()


def _read(f) -> str:
    f.seek(0)
    return f.read().decode("utf-8", "replace")


def _start_server(start_timeout_s: float) -> tuple[subprocess.Popen, str, str]:
    """Start a meshcat server; return (process, zmq_url, web_url) once it has printed both
    addresses, or end it and raise if it exits first or is still silent after
    ``start_timeout_s`` [s].

    Its output goes to unlinked temporary files (not pipes, which it could fill and block on)."""
    import meshcat

    deadline = time.monotonic() + start_timeout_s
    env = dict(os.environ)
    # as meshcat does: robust to a meshcat that is on sys.path but not installed
    root = os.path.dirname(os.path.dirname(os.path.abspath(meshcat.__file__)))
    env["PYTHONPATH"] = os.pathsep.join(p for p in (root, env.get("PYTHONPATH")) if p)
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        try:
            proc = subprocess.Popen(
                _server_command(),
                stdin=subprocess.DEVNULL,
                stdout=out,
                stderr=err,
                env=env,
                start_new_session=True,  # Ctrl-C in the terminal is ours to handle
            )
        except OSError as exc:
            raise ViewerUnavailableError(f"could not start the meshcat server: {exc}") from exc
        why, ready = None, False
        try:
            while why is None:
                printed = _read(out)
                zmq_url = re.search(r"^zmq_url=(\S+)", printed, re.M)
                web_url = re.search(r"^web_url=(\S+)", printed, re.M)
                if zmq_url and web_url:
                    ready = True
                    return proc, zmq_url.group(1), web_url.group(1)
                if proc.poll() is not None:
                    why = f"exited before it was ready (exit status {proc.returncode})"
                elif time.monotonic() > deadline:
                    why = f"printed no address within {start_timeout_s:g} s (start_timeout_s)"
                else:
                    time.sleep(0.02)
        finally:
            if not ready:  # failed, timed out or interrupted (Ctrl-C): nothing left running
                _end_process(proc)
        tail = _read(err).strip().splitlines()[-3:]
    detail = ("; it said: " + " | ".join(tail)) if tail else ""
    raise ViewerUnavailableError(f"the meshcat server started here {why}{detail}")


def _window_class():
    import zmq
    from meshcat.visualizer import ViewerWindow

    class Window(ViewerWindow):
        """meshcat's ``ViewerWindow`` whose every request gives up after ``timeout_s``
        (RCVTIMEO/SNDTIMEO on the REQ socket, LINGER 0) and that ends its own server."""

        def __init__(self, zmq_url, web_url, server_proc, timeout_s):
            self.zmq_url = zmq_url
            self.web_url = web_url
            self.server_proc = server_proc
            self.timeout_s = timeout_s
            self.zmq_socket = None
            self.closed = False

        def connect_zmq(self):
            if self.zmq_socket is not None:
                self.zmq_socket.close(linger=0)
            ms = max(1, int(self.timeout_s * 1000))
            sock = self.context.socket(zmq.REQ)
            sock.setsockopt(zmq.LINGER, 0)
            sock.setsockopt(zmq.RCVTIMEO, ms)
            sock.setsockopt(zmq.SNDTIMEO, ms)
            # a request cut short (a timeout, Ctrl-C) does not wedge the socket: the next one
            # may be sent and a late reply to the old one is dropped
            sock.setsockopt(zmq.REQ_RELAXED, 1)
            sock.setsockopt(zmq.REQ_CORRELATE, 1)
            self.zmq_socket = sock
            try:
                sock.connect(self.zmq_url)
            except zmq.ZMQError as exc:
                raise ViewerUnavailableError(
                    f"bad meshcat zmq url {self.zmq_url!r}: {exc}", self.zmq_url
                ) from None

        def _request(self, frames: list[bytes]) -> bytes:
            if self.closed:
                raise ViewerUnavailableError("the live viewer is closed", self.zmq_url)
            try:
                self.zmq_socket.send_multipart(frames)
                return self.zmq_socket.recv()
            except zmq.Again:
                why = "did not answer within"
                if self.server_proc is not None and self.server_proc.poll() is not None:
                    why = f"has exited (status {self.server_proc.returncode}); no answer in"
                raise ViewerUnavailableError(
                    f"the meshcat server at {self.zmq_url} {why} {self.timeout_s:g} s",
                    self.zmq_url,
                ) from None

        def request_web_url(self):
            return self._request([b"url"]).decode("utf-8")

        def send(self, command):
            import umsgpack

            data = command.lower()
            self._request(
                [data["type"].encode("utf-8"), data["path"].encode("utf-8"), umsgpack.packb(data)]
            )

        def get_scene(self):
            return self._request([b"get_scene"]).decode("utf-8")

        def get_image(self):
            raise ViewerUnavailableError("capturing images is not supported by the live viewer")

        def wait(self):
            """Block until a browser shows the scene (Ctrl-C stops waiting)."""
            self.zmq_socket.send(b"wait")
            while not self.zmq_socket.poll(200):
                if self.server_proc is not None and self.server_proc.poll() is not None:
                    raise ViewerUnavailableError("the meshcat server has exited", self.zmq_url)
            return self.zmq_socket.recv().decode("utf-8")

        def close(self):
            if self.closed:
                return
            self.closed = True
            with _OPEN_LOCK:
                _OPEN.discard(self)
            if self.zmq_socket is not None:
                self.zmq_socket.close(linger=0)
            _end_process(self.server_proc)

    return Window


_WINDOW = None


def _window_type():
    global _WINDOW
    if _WINDOW is None:
        _WINDOW = _window_class()
    return _WINDOW


def open_viewer(
    zmq_url: str | None = None,
    *,
    timeout_s: float = DEFAULT_TIMEOUT_S,
    start_timeout_s: float = DEFAULT_START_TIMEOUT_S,
):
    """A meshcat visualizer on a live server; prints nothing (its address is ``vis.url()``).

    ``zmq_url`` (default: ``$COBOT_UK_MESHCAT_URL``, else a server of our own started here) is an
    existing server's ZeroMQ address, e.g. ``tcp://127.0.0.1:6000``. A server of our own must
    print its address within ``start_timeout_s``, and the server must answer within
    ``timeout_s``, else :class:`~cobot_uk.errors.ViewerUnavailableError` (and no
    server is left running). Close it with :func:`close_viewer` (or use :func:`live_viewer`);
    a server of our own is ended at interpreter exit in any case.
    """
    import meshcat

    for name, value in (("timeout_s", timeout_s), ("start_timeout_s", start_timeout_s)):
        if not value > 0:
            raise InvalidParameterError(f"{name} must be > 0, got {value}")
    source = "given"
    if zmq_url is None and os.environ.get(MESHCAT_URL_ENV, "").strip():
        zmq_url, source = os.environ[MESHCAT_URL_ENV].strip(), f"${MESHCAT_URL_ENV}"
    Window = _window_type()
    if zmq_url is None:
        proc, url, web_url = _start_server(start_timeout_s)
        window = Window(url, web_url, proc, timeout_s)
    else:
        window = Window(zmq_url, None, None, timeout_s)
    deadline = time.monotonic() + timeout_s  # to answer, from when it is there
    with _OPEN_LOCK:
        _OPEN.add(window)
    window.timeout_s = max(0.05, deadline - time.monotonic())  # what is left of the budget
    try:
        window.connect_zmq()
    except ViewerUnavailableError as exc:  # a malformed url
        window.close()
        raise ViewerUnavailableError(f"{exc} ({source})", zmq_url) from None
    try:
        web_url = window.request_web_url()  # it answers: it is reachable
        window.web_url = window.web_url or web_url
        window.timeout_s = timeout_s
        window.connect_zmq()  # as meshcat does: a fresh socket after asking for the url
    except ViewerUnavailableError:
        window.close()
        if window.server_proc is not None:
            raise ViewerUnavailableError(
                f"the meshcat server started here did not answer at {window.zmq_url} within "
                f"{timeout_s:g} s",
                window.zmq_url,
            ) from None
        raise ViewerUnavailableError(
            f"no meshcat viewer server reachable at {zmq_url} ({source}) within {timeout_s:g} s; "
            f"start one (python -m meshcat.servers.zmqserver prints its zmq_url), or "
            f"give no url (unset ${MESHCAT_URL_ENV}) to have one started here",
            zmq_url,
        ) from None
    except BaseException:  # Ctrl-C included
        window.close()
        raise
    return meshcat.Visualizer(window=window)


def close_viewer(vis) -> None:
    """Close ``vis``'s connection and end its server if we started it (idempotent; also for a
    plain ``meshcat.Visualizer()``)."""
    if vis is None:
        return
    window = getattr(vis, "window", vis)
    close = getattr(window, "close", None)
    if callable(close):
        close()
        return
    sock = getattr(window, "zmq_socket", None)
    if sock is not None:
        sock.close(linger=0)
    _end_process(getattr(window, "server_proc", None))


@contextlib.contextmanager
def live_viewer(
    zmq_url: str | None = None,
    *,
    timeout_s: float = DEFAULT_TIMEOUT_S,
    start_timeout_s: float = DEFAULT_START_TIMEOUT_S,
) -> Iterator:
    """:func:`open_viewer` as a context manager: the viewer is closed on leaving (Ctrl-C and
    errors included)."""
    vis = open_viewer(zmq_url, timeout_s=timeout_s, start_timeout_s=start_timeout_s)
    try:
        yield vis
    finally:
        close_viewer(vis)


@atexit.register
def _close_all() -> None:
    with _OPEN_LOCK:
        windows = list(_OPEN)
    for window in windows:
        with contextlib.suppress(Exception):
            window.close()


def stream(
    vis,
    scene: RobotScene,
    result: RunResult,
    fps: float = 30.0,
    speed: float = 1.0,
    stop: threading.Event | None = None,
) -> bool:
    """Replay ``result`` in the live viewer, paced to wall-clock time (``speed`` x real time).

    Returns True when the whole run was shown, False when ``stop`` was set first; Ctrl-C
    raises ``KeyboardInterrupt`` at once (the viewer stays usable).
    """
    if fps <= 0 or speed <= 0:
        raise ValueError(f"fps and speed must be > 0, got fps={fps}, speed={speed}")
    scene.draw_paths(
        vis,
        result.q_ref if len(result.q_ref) else None,
        result.q,
        reference_points=None if result.task is None else result.task.reference,
    )
    times = result.time
    if len(times) == 0:
        return True
    start = time.perf_counter()
    t = float(times[0])
    while t <= times[-1]:
        if stop is not None and stop.is_set():
            return False
        k = min(int(np.searchsorted(times, t)), len(times) - 1)
        scene.pose(vis, result.q[k])
        t += 1.0 / fps
        delay = (t - times[0]) / speed - (time.perf_counter() - start)
        if delay > 0:
            if stop is not None:
                if stop.wait(delay):
                    return False
            else:
                time.sleep(delay)
    return True
