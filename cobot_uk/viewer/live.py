"""Live viewing: a meshcat server on localhost, fed a run at real time."""

from __future__ import annotations

import time

import numpy as np

from cobot_uk.simulation.result import RunResult
from cobot_uk.viewer.scene import RobotScene


def open_viewer():
    """Start a meshcat server (a local subprocess) and return its visualizer; prints its URL."""
    import meshcat

    return meshcat.Visualizer()


def stream(
    vis, scene: RobotScene, result: RunResult, fps: float = 30.0, speed: float = 1.0
) -> None:
    """Replay ``result`` in the live viewer, paced to wall-clock time (``speed`` x real time)."""
    scene.draw_paths(
        vis,
        result.q_ref if len(result.q_ref) else None,
        result.q,
        reference_points=None if result.task is None else result.task.reference,
    )
    times = result.time
    if len(times) == 0:
        return
    start = time.perf_counter()
    t = float(times[0])
    while t <= times[-1]:
        k = min(int(np.searchsorted(times, t)), len(times) - 1)
        scene.pose(vis, result.q[k])
        t += 1.0 / fps
        delay = (t - times[0]) / speed - (time.perf_counter() - start)
        if delay > 0:
            time.sleep(delay)
