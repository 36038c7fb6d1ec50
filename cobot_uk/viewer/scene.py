"""A robot in meshcat: its visual meshes (Pinocchio's visual geometry) and end-effector paths.

The same :class:`RobotScene` draws into a live meshcat server (``--viz``) or into a
:class:`~cobot_uk.viewer.export.StaticRecorder`, which writes a self-contained HTML animation.
"""

from __future__ import annotations

from pathlib import Path

import meshcat
import meshcat.animation as mca
import meshcat.geometry as mg
import numpy as np
import pinocchio as pin

from cobot_uk.dynamics.model import velocity_indices
from cobot_uk.errors import ModelError
from cobot_uk.robots.description import RobotDescription, check_frame

try:  # pinocchio >= 3 ships coal, older releases hppfcl
    import coal as _fcl
except ImportError:  # pragma: no cover
    import hppfcl as _fcl

# meshcat's cylinders lie along y, URDF cylinders along z
_CYLINDER_FIX = np.array([[1, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]], dtype=float)
REFERENCE_COLOR = 0x333333
ACTUAL_COLOR = 0xD62728


def _color(rgba) -> int:
    r, g, b = (round(255 * float(c)) for c in rgba[:3])
    return (r << 16) + (g << 8) + b


def decimated(vertices: np.ndarray, faces: np.ndarray, max_triangles: int):
    """The mesh with at most about ``max_triangles`` triangles (quadric edge collapse,
    ``fast_simplification``), shape kept; unchanged if already that small."""
    if len(faces) <= max_triangles:
        return vertices, faces
    import fast_simplification

    v, f = fast_simplification.simplify(
        vertices.astype(np.float32), faces.astype(np.int32), 1.0 - max_triangles / len(faces)
    )
    return np.asarray(v, dtype=np.float32), np.asarray(f, dtype=np.uint32)


def _mesh_arrays(geom) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (N, 3) and triangles (M, 3) of a mesh Pinocchio loaded (coal's BVH model)."""
    vertices = np.asarray(geom.vertices(), dtype=np.float64)
    faces = np.array([[geom.tri_indices(i)[k] for k in range(3)] for i in range(geom.num_tris)],
                     dtype=np.int64)  # fmt: skip
    return vertices, faces


def _geometry(obj: pin.GeometryObject, max_triangles: int | None = None):
    """(meshcat geometry, extra transform) of one visual object, or (None, None); with
    ``max_triangles`` a mesh is sent as its decimated triangles instead of its file."""
    geom = obj.geometry
    if isinstance(geom, _fcl.Box):
        return mg.Box(2.0 * np.asarray(geom.halfSide)), None
    if isinstance(geom, _fcl.Sphere):
        return mg.Sphere(geom.radius), None
    if isinstance(geom, _fcl.Cylinder):
        return mg.Cylinder(2.0 * geom.halfLength, geom.radius), _CYLINDER_FIX
    path = getattr(obj, "meshPath", "")
    if path and max_triangles is not None and hasattr(geom, "num_tris") and geom.num_tris:
        v, f = decimated(*_mesh_arrays(geom), max_triangles)
        return mg.TriangularMeshGeometry(v, f), None
    if path:
        suffix = Path(path).suffix.lower()
        loader = {
            ".dae": mg.DaeMeshGeometry,
            ".stl": mg.StlMeshGeometry,
            ".obj": mg.ObjMeshGeometry,
        }
        if suffix in loader and Path(path).is_file():
            return loader[suffix].from_file(path), None
    return None, None


class RobotScene:
    """The visual model of ``robot`` under the meshcat path ``root``."""

    def __init__(self, robot: RobotDescription, root: str = "robot",
                 max_triangles: int | None = None):  # fmt: skip
        """``max_triangles``: send each visual mesh decimated to about that many triangles
        (a page of its own stays small), not its file (the live viewer)."""
        self.robot = robot
        self.root = root
        self.max_triangles = max_triangles
        try:
            self.model = pin.buildModelFromXML(robot.urdf)
            self.visual = pin.buildGeomFromUrdfString(
                self.model, robot.urdf, pin.GeometryType.VISUAL, package_dirs=list(robot.mesh_dirs)
            )
        except Exception as exc:
            raise ModelError(f"cannot build the visual model of {robot.name!r}: {exc}") from exc
        self.data = self.model.createData()
        self.visual_data = pin.GeometryData(self.visual)
        self.idx = velocity_indices(self.model, robot.joint_names)
        check_frame(robot, robot.ee_frame)
        self.ee_frame = self.model.getFrameId(robot.ee_frame)
        self.objects: list[tuple[str, object, np.ndarray | None, int]] = []
        for i, obj in enumerate(self.visual.geometryObjects):
            geometry, fix = _geometry(obj, max_triangles)
            if geometry is not None:
                self.objects.append((f"{root}/{obj.name}", geometry, fix, i))
        self._q = np.zeros(self.model.nq)

    def _full_q(self, q: np.ndarray) -> np.ndarray:
        self._q[self.idx] = q
        return self._q

    def draw(self, vis: meshcat.Visualizer) -> None:
        """Create every visual mesh (once)."""
        for path, geometry, _, i in self.objects:
            color = _color(self.visual.geometryObjects[i].meshColor)
            material = mg.MeshLambertMaterial(color=color, reflectivity=0.6)
            vis[path].set_object(geometry, material)

    def transforms(self, q: np.ndarray) -> list[tuple[str, np.ndarray]]:
        """World transform (4x4) of every visual mesh at joint positions ``q`` [rad]."""
        qf = self._full_q(q)
        pin.forwardKinematics(self.model, self.data, qf)
        pin.updateGeometryPlacements(self.model, self.data, self.visual, self.visual_data)
        out = []
        for path, _, fix, i in self.objects:
            T = self.visual_data.oMg[i].homogeneous
            scale = np.asarray(self.visual.geometryObjects[i].meshScale, dtype=float)
            if not np.allclose(scale, 1.0):
                T = T @ np.diag([*scale, 1.0])
            out.append((path, T if fix is None else T @ fix))
        return out

    def set_camera(self, vis) -> None:
        """Look at the robot from the front-right and above, at a distance set by its reach."""
        reach = max(0.4, float(np.linalg.norm(self.ee_positions(self.robot.home[None, :])[0])))
        # the camera's frame is three.js's: x right, y up, z towards the viewer
        position = [2.3 * reach, 1.3 * reach, 2.3 * reach]
        vis["/Cameras/default/rotated/<object>"].set_property("position", position)

    def pose(self, vis, q: np.ndarray) -> None:
        for path, T in self.transforms(q):
            vis[path].set_transform(T)

    def ee_positions(self, qs: np.ndarray) -> np.ndarray:
        """End-effector positions [m], (len(qs), 3), of a sequence of postures."""
        out = np.zeros((len(qs), 3))
        for k, q in enumerate(qs):
            pin.forwardKinematics(self.model, self.data, self._full_q(q))
            out[k] = pin.updateFramePlacement(self.model, self.data, self.ee_frame).translation
        return out

    def draw_paths(self, vis, q_ref: np.ndarray | None, q: np.ndarray, every: int = 10,
                   reference_points: np.ndarray | None = None) -> None:  # fmt: skip
        """Reference (dark) and actual (red) end-effector paths as lines; the reference from
        ``reference_points`` [m] (N, 3) where given (an end-effector task), else from ``q_ref``."""
        for name, qs, color in (("reference", q_ref, REFERENCE_COLOR), ("actual", q, ACTUAL_COLOR)):
            if name == "reference" and reference_points is not None and len(reference_points):
                pts = np.asarray(reference_points[::every]).T.astype(np.float32)
            elif qs is None or len(qs) < 2:
                continue
            else:
                pts = self.ee_positions(qs[::every]).T.astype(np.float32)
            vis[f"paths/{name}"].set_object(
                mg.Line(mg.PointsGeometry(pts), mg.LineBasicMaterial(color=color, linewidth=2))
            )

    def animation(self, vis, times: np.ndarray, qs: np.ndarray, fps: int = 30) -> mca.Animation:
        """A meshcat animation of the run, sampled at ``fps`` frames per second of sim time."""
        anim = mca.Animation(default_framerate=fps)
        duration = float(times[-1] - times[0]) if len(times) > 1 else 0.0
        n_frames = max(1, int(duration * fps) + 1)
        for frame in range(n_frames):
            k = min(int(np.searchsorted(times, times[0] + frame / fps)), len(qs) - 1)
            with anim.at_frame(vis, frame) as f:
                for path, T in self.transforms(qs[k]):
                    f[path].set_transform(T)
        return anim
