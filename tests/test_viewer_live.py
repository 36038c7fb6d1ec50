"""The live viewer gives up in time and never leaves a meshcat server behind."""

import os
import signal
import socket
import subprocess
import sys
import textwrap
import threading
import time
from types import SimpleNamespace

import numpy as np
import psutil
import pytest

pytest.importorskip("meshcat")

from cobot_uk.errors import CobotUKError, ViewerUnavailableError
from cobot_uk.viewer import live
from cobot_uk.viewer.live import (
    MESHCAT_URL_ENV,
    close_viewer,
    live_viewer,
    open_viewer,
    stream,
)


def children() -> set[int]:
    return {p.pid for p in psutil.Process().children(recursive=True)}


@pytest.fixture
def no_new_children():
    """Fails a test that leaves a child process of its own behind."""
    before = children()
    yield
    deadline = time.monotonic() + 5.0
    while children() - before and time.monotonic() < deadline:
        time.sleep(0.05)
    assert children() - before == set()


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_an_unreachable_server_is_an_error_within_the_timeout(no_new_children):
    url = f"tcp://127.0.0.1:{free_port()}"  # nothing listens there
    timeout = 1.0
    start = time.monotonic()
    with pytest.raises(ViewerUnavailableError, match="no meshcat viewer server reachable") as err:
        open_viewer(url, timeout_s=timeout)
    assert time.monotonic() - start < timeout + 2.0
    assert isinstance(err.value, CobotUKError)
    assert url in str(err.value)
    assert err.value.zmq_url == url


def test_the_url_may_come_from_the_environment(monkeypatch, no_new_children):
    url = f"tcp://127.0.0.1:{free_port()}"
    monkeypatch.setenv(MESHCAT_URL_ENV, url)
    start = time.monotonic()
    with pytest.raises(ViewerUnavailableError, match=rf"{url}.*\${MESHCAT_URL_ENV}"):
        open_viewer(timeout_s=0.5)
    assert time.monotonic() - start < 0.5 + 2.0


def test_a_malformed_url_is_named(no_new_children):
    with pytest.raises(ViewerUnavailableError, match="bad meshcat zmq url 'no-such-scheme'"):
        open_viewer("no-such-scheme", timeout_s=0.5)


def test_a_server_that_never_starts_is_ended(monkeypatch, no_new_children):
    silent = [sys.executable, "-c", "import time; time.sleep(60)"]
    monkeypatch.setattr(live, "_server_command", lambda: silent)
    start = time.monotonic()
    with pytest.raises(ViewerUnavailableError, match=r"printed no address within 1 s"):
        open_viewer(timeout_s=30.0, start_timeout_s=1.0)
    assert time.monotonic() - start < 1.0 + 2.0


def test_a_server_that_dies_at_once_is_reported_with_its_last_words(monkeypatch, no_new_children):
    dying = [sys.executable, "-c", "import sys; sys.exit('port trouble')"]
    monkeypatch.setattr(live, "_server_command", lambda: dying)
    with pytest.raises(ViewerUnavailableError, match=r"exited before it was ready.*port trouble"):
        open_viewer(timeout_s=5.0)


def test_a_local_viewer_opens_draws_and_closes_without_a_child(no_new_children):
    import meshcat.geometry as g

    vis = open_viewer(timeout_s=20.0)
    try:
        assert vis.url().startswith("http://")
        server = vis.window.server_proc
        assert server.pid in children()
        vis["box"].set_object(g.Box([0.1, 0.1, 0.1]))
        vis["box"].set_transform(np.eye(4))
        # a second client of the same server, by its zmq url
        with live_viewer(vis.window.zmq_url, timeout_s=5.0) as other:
            other["sphere"].set_object(g.Sphere(0.05))
            assert other.window.server_proc is None
        assert server.poll() is None  # closing a client leaves the server it did not start
    finally:
        close_viewer(vis)
    assert server.poll() is not None
    close_viewer(vis)  # idempotent
    with pytest.raises(ViewerUnavailableError, match="closed"):
        vis["box"].set_transform(np.eye(4))


def test_a_server_that_stops_answering_is_an_error_not_a_hang(no_new_children):
    with live_viewer(timeout_s=20.0) as vis:
        vis.window.timeout_s = 0.5
        vis.window.connect_zmq()
        vis.window.server_proc.send_signal(signal.SIGSTOP)
        try:
            start = time.monotonic()
            with pytest.raises(ViewerUnavailableError, match=r"did not answer within 0\.5 s"):
                vis["box"].set_transform(np.eye(4))
            assert time.monotonic() - start < 0.5 + 2.0
        finally:
            vis.window.server_proc.send_signal(signal.SIGCONT)


class _Scene:
    def __init__(self):
        self.poses = 0

    def draw_paths(self, vis, q_ref, q, reference_points=None):
        pass

    def pose(self, vis, q):
        self.poses += 1
        vis["arm"].set_transform(np.eye(4))


def _long_run():
    t = np.linspace(0.0, 60.0, 6001)
    return SimpleNamespace(time=t, q=np.zeros((len(t), 2)), q_ref=np.empty((0, 2)), task=None)


def test_stream_stops_on_ctrl_c_and_the_viewer_still_works(no_new_children, sigint_raises):
    scene = _Scene()
    with live_viewer(timeout_s=20.0) as vis:
        timer = threading.Timer(0.5, os.kill, (os.getpid(), signal.SIGINT))
        start = time.monotonic()
        timer.start()
        try:
            with pytest.raises(KeyboardInterrupt):
                stream(vis, scene, _long_run())
        finally:
            timer.cancel()
        assert time.monotonic() - start < 3.0
        assert scene.poses > 0
        vis["arm"].set_transform(np.eye(4))  # the socket is not left waiting for a reply


def test_stream_stops_when_asked(no_new_children):
    scene, stop = _Scene(), threading.Event()
    with live_viewer(timeout_s=20.0) as vis:
        threading.Timer(0.3, stop.set).start()
        start = time.monotonic()
        assert stream(vis, scene, _long_run(), stop=stop) is False
        assert time.monotonic() - start < 2.0
        short = SimpleNamespace(
            time=np.linspace(0, 0.2, 21), q=np.zeros((21, 2)), q_ref=np.empty((0, 2)), task=None
        )
        assert stream(vis, scene, short, speed=4.0) is True


def _run_script(code: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-c", textwrap.dedent(code)], stdout=subprocess.PIPE, text=True
    )


def test_a_viewer_left_open_is_ended_at_interpreter_exit():
    # opened off the main thread, so only the exit handler (not Linux's parent-death signal)
    # can end the server
    proc = _run_script(
        """
        import threading
        from cobot_uk.viewer.live import open_viewer
        box = []
        t = threading.Thread(target=lambda: box.append(open_viewer(timeout_s=20.0)))
        t.start(); t.join()
        print(box[0].window.server_proc.pid, flush=True)
        """
    )
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 0
    server = int(out.split()[-1])
    deadline = time.monotonic() + 5.0
    while psutil.pid_exists(server) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not psutil.pid_exists(server) or psutil.Process(server).status() == "zombie"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")
def test_the_server_dies_with_a_killed_parent():
    proc = _run_script(
        """
        import time
        from cobot_uk.viewer.live import open_viewer
        vis = open_viewer(timeout_s=20.0)
        print(vis.window.server_proc.pid, flush=True)
        time.sleep(60)
        """
    )
    try:
        server = int(proc.stdout.readline())
    finally:
        proc.kill()
        proc.wait()
    deadline = time.monotonic() + 5.0
    while psutil.pid_exists(server) and time.monotonic() < deadline:
        time.sleep(0.05)
    if psutil.pid_exists(server):
        status = psutil.Process(server).status()
        if status != "zombie":
            os.kill(server, signal.SIGKILL)
        assert status == "zombie"
