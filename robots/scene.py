"""The default scene: a table, an object to grasp, and the robot camera placed so the workspace fills
the image. Values come from ``robots/data/scene.toml``; the world frame is the robot base frame.

>>> scene = default_scene("panda")
>>> scene.camera.transform_camera_to_world      # the eye-to-hand robot camera, (4, 4)
>>> scene = default_scene("panda", camera="calib.yaml")   # a calibrated camera with camera_pose instead
"""

from __future__ import annotations

import os
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from handposture.camera import PinholeCamera
from handposture.values import freeze

from .camera import look_at, robot_camera
from .errors import RobotDataError, RobotNotFoundError

SCENE_TOML = Path(__file__).resolve().parent / "data" / "scene.toml"


@dataclass(frozen=True)
class Box:
    """A box in the world: ``center_m`` (3,), ``size_m`` (3,), metres, turned by ``yaw_rad`` about the
    world's vertical ``z`` (0: axis-aligned)."""

    center_m: np.ndarray
    size_m: np.ndarray
    yaw_rad: float = 0.0

    def __post_init__(self):
        for name in ("center_m", "size_m"):
            a = np.array(getattr(self, name), dtype=float)
            if a.shape != (3,) or not np.all(np.isfinite(a)):
                raise RobotDataError(f"box {name}: expected 3 finite numbers, got {a.tolist()}")
            object.__setattr__(self, name, freeze(a))
        if np.any(self.size_m <= 0):
            raise RobotDataError(f"box size_m must be positive, got {self.size_m.tolist()}")
        if not np.isfinite(self.yaw_rad):
            raise RobotDataError(f"box yaw_rad must be finite, got {self.yaw_rad}")
        object.__setattr__(self, "yaw_rad", float(self.yaw_rad))

    @property
    def rotation(self) -> np.ndarray:
        """The box's axes in the world (3, 3): a turn by ``yaw_rad`` about ``z``."""
        c, s = np.cos(self.yaw_rad), np.sin(self.yaw_rad)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    def corners(self) -> np.ndarray:
        """The eight corners, shape (8, 3)."""
        signs = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], dtype=float)
        return self.center_m + (0.5 * signs * self.size_m) @ self.rotation.T


@dataclass(frozen=True)
class Scene:
    """Table, object and workspace boxes, and the robot camera (with its pose)."""

    table: Box
    object: Box
    workspace: Box
    camera: PinholeCamera


def _load() -> dict:
    try:
        with open(SCENE_TOML, "rb") as handle:
            return tomllib.load(handle)
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise RobotDataError(f"{SCENE_TOML}: cannot be read ({exc})") from None


def place_camera(intrinsics: PinholeCamera, workspace: Box, azimuth_deg: float, elevation_deg: float,
                 fill_fraction: float) -> PinholeCamera:
    """Place a camera looking at the workspace centre so the box corners span ``fill_fraction`` of the image.

    The camera sits on the ray from the centre in direction
    ``(cos e cos a, cos e sin a, sin e)``; its distance is found by bisection on the largest of
    ``(u_max - u_min) / width`` and ``(v_max - v_min) / height`` over the eight corners.
    """
    if not 0.05 < fill_fraction <= 1.0:
        raise RobotDataError(f"camera fill_fraction must be in (0.05, 1], got {fill_fraction}")
    a, e = np.radians(azimuth_deg), np.radians(elevation_deg)
    direction = np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])
    corners = workspace.corners()

    def fill(distance: float) -> float:
        cam = intrinsics.with_pose(look_at(workspace.center_m + distance * direction, workspace.center_m))
        pc = cam.world_to_camera(corners)
        if np.any(pc[:, 2] <= 1e-3):
            return np.inf
        uv = cam.project(pc)
        span = uv.max(axis=0) - uv.min(axis=0)
        return float(max(span[0] / cam.width_px, span[1] / cam.height_px))

    lo, hi = 1e-2, 1e2
    for _ in range(80):
        mid = np.sqrt(lo * hi)
        if fill(mid) > fill_fraction:
            lo = mid
        else:
            hi = mid
    return intrinsics.with_pose(look_at(workspace.center_m + hi * direction, workspace.center_m))


def default_scene(robot: str = "panda", camera: PinholeCamera | str | os.PathLike | None = None) -> Scene:
    """The default scene for ``robot``; ``camera`` (a posed camera or calibration YAML) replaces the
    automatically placed one.

    Raises
    ------
    RobotNotFoundError
        If the scene file has no workspace for ``robot``.
    RobotCameraError
        If the given calibration has no camera pose.
    """
    data = _load()
    try:
        ws = data["workspace"][robot]
        workspace = Box(ws["center_m"], ws["size_m"])
        table = Box(data["table"]["center_m"], data["table"]["size_m"])
        obj = Box(data["object"]["center_m"], data["object"]["size_m"])
        c = data["camera"]
    except KeyError as exc:
        if isinstance(data.get("workspace"), dict) and robot not in data["workspace"]:
            raise RobotNotFoundError(
                f"no workspace for robot '{robot}' in {SCENE_TOML}; choose from {sorted(data['workspace'])}"
            ) from None
        raise RobotDataError(f"{SCENE_TOML}: key {exc} missing") from None
    if camera is not None:
        cam = robot_camera(camera)
    else:
        try:
            intrinsics = PinholeCamera(c["camera_matrix"], c["distortion_coefficients"],
                                       c["image_width"], c["image_height"])
            cam = place_camera(intrinsics, workspace, float(c["azimuth_deg"]), float(c["elevation_deg"]),
                               float(c["fill_fraction"]))
        except KeyError as exc:
            raise RobotDataError(f"{SCENE_TOML}: key camera.{exc.args[0]} missing") from None
    return Scene(table, obj, workspace, cam)
