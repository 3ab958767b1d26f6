"""The poses of a gripper point set that project to one image: the branches a servo can settle on.

Three points seen by a calibrated camera fix the gripper's pose only up to the perspective-3-point
ambiguity: up to four poses project them to the same pixels (Fischler and Bolles, 1981). Four points on
one plane (the housing top) leave two poses, exactly for an affine camera and nearly for a distant
perspective one (the planar-pose ambiguity: Oberkampf, DeMenthon and Davis, 1996; IPPE, Collins and
Bartoli, 2014). A servo whose image error has vanished sits on one of these branches: it is on the
wrong one when the branch nearest its pose is not the one nearest the desired pose,

.. math::

    \\arg\\min_j \\angle(R_j, R) \\neq \\arg\\min_j \\angle(R_j, R^*),

with ``R_j`` the branches' rotations, ``R`` the gripper's and ``R^*`` the desired one. A gripper still
turning towards the desired pose (both its image and orientation errors falling) is on the desired
branch, however far it still has to go. The solutions come from OpenCV (``solveP3P`` for three points,
``solvePnPGeneric`` with IPPE for coplanar sets, SQPnP otherwise), independent of the controller.
Two points fix no pose (the rotation about their line is free): :func:`pose_branches` gives None.
"""

from __future__ import annotations

import cv2
import numpy as np

from handposture.camera import PinholeCamera
from handposture.so3 import angle

#: Points whose spread off their best plane is under this (m) count as coplanar.
COPLANAR_TOL_M = 1e-4


def _pose(rvec: np.ndarray, tvec: np.ndarray, transform_camera_to_world: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = cv2.Rodrigues(np.asarray(rvec, float).reshape(3))[0]
    T[:3, 3] = np.asarray(tvec, float).reshape(3)
    return transform_camera_to_world @ T


def pose_branches(camera: PinholeCamera, points_tcp_m: np.ndarray, uv_px: np.ndarray) -> np.ndarray | None:
    """The TCP-to-world poses (m, 4, 4) that project ``points_tcp_m`` (n, 3) to ``uv_px`` (n, 2) in
    ``camera`` (placed in the world); None for fewer than three points or when OpenCV finds none."""
    pts = np.ascontiguousarray(points_tcp_m, dtype=np.float64)
    uv = np.ascontiguousarray(np.asarray(uv_px, float).reshape(-1, 2), dtype=np.float64)
    if len(pts) < 3 or len(uv) != len(pts) or not np.all(np.isfinite(uv)):
        return None
    K, dist = camera.camera_matrix, camera.distortion
    if len(pts) == 3:
        n, rvecs, tvecs = cv2.solveP3P(pts, uv, K, dist, flags=cv2.SOLVEPNP_P3P)
    else:
        centred = pts - pts.mean(axis=0)
        planar = np.linalg.svd(centred, compute_uv=False)[-1] < COPLANAR_TOL_M * np.sqrt(len(pts))
        flags = cv2.SOLVEPNP_IPPE if planar else cv2.SOLVEPNP_SQPNP
        n, rvecs, tvecs, _ = cv2.solvePnPGeneric(pts, uv, K, dist, flags=flags)
    if not n:
        return None
    T_cw = camera.require_pose()
    return np.stack([_pose(r, t, T_cw) for r, t in zip(rvecs, tvecs, strict=True)])


def on_other_branch(branches: np.ndarray, transform_tcp_to_world: np.ndarray,
                    desired_transform_tcp_to_world: np.ndarray) -> bool:
    """Whether the branch nearest the gripper's rotation is not the one nearest the desired rotation
    (module docstring); False with a single branch."""
    if len(branches) < 2:
        return False
    R = branches[:, :3, :3]
    near = int(np.argmin(angle(R, np.asarray(transform_tcp_to_world)[:3, :3])))
    desired = int(np.argmin(angle(R, np.asarray(desired_transform_tcp_to_world)[:3, :3])))
    return near != desired
