"""Viewing runs in meshcat: live (a local server) or as a self-contained HTML animation."""

from __future__ import annotations

import warnings
from pathlib import Path

with warnings.catch_warnings():  # meshcat's own import of a module pyzmq 17 deprecated, not ours
    warnings.filterwarnings(
        "ignore", "zmq.eventloop.ioloop is deprecated", DeprecationWarning, "meshcat"
    )
    import meshcat  # noqa: F401  (imported once, here: every later import is the cached module)

from cobot_uk.errors import InvalidParameterError
from cobot_uk.outputs.folder import write_text_atomic
from cobot_uk.robots.description import RobotDescription
from cobot_uk.simulation.result import RunResult
from cobot_uk.viewer.export import StaticRecorder, recorder_visualizer
from cobot_uk.viewer.scene import RobotScene

ANIMATION_TRIANGLES = 3000  # per visual mesh of an animation page


def save_animation(
    robot: RobotDescription, result: RunResult, path: str | Path, fps: int = 30, loops: int = 3
) -> Path:
    """Write ``result`` as one HTML file (meshes, end-effector paths, animation): each visual
    mesh decimated to :data:`ANIMATION_TRIANGLES` triangles and stored once, so that the Panda's
    page stays near 2 MB (15 MB with its full meshes). The file is written whole or not at
    all; a run that stopped before its first step has nothing to show (an error)."""
    if result.steps == 0:
        raise InvalidParameterError(
            f"the run of {result.controller!r} has no step to animate (it stopped at its first "
            "step)"
        )
    scene = RobotScene(robot, max_triangles=ANIMATION_TRIANGLES)
    vis, recorder = recorder_visualizer()
    scene.draw(vis)
    scene.set_camera(vis)
    scene.pose(vis, result.q[0])
    scene.draw_paths(
        vis,
        result.q_ref if len(result.q_ref) else None,
        result.q,
        reference_points=None if result.task is None else result.task.reference,
    )
    vis.set_animation(
        scene.animation(vis, result.time, result.q, fps=fps), play=True, repetitions=loops
    )
    return write_text_atomic(path, recorder.html(f"cobot_uk: {robot.name} / {result.controller}"))


__all__ = ["RobotScene", "StaticRecorder", "recorder_visualizer", "save_animation"]
