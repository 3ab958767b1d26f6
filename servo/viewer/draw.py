"""Small drawing helpers shared by the viewer modules: colours, rigid transforms, the view.

Frames: meshcat's world is the scene's world (robot base frame, z up, metres). Every object of the
viewer hangs under one root node, :data:`ROOT`, whose transform is ``translation(-target)`` so that
the point the view looks at sits at meshcat's origin (meshcat 0.3's orbit camera always looks at the
origin). Paths below are relative to the visualizer's root (no leading ``/``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from handposture.values import frozen_array

#: Root node of everything the viewer draws.
ROOT = "handservo"


def rgb_int(rgb) -> int:
    """sRGB 0-255 triple to meshcat's ``0xRRGGBB`` integer."""
    r, g, b = (int(round(float(c))) for c in rgb)
    return (max(0, min(r, 255)) << 16) | (max(0, min(g, 255)) << 8) | max(0, min(b, 255))


def material(rgb, opacity: float = 1.0):
    """A Phong material of colour ``rgb`` (0-255), transparent when ``opacity < 1``."""
    import meshcat.geometry as g

    m = g.MeshPhongMaterial(color=rgb_int(rgb))
    if opacity < 1.0:
        m.transparent = True
        m.opacity = float(opacity)
    return m


def translation(p) -> np.ndarray:
    """The 4x4 transform that translates by ``p`` (3,)."""
    T = np.eye(4)
    T[:3, 3] = np.asarray(p, dtype=float)
    return T


def segment_transform(a, b) -> np.ndarray:
    """Pose of a meshcat cylinder (axis along its local y, centred) spanning the segment ``a -> b``.

    The rotation maps local y onto ``u = (b - a) / |b - a|``; the origin is the midpoint ``(a + b) / 2``,
    so the cylinder's end caps (local ``y = ±L/2``) land on ``a`` and ``b`` when ``L = |b - a|``.
    A degenerate segment keeps the identity rotation.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    d = b - a
    n = np.linalg.norm(d)
    T = np.eye(4)
    T[:3, 3] = 0.5 * (a + b)
    if n < 1e-12:
        return T
    y = d / n
    helper = np.array([1.0, 0.0, 0.0]) if abs(y[0]) < 0.9 else np.array([0.0, 0.0, 1.0])
    x = np.cross(y, helper)
    x /= np.linalg.norm(x)
    z = np.cross(x, y)
    T[:3, 0], T[:3, 1], T[:3, 2] = x, y, z
    return T


#: A transform that hides an object in an animation key (meshcat animates position, rotation, scale).
HIDDEN_SCALE = (1e-6, 1e-6, 1e-6)
SHOWN_SCALE = (1.0, 1.0, 1.0)


@dataclass(frozen=True)
class View:
    """Where the meshcat camera looks from.

    Attributes
    ----------
    target_world_m:
        The point looked at (shape (3,)); it is moved to meshcat's origin (see the module docstring).
    eye_offset_m:
        Camera position relative to the target, world axes (shape (3,)).

    meshcat's default camera is a perspective camera with a vertical field of view of 75 degrees, the
    aspect ratio of the page, and world z up.
    """

    target_world_m: np.ndarray
    eye_offset_m: np.ndarray

    VERTICAL_FOV_DEG = 75.0

    def __post_init__(self):
        for name in ("target_world_m", "eye_offset_m"):
            a = frozen_array(getattr(self, name))
            if a.shape != (3,) or not np.all(np.isfinite(a)):
                raise ValueError(f"View.{name} must be 3 finite numbers, got {a.tolist()}")
            object.__setattr__(self, name, a)
        if np.linalg.norm(self.eye_offset_m) < 1e-6:
            raise ValueError("View.eye_offset_m must not be zero")

    def apply(self, vis) -> None:
        """Set the camera and the root offset on a meshcat visualizer; hide meshcat's grid and axes."""
        vis[ROOT].set_transform(translation(-self.target_world_m))
        x, y, z = self.eye_offset_m
        # The camera hangs under "rotated", turned by +90 degrees about x (three.js is y up):
        # world (x, y, z) is (x, z, -y) there.
        vis["/Cameras/default/rotated/<object>"].set_property("position", [float(x), float(z), float(-y)])
        vis["/Grid"].set_property("visible", False)
        vis["/Axes"].set_property("visible", False)

    def project(self, points_world_m: np.ndarray, width_px: int, height_px: int) -> np.ndarray:
        """Pixels ``(u, v)`` (n, 2) of world points in a ``width x height`` page with this view.

        Pinhole looking from ``eye = target + offset`` at ``target``, world z up, focal length
        ``f = (height / 2) / tan(fov / 2)`` pixels, principal point at the page centre.
        """
        p = np.asarray(points_world_m, dtype=float).reshape(-1, 3) - self.target_world_m
        eye = self.eye_offset_m
        fwd = -eye / np.linalg.norm(eye)
        right = np.cross(fwd, [0.0, 0.0, 1.0])
        right /= np.linalg.norm(right)
        up = np.cross(right, fwd)
        rel = p - eye
        xc, yc, zc = rel @ right, rel @ up, rel @ fwd
        f = 0.5 * height_px / np.tan(np.radians(self.VERTICAL_FOV_DEG) / 2)
        return np.stack([0.5 * width_px + f * xc / zc, 0.5 * height_px - f * yc / zc], axis=-1)
