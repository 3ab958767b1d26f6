"""The robot camera: the project's one camera model (:class:`handposture.camera.PinholeCamera`) with
its pose in the robot base frame, eye-to-hand (fixed in the world, looking at the gripper).

Frames: ``transform_camera_to_world`` maps camera-frame points (OpenCV: x right, y down, z forward) to
the world (robot base) frame, ``p_world = T @ p_camera``; in a calibration YAML it is ``camera_pose``.
"""

from __future__ import annotations

import os

import numpy as np

from handposture.camera import PinholeCamera, load_calibration

from .errors import RobotCameraError


def look_at(eye_world_m, target_world_m, up_world=(0.0, 0.0, 1.0)) -> np.ndarray:
    """``transform_camera_to_world`` (4, 4) of a camera at ``eye`` whose optical axis points at ``target``.

    The camera z axis is ``(target - eye) / |target - eye|``, x is ``z × up`` normalised (image right),
    y is ``z × x`` (image down, so world "up" appears at the top of the image).
    """
    eye = np.asarray(eye_world_m, dtype=float)
    z = np.asarray(target_world_m, dtype=float) - eye
    if np.linalg.norm(z) < 1e-9:
        raise RobotCameraError("look_at: camera position and target coincide; move the camera")
    z /= np.linalg.norm(z)
    x = np.cross(z, np.asarray(up_world, dtype=float))
    if np.linalg.norm(x) < 1e-9:
        raise RobotCameraError("look_at: viewing direction is parallel to 'up'; choose another up vector")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, z, eye
    return T


def robot_camera(camera: PinholeCamera | str | os.PathLike) -> PinholeCamera:
    """The robot camera from a :class:`PinholeCamera` or a calibration YAML path; it must have a pose.

    Raises
    ------
    RobotCameraError
        If the calibration has no ``camera_pose`` (the robot camera must be placed in the robot base frame).
    """
    cam = camera if isinstance(camera, PinholeCamera) else load_calibration(camera)
    if cam.transform_camera_to_world is None:
        where = f" {camera}" if not isinstance(camera, PinholeCamera) else ""
        raise RobotCameraError(
            f"the robot camera calibration{where} has no camera pose; add a 4x4 'camera_pose' matrix "
            "(p_world = camera_pose @ p_camera, world = robot base frame) to the calibration YAML"
        )
    return cam


def check_sees_points(camera: PinholeCamera, points_world_m: np.ndarray, margin_px: float = 0.0,
                      what: str = "the gripper feature points") -> np.ndarray:
    """Project world points (n, 3) and check each is in front of the camera and inside the image.

    Returns the pixels ``uv_px`` (n, 2).

    Raises
    ------
    RobotCameraError
        Naming the points behind the camera or outside the image, and what to do.
    """
    pc = camera.world_to_camera(points_world_m)
    behind = np.flatnonzero(~camera.in_front(pc))
    if behind.size:
        raise RobotCameraError(
            f"{what} {behind.tolist()} are behind the robot camera; the camera does not see the "
            "gripper: turn the camera towards the workspace (check camera_pose) or move the arm"
        )
    uv = camera.project(pc)
    outside = np.flatnonzero(~camera.in_image(uv, margin_px))
    if outside.size:
        raise RobotCameraError(
            f"{what} {outside.tolist()} project outside the image (at {np.round(uv[outside], 1).tolist()} "
            f"px, image {camera.width_px}x{camera.height_px}, margin {margin_px} px); the camera does "
            "not see the gripper: move the camera or the arm so the gripper is in view"
        )
    return uv
