"""Viewing: the HTML animation opens in a real browser, draws the arm, and the arm moves."""

import shutil
import subprocess
import tempfile
from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pytest

from cobot_uk.robots import load_robot
from cobot_uk.scenario import build_simulation
from cobot_uk.scenario.defaults import default_scenario
from cobot_uk.viewer import RobotScene, recorder_visualizer, save_animation

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


def screenshot(html: Path, out: Path, budget_ms: int) -> np.ndarray:
    """Render ``html`` in headless Chromium after ``budget_ms`` of virtual time."""
    with tempfile.TemporaryDirectory() as profile:
        subprocess.run(
            [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
             "--disable-background-networking", "--disable-component-update", "--disable-sync",
             f"--user-data-dir={profile}", "--window-size=640,480",
             f"--virtual-time-budget={budget_ms}", f"--screenshot={out}", html.as_uri()],
            check=True, capture_output=True, timeout=120,
        )  # fmt: skip
    return mpimg.imread(out)[..., :3]


def changed(a: np.ndarray, b: np.ndarray) -> float:
    """Fraction of pixels that differ visibly."""
    return float(np.mean(np.any(np.abs(a - b) > 0.05, axis=2)))


@pytest.fixture(scope="module")
def panda_run():
    scenario = default_scenario("panda", "sine")
    sim = build_simulation(scenario, "ctc")
    return load_robot("panda"), sim.run(4.0)


def test_scene_has_the_visual_meshes_and_paths(panda_run):
    robot, result = panda_run
    scene = RobotScene(robot)
    assert len(scene.objects) >= 8  # link0..link7 and the hand, as visual meshes
    vis, rec = recorder_visualizer()
    scene.draw(vis)
    scene.draw_paths(vis, result.q_ref, result.q)
    kinds = {k for k, _ in rec._commands}
    assert kinds == {"set_object"}
    assert ("set_object", "/meshcat/paths/reference") in rec._commands
    # the end-effector path follows forward kinematics: it moves during the sine
    path = scene.ee_positions(result.q[::200])
    assert np.ptp(path, axis=0).max() > 0.05


@pytest.mark.browser
@pytest.mark.skipif(CHROMIUM is None, reason="needs Debian's chromium (.ci/run installs it)")
def test_animation_html_draws_the_arm_and_it_moves(panda_run, tmp_path):
    robot, result = panda_run
    html = save_animation(robot, result, tmp_path / "animation.html")
    assert html.stat().st_size > 100_000 and "MeshCat.Viewer" in html.read_text()[:2_000_000]
    # the same page with an empty scene: what the browser shows when no arm is drawn
    vis, rec = recorder_visualizer()
    RobotScene(robot).set_camera(vis)
    empty = tmp_path / "empty.html"
    empty.write_text(rec.html("empty"))
    blank = screenshot(empty, tmp_path / "empty.png", 1500)
    early = screenshot(html, tmp_path / "early.png", 1500)
    late = screenshot(html, tmp_path / "late.png", 3500)
    assert changed(blank, early) > 0.01  # the arm (and its paths) are drawn
    assert changed(early, late) > 0.001  # and the arm moves between the two instants


@pytest.mark.slow
def test_live_viewer_starts_and_streams(panda_run):
    """--viz: a meshcat server on localhost, fed the run (here 200x real time)."""
    from cobot_uk.viewer.live import open_viewer, stream

    robot, result = panda_run
    vis = open_viewer()
    try:
        assert vis.url().startswith("http://127.0.0.1:")
        scene = RobotScene(robot)
        scene.draw(vis)
        stream(vis, scene, result, speed=200.0)
        html = vis.static_html()  # meshcat's own export, from the server's scene tree
        assert "MeshCat" in html and len(html) > 100_000
    finally:
        vis.window.server_proc.kill()


def test_an_end_effector_task_draws_its_own_reference_path(tmp_path):
    """For an end-effector task the reference line is the task's path itself (there is no
    joint reference), and the actual path is the frame's, from the joint log."""
    sc = default_scenario("panda", "circle")
    r = build_simulation(sc, "uk-arc").run(1.0)
    scene = RobotScene(load_robot("panda"))
    vis, rec = recorder_visualizer()
    scene.draw_paths(vis, None, r.q, reference_points=r.task.reference)
    assert ("set_object", "/meshcat/paths/reference") in rec._commands
    assert ("set_object", "/meshcat/paths/actual") in rec._commands
    np.testing.assert_allclose(scene.ee_positions(r.q[::100]), r.task.position[::100], atol=1e-9)
    html = save_animation(load_robot("panda"), r, tmp_path / "a.html").read_text()
    assert "MeshCat.Viewer" in html
