"""The arm in meshcat: its real meshes, the table and object, the robot camera, the gripper feature
points, and the desired and real 3D paths of the gripper.

The arm is drawn by Pinocchio's :class:`pinocchio.visualize.MeshcatVisualizer` over the visual
geometry of example-robot-data (``Arm.visual_model``, meshes resolved through ``Arm.package_dir``).
Scene objects come from :class:`robots.scene.Scene` (world = robot base frame, z up, metres).

Node layout under ``path`` (default ``handservo/robot``): ``arm/visuals/<geometry>`` (Pinocchio),
``tcp`` (the TCP pose ``transform_tcp_to_world``; children ``point<i>``, the feature points, fixed in the
TCP frame), ``scene/table``, ``scene/object``, ``scene/camera`` (``transform_camera_to_world``; the
frustum), ``paths/real`` and ``paths/desired`` (lines), ``paths/desired_now`` (a marker at the desired
TCP position of the current key).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from handposture.camera import PinholeCamera
from robots.arm import Arm
from robots.feature_points import FeaturePointSet
from robots.scene import Box, Scene

from .draw import material, translation

TABLE_RGB = (150, 120, 90)
OBJECT_RGB = (60, 120, 220)
CAMERA_RGB = (30, 30, 30)
FEATURE_RGB = (255, 0, 200)
REAL_PATH_RGB = (0, 160, 0)
DESIRED_PATH_RGB = (230, 40, 40)
#: Radius of a drawn gripper feature point, metres.
FEATURE_RADIUS_M = 0.008
#: Depth at which the frustum's far rectangle is drawn, metres.
FRUSTUM_DEPTH_M = 0.2


def frustum_segments_camera(camera: PinholeCamera, depth_m: float = FRUSTUM_DEPTH_M) -> np.ndarray:
    """Line segments of the camera's viewing frustum in the camera frame, shape (8, 2, 3).

    The image corners ``(0, 0), (w, 0), (w, h), (0, h)`` (pixels) are turned into normalised
    coordinates (undistorted) and put at depth ``depth_m``: ``p = depth (x, y, 1)``. Segments: the
    optical centre to each of the four, then the four edges of the far rectangle.
    """
    w, h = camera.width_px, camera.height_px
    corners_px = np.array([[0.0, 0.0], [w, 0.0], [w, h], [0.0, h]])
    xy = camera.pixel_to_normalized(corners_px)
    far = depth_m * np.column_stack([xy, np.ones(4)])
    rays = [np.stack([np.zeros(3), p]) for p in far]
    edges = [np.stack([far[i], far[(i + 1) % 4]]) for i in range(4)]
    return np.array(rays + edges)


class ArmView:
    """The arm, its scene and its feature points in a meshcat visualizer.

    Parameters
    ----------
    vis:
        A :class:`meshcat.Visualizer`.
    arm:
        The loaded arm (:func:`robots.arm.load_arm`).
    scene:
        Table, object and robot camera; None draws the arm alone.
    point_set:
        The gripper feature points to draw (a set of ``arm.point_sets``), or None.
    path:
        Root node of the view.
    """

    def __init__(self, vis, arm: Arm, scene: Scene | None = None, point_set: FeaturePointSet | None = None,
                 path: str = "handservo/robot"):
        self.vis = vis
        self.arm = arm
        self.scene = scene
        self.point_set = point_set
        self.path = path.strip("/")
        self._data = arm.model.createData()
        self._geom_data = pin.GeometryData(arm.visual_model)
        self._pin_viz = None

    # ------------------------------------------------------------------ objects
    def load(self) -> ArmView:
        """Create the arm meshes, the scene objects and the feature points."""
        import meshcat.geometry as g
        from pinocchio.visualize import MeshcatVisualizer

        viz = MeshcatVisualizer(self.arm.model, None, self.arm.visual_model)
        viz.initViewer(viewer=self.vis)
        viz.loadViewerModel(rootNodeName=f"{self.path}/arm")
        self._pin_viz = viz
        if self.scene is not None:
            self._box("scene/table", self.scene.table, TABLE_RGB)
            self._box("scene/object", self.scene.object, OBJECT_RGB)
            self._camera(self.scene.camera)
        if self.point_set is not None:
            for i, p in enumerate(self.point_set.points_tcp_m):
                node = self.vis[f"{self.path}/tcp/point{i}"]
                node.set_object(g.Sphere(FEATURE_RADIUS_M), material(FEATURE_RGB))
                node.set_transform(translation(p))
        return self

    def _box(self, name: str, box: Box, rgb) -> None:
        import meshcat.geometry as g

        node = self.vis[f"{self.path}/{name}"]
        node.set_object(g.Box(box.size_m.tolist()), material(rgb))
        pose = translation(box.center_m)
        pose[:3, :3] = box.rotation
        node.set_transform(pose)

    def _camera(self, camera: PinholeCamera) -> None:
        import meshcat.geometry as g

        node = self.vis[f"{self.path}/scene/camera"]
        node.set_transform(camera.require_pose())
        segments = frustum_segments_camera(camera).reshape(-1, 3)
        node["frustum"].set_object(g.LineSegments(g.PointsGeometry(segments.T.astype(np.float32)),
                                                  g.LineBasicMaterial(color=0x000000)))
        node["body"].set_object(g.Box([0.05, 0.04, 0.04]), material(CAMERA_RGB))
        node["body"].set_transform(translation([0.0, 0.0, -0.02]))

    def draw_paths(self, real_world_m: np.ndarray | None, desired_world_m: np.ndarray | None) -> None:
        """Draw the real and desired 3D paths of the gripper (TCP positions, each (n, 3))."""
        import meshcat.geometry as g

        for name, pts, rgb in (("real", real_world_m, REAL_PATH_RGB),
                               ("desired", desired_world_m, DESIRED_PATH_RGB)):
            if pts is None:
                continue
            pts = np.asarray(pts, dtype=float).reshape(-1, 3)
            pts = pts[np.all(np.isfinite(pts), axis=1)]
            if len(pts) < 2:
                continue
            from .draw import rgb_int

            self.vis[f"{self.path}/paths/{name}"].set_object(
                g.Line(g.PointsGeometry(pts.T.astype(np.float32)),
                       g.LineBasicMaterial(color=rgb_int(rgb), linewidth=3)))
        if desired_world_m is not None:
            self.vis[f"{self.path}/paths/desired_now"].set_object(
                g.Sphere(0.012), material(DESIRED_PATH_RGB, 0.5))

    # ------------------------------------------------------------------ placements
    def placements(self, q: np.ndarray, aperture_m: float | None = None) -> dict[str, np.ndarray]:
        """Node path -> rigid placement (4, 4) of every moving node, for arm joints ``q`` (nq,).

        Visual geometry placements are Pinocchio's ``oMg`` after ``forwardKinematics`` and
        ``updateGeometryPlacements`` on the full model (fingers at ``aperture_m``); ``tcp`` is
        :meth:`robots.arm.Arm.tcp_pose`.
        """
        arm = self.arm
        q_full = arm.full_configuration(np.asarray(q, dtype=float), aperture_m)
        pin.forwardKinematics(arm.model, self._data, q_full)
        pin.updateGeometryPlacements(arm.model, self._data, arm.visual_model, self._geom_data)
        out = {}
        for gid, obj in enumerate(arm.visual_model.geometryObjects):
            out[f"{self.path}/arm/visuals/{obj.name}"] = self._geom_data.oMg[gid].homogeneous.copy()
        out[f"{self.path}/tcp"] = arm.tcp_pose(q)
        return out

    def show(self, q: np.ndarray, aperture_m: float | None = None,
             desired_tcp_world_m: np.ndarray | None = None) -> None:
        """Place the arm live (meshes with their mesh scale, as Pinocchio does)."""
        self._pin_viz.display(self.arm.full_configuration(np.asarray(q, dtype=float), aperture_m))
        self.vis[f"{self.path}/tcp"].set_transform(self.arm.tcp_pose(q))
        if desired_tcp_world_m is not None:
            self.vis[f"{self.path}/paths/desired_now"].set_transform(translation(desired_tcp_world_m))

    def key(self, animation_frame, q: np.ndarray, aperture_m: float | None = None,
            desired_tcp_world_m: np.ndarray | None = None) -> None:
        """Write the placements for ``q`` into an animation key (``animation.at_frame(vis, k)``)."""
        for node, T in self.placements(q, aperture_m).items():
            animation_frame[node].set_transform(T)
        if desired_tcp_world_m is not None and np.all(np.isfinite(desired_tcp_world_m)):
            animation_frame[f"{self.path}/paths/desired_now"].set_transform(translation(desired_tcp_world_m))
