"""The animation page stays small: each visual mesh decimated and stored once, shapes kept."""

import numpy as np
import pinocchio as pin

from cobot_uk.robots import load_robot
from cobot_uk.scenario import build_simulation
from cobot_uk.scenario.defaults import default_scenario
from cobot_uk.viewer import ANIMATION_TRIANGLES, recorder_visualizer, save_animation
from cobot_uk.viewer.scene import RobotScene, _mesh_arrays, decimated


def test_the_pandas_animation_page_is_under_4_mb(tmp_path):
    r = build_simulation(default_scenario("panda", "sine"), "pid").run(10.0)
    page = save_animation(load_robot("panda"), r, tmp_path / "animation.html")
    assert page.stat().st_size < 4e6  # 15 MB with the full meshes


def test_decimation_keeps_each_meshs_extent_and_bounds_its_triangles():
    robot = load_robot("panda")
    model = pin.buildModelFromXML(robot.urdf)
    visual = pin.buildGeomFromUrdfString(model, robot.urdf, pin.GeometryType.VISUAL,
                                         package_dirs=list(robot.mesh_dirs))  # fmt: skip
    for obj in visual.geometryObjects:
        v, f = _mesh_arrays(obj.geometry)
        v2, f2 = decimated(v, f, ANIMATION_TRIANGLES)
        assert len(f2) <= 1.05 * min(len(f), ANIMATION_TRIANGLES)
        assert f2.max() < len(v2)
        diag = np.linalg.norm(v.max(0) - v.min(0))
        # the outline survives: the bounding box moves by under 3 % of the mesh's size
        assert np.abs(v2.max(0) - v.max(0)).max() < 0.03 * diag, obj.name
        assert np.abs(v2.min(0) - v.min(0)).max() < 0.03 * diag, obj.name


def test_each_mesh_is_sent_once_as_triangles():
    scene = RobotScene(load_robot("panda"), max_triangles=ANIMATION_TRIANGLES)
    vis, rec = recorder_visualizer()
    scene.draw(vis)
    objects = [k for k in rec._commands if k[0] == "set_object"]
    assert len(objects) == len(scene.objects) == len({p for _, p in objects})
    full = RobotScene(load_robot("panda"))  # the live viewer keeps the mesh files
    assert type(full.objects[0][1]).__name__ != type(scene.objects[0][1]).__name__
