"""A graphical replica of the reconstructed hand, as the paper checks its reconstruction with.

The replica has, for the hand model of ``hand-model.md``:

- the **palm**: a slab in the palm's plane XZ of the hand frame Rc, the convex hull of the wrist
  centre C (widened across the wrist) and the five knuckles O at their rest abduction, of thickness
  ``2 * 0.8 * glove.phalanx_radius``; rigid with the hand frame;
- the **palm dots**: white spheres of radius ``palm.marker_radius`` at ``palm.markers`` (children of
  the palm, so rigid with it);
- per finger, **phalanx cylinders** of radius ``glove.phalanx_radius`` on O-J1, J1-J2, J2-M and a
  thinner metacarpal on C-O, and a **tip sphere** of radius ``glove.tip_radius`` at M in the finger's
  glove colour ``fingers.NAME.tip_color``.

Placements are computed in the frame of the camera that filmed the hand (the track's frame) and the
replica node carries ``transform_camera_to_display``, so the same replica is shown in the camera's
frame (identity, or :data:`CAMERA_UPRIGHT`) or in any other frame, e.g. the robot world. A second
replica drawn semi-transparent (``opacity < 1``) shows the ground truth next to the estimate.

Node layout under ``path``: ``path`` (display transform) / ``parts`` (scale 1, or ~0 when the frame has
no posture) / ``palm`` (wrist pose; children ``dot0..2``), ``<finger>/bone0..3`` and ``<finger>/tip``.
"""

from __future__ import annotations

import numpy as np

from handposture.kinematics import rotation_y
from handposture.model import FINGER_NAMES, HandModel
from handposture.track import TrackFrame

from .draw import HIDDEN_SCALE, SHOWN_SCALE, material, segment_transform, translation

#: ``transform_camera_to_display`` that shows the camera frame upright in meshcat (z up): the optical
#: axis (camera z) along display +x, image right (camera x) along display -y, image down (camera y)
#: along display -z. A hand seen in the image as upright then stands upright in the viewer.
CAMERA_UPRIGHT = np.array([[0.0, 0.0, 1.0, 0.0],
                           [-1.0, 0.0, 0.0, 0.0],
                           [0.0, -1.0, 0.0, 0.0],
                           [0.0, 0.0, 0.0, 1.0]])

#: Radius of the metacarpal cylinder C-O relative to the phalanx radius.
METACARPAL_RADIUS_RATIO = 0.6
#: Half thickness of the palm slab relative to the phalanx radius.
PALM_HALF_THICKNESS_RATIO = 0.8


def palm_outline_hand(model: HandModel) -> np.ndarray:
    """Corners ``(x, z)`` (k, 2) of the palm polygon in the hand frame's XZ plane, counter-clockwise.

    The convex hull (Andrew's monotone chain) of the knuckles ``O = R_Y(q0_rest) (d0, 0, 0)`` of the
    five fingers, the wrist centre C = 0 and two wrist corners ``(0, ±w)`` with ``w`` 35 % of the
    spread of the index..little knuckles along Z.
    """
    rest = np.array([f.rest_rad[0] for f in model.fingers])
    d0 = np.array([f.lengths_m[0] for f in model.fingers])
    knuckles = np.einsum("fij,fj->fi", rotation_y(rest), np.stack([d0, 0 * d0, 0 * d0], axis=-1))
    xz = knuckles[:, [0, 2]]
    w = 0.35 * np.ptp(xz[1:, 1])
    pts = np.vstack([xz, [[0.0, 0.0], [0.0, w], [0.0, -w]]])
    return _convex_hull(pts)


def _convex_hull(points: np.ndarray) -> np.ndarray:
    pts = sorted(map(tuple, np.asarray(points, dtype=float)))

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower, upper = [], []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


def palm_mesh_hand(model: HandModel) -> tuple[np.ndarray, np.ndarray]:
    """The palm slab as a triangle mesh in the hand frame: vertices (2k, 3) and faces (4k - 4, 3).

    Vertices ``0..k-1`` are the outline at ``y = +h`` (palm side), ``k..2k-1`` at ``y = -h`` (back);
    faces fan the two caps and join them by two triangles per edge.
    """
    outline = palm_outline_hand(model)
    k = len(outline)
    h = PALM_HALF_THICKNESS_RATIO * model.phalanx_radius_m
    top = np.column_stack([outline[:, 0], np.full(k, h), outline[:, 1]])
    bottom = top * [1.0, -1.0, 1.0]
    faces = [[0, i, i + 1] for i in range(1, k - 1)]
    faces += [[k, k + i + 1, k + i] for i in range(1, k - 1)]
    for i in range(k):
        j = (i + 1) % k
        faces += [[i, j, k + j], [i, k + j, k + i]]
    return np.vstack([top, bottom]), np.array(faces)


def frame_hand_points(model: HandModel, frame: TrackFrame) -> tuple[np.ndarray, np.ndarray] | None:
    """``(transform_hand_to_camera (4, 4), finger points O, J1, J2, M (5, 4, 3))`` of a track frame.

    The points are the frame's own ``points`` when given, otherwise the forward kinematics of its
    posture. None when the frame has no posture (``ok`` false without a wrist pose).
    """
    if frame.posture is None:
        return None
    points = frame.points_camera_m
    if points is None:
        points, _ = frame.posture.points_camera(model)
    return frame.posture.wrist.matrix, np.asarray(points, dtype=float)


def replica_part_transforms(model: HandModel, transform_hand_to_camera: np.ndarray,
                            points_camera_m: np.ndarray) -> dict[str, np.ndarray]:
    """Placement (4, 4), in the camera frame, of every moving part of the replica.

    Keys: ``"palm"`` (the wrist pose itself), ``"<finger>/bone0"`` (C-O), ``"<finger>/bone1..3"``
    (O-J1, J1-J2, J2-M; see :func:`servo.viewer.draw.segment_transform`), ``"<finger>/tip"`` (a
    translation to M). ``points_camera_m`` is (5, 4, 3), fingers thumb to little, points O, J1, J2, M.
    """
    T_hc = np.asarray(transform_hand_to_camera, dtype=float)
    pts = np.asarray(points_camera_m, dtype=float)
    out = {"palm": T_hc.copy()}
    centre = T_hc[:3, 3]
    for i, name in enumerate(FINGER_NAMES):
        chain = np.vstack([centre, pts[i]])
        for k in range(4):
            out[f"{name}/bone{k}"] = segment_transform(chain[k], chain[k + 1])
        out[f"{name}/tip"] = translation(pts[i, 3])
    return out


class HandReplica:
    """A hand replica in a meshcat visualizer.

    Parameters
    ----------
    vis:
        A :class:`meshcat.Visualizer` (its root; ``path`` is relative to it).
    model:
        The hand model (lengths, radii, colours).
    path:
        Node of the replica, e.g. ``"handservo/hand/estimate"``.
    transform_camera_to_display:
        Where the track's camera frame is shown (4, 4); :data:`CAMERA_UPRIGHT` by default.
    opacity:
        1 for an estimate, e.g. 0.35 for a ground truth drawn next to it.
    """

    def __init__(self, vis, model: HandModel, path: str,
                 transform_camera_to_display: np.ndarray | None = None, opacity: float = 1.0):
        self.vis = vis
        self.model = model
        self.path = path.strip("/")
        self.transform_camera_to_display = (CAMERA_UPRIGHT.copy() if transform_camera_to_display is None
                                            else np.asarray(transform_camera_to_display, dtype=float))
        self.opacity = float(opacity)

    @property
    def parts_path(self) -> str:
        return f"{self.path}/parts"

    def load(self) -> HandReplica:
        """Create the replica's objects (once)."""
        import meshcat.geometry as g

        m, op = self.model, self.opacity
        root = self.vis[self.path]
        root.set_transform(self.transform_camera_to_display)
        parts = self.vis[self.parts_path]
        glove = material(m.glove_color_rgb, op)
        vertices, faces = palm_mesh_hand(m)
        parts["palm"].set_object(g.TriangularMeshGeometry(vertices, faces), glove)
        for j, c in enumerate(m.markers_hand_m):
            dot = parts[f"palm/dot{j}"]
            dot.set_object(g.Sphere(m.marker_radius_m), material(m.marker_color_rgb, op))
            dot.set_transform(translation(c))
        for f in m.fingers:
            lengths = f.lengths_m
            for k in range(4):
                radius = m.phalanx_radius_m * (METACARPAL_RADIUS_RATIO if k == 0 else 1.0)
                parts[f"{f.name}/bone{k}"].set_object(g.Cylinder(float(lengths[k]), radius), glove)
            parts[f"{f.name}/tip"].set_object(g.Sphere(m.tip_radius_m), material(f.tip_color_rgb, op))
        return self

    def placements(self, frame: TrackFrame) -> dict[str, np.ndarray] | None:
        """Part placements (relative to :attr:`parts_path`) for a track frame, or None without posture."""
        hand = frame_hand_points(self.model, frame)
        if hand is None:
            return None
        return replica_part_transforms(self.model, *hand)

    def show(self, frame: TrackFrame) -> None:
        """Place the replica live at a frame's posture (hidden when the frame has none)."""
        placements = self.placements(frame)
        parts = self.vis[self.parts_path]
        parts.set_property("visible", placements is not None)
        for key, T in (placements or {}).items():
            parts[key].set_transform(T)

    def key(self, animation_frame, frame: TrackFrame | None) -> None:
        """Write a frame's placements into an animation key (``animation.at_frame(vis, k)``).

        A frame without posture (or None) shrinks the replica to a point for that key.
        """
        placements = None if frame is None else self.placements(frame)
        parts = animation_frame[self.parts_path]
        parts.set_property("scale", "vector3", list(HIDDEN_SCALE if placements is None else SHOWN_SCALE))
        for key, T in (placements or {}).items():
            parts[key].set_transform(T)
