"""The pinhole camera model of the whole project (hand camera and robot camera alike).

Conventions are OpenCV's: camera frame x right, y down, z forward along the optical axis, metres;
pixel coordinates ``(u, v)`` with the origin at the centre of the top-left pixel. Distortion follows
OpenCV's model with coefficients ``(k1, k2, p1, p2[, k3[, k4, k5, k6]])``. For normalised coordinates
``(x, y) = (X / Z, Y / Z)`` and ``r^2 = x^2 + y^2``:

.. math::

    x_d = x \\frac{1 + k_1 r^2 + k_2 r^4 + k_3 r^6}{1 + k_4 r^2 + k_5 r^4 + k_6 r^6}
          + 2 p_1 x y + p_2 (r^2 + 2 x^2)

    y_d = y \\frac{1 + k_1 r^2 + k_2 r^4 + k_3 r^6}{1 + k_4 r^2 + k_5 r^4 + k_6 r^6}
          + p_1 (r^2 + 2 y^2) + 2 p_2 x y

    u = f_x x_d + c_x, \\qquad v = f_y y_d + c_y

Longer coefficient vectors (thin prism, tilt) are delegated to ``cv2.projectPoints``.

The calibration file (OpenCV FileStorage YAML) is read and written by :mod:`handposture.calibration_file`;
:func:`load_calibration`, :func:`save_calibration` and :func:`check_principal_point` stay importable
from here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import cv2
import numpy as np

from .errors import CalibrationError
from .values import freeze

_DIST_LENGTHS = (4, 5, 8, 12, 14)


def _as_matrix(value, shape: tuple[int, ...], name: str) -> np.ndarray:
    array = np.array(value, dtype=float)
    if array.shape != shape:
        raise CalibrationError(f"expected shape {shape}, got {array.shape}", key=name)
    if not np.all(np.isfinite(array)):
        raise CalibrationError("contains a non-finite value", key=name)
    return freeze(array)


@dataclass(frozen=True)
class PinholeCamera:
    """A calibrated pinhole camera, optionally placed in the world.

    Attributes
    ----------
    camera_matrix:
        Intrinsics ``K = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]``, shape (3, 3).
    distortion:
        OpenCV distortion coefficients, length 4, 5, 8, 12 or 14 (zeros for none).
    width_px, height_px:
        Image size in pixels.
    transform_camera_to_world:
        Homogeneous pose, shape (4, 4), with ``p_world = T @ p_camera``; ``None`` when the
        calibration gives no pose.
    """

    camera_matrix: np.ndarray
    distortion: np.ndarray
    width_px: int
    height_px: int
    transform_camera_to_world: np.ndarray | None = field(default=None)

    def __post_init__(self):
        K = _as_matrix(self.camera_matrix, (3, 3), "camera_matrix")
        if K[0, 0] <= 0 or K[1, 1] <= 0:
            raise CalibrationError("focal lengths fx, fy must be positive", key="camera_matrix")
        if not np.allclose(K[2], [0.0, 0.0, 1.0]) or K[1, 0] != 0.0:
            raise CalibrationError("last row must be [0, 0, 1] and K[1, 0] zero", key="camera_matrix")
        object.__setattr__(self, "camera_matrix", K)
        dist = np.array(self.distortion, dtype=float).ravel()
        if dist.size == 0:
            dist = np.zeros(5)
        if dist.size not in _DIST_LENGTHS:
            raise CalibrationError(
                f"expected 4, 5, 8, 12 or 14 coefficients, got {dist.size}",
                key="distortion_coefficients",
            )
        if not np.all(np.isfinite(dist)):
            raise CalibrationError("contains a non-finite value", key="distortion_coefficients")
        object.__setattr__(self, "distortion", freeze(dist))
        if int(self.width_px) <= 0 or int(self.height_px) <= 0:
            raise CalibrationError(
                f"image size must be positive, got {self.width_px}x{self.height_px}",
                key="image_width/image_height",
            )
        object.__setattr__(self, "width_px", int(self.width_px))
        object.__setattr__(self, "height_px", int(self.height_px))
        self._check_no_fold()
        if self.transform_camera_to_world is not None:
            T = _as_matrix(self.transform_camera_to_world, (4, 4), "camera_pose")
            if not np.allclose(T[3], [0, 0, 0, 1]):
                raise CalibrationError("last row must be [0, 0, 0, 1]", key="camera_pose")
            R = T[:3, :3]
            if not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
                raise CalibrationError(
                    "rotation part is not a proper rotation (orthonormal, det +1)", key="camera_pose"
                )
            object.__setattr__(self, "transform_camera_to_world", T)

    def _check_no_fold(self) -> None:
        """Refuse distortion coefficients that fold the image: along each ray towards an image corner,
        the distorted radius must keep growing until it reaches the corner (else two directions of
        sight land on one pixel, and undistortion has no unique answer)."""
        if not self.has_distortion:
            return
        K = self.camera_matrix
        corners = np.array([[0.0, 0.0], [self.width_px - 1.0, 0.0], [0.0, self.height_px - 1.0],
                            [self.width_px - 1.0, self.height_px - 1.0]])
        yd = (corners[:, 1] - K[1, 2]) / K[1, 1]
        xd = (corners[:, 0] - K[0, 2] - K[0, 1] * yd) / K[0, 0]
        steps = np.linspace(0.0, 4.0, 801)[:, None]  # up to 4x the corner's distorted radius
        for x, y in zip(xd, yd, strict=True):
            reach = math.hypot(x, y)
            if reach == 0.0:
                continue
            ray = self.distort_normalized(steps * np.array([x, y]))
            r = np.hypot(ray[:, 0], ray[:, 1])
            grows = np.diff(r) > 0
            stop = int(np.argmin(grows)) if not grows.all() else len(grows)
            if r[: stop + 1].max() < reach:
                raise CalibrationError(
                    f"the coefficients fold the image: the distorted radius stops growing at "
                    f"{r[: stop + 1].max():.3f} before the image corner's {reach:.3f} (normalised); "
                    "recalibrate, or fix the signs of the coefficients", key="distortion_coefficients")

    # ------------------------------------------------------------------ properties
    # The intrinsics and the distortion flag are read per point set on every frame: computed once
    # (the arrays are read-only), as cached properties (they bypass the frozen __setattr__).
    @cached_property
    def fx(self) -> float:
        return float(self.camera_matrix[0, 0])

    @cached_property
    def fy(self) -> float:
        return float(self.camera_matrix[1, 1])

    @cached_property
    def cx(self) -> float:
        return float(self.camera_matrix[0, 2])

    @cached_property
    def cy(self) -> float:
        return float(self.camera_matrix[1, 2])

    @cached_property
    def skew(self) -> float:
        return float(self.camera_matrix[0, 1])

    @property
    def image_size(self) -> tuple[int, int]:
        """``(width_px, height_px)``, the order OpenCV uses."""
        return (self.width_px, self.height_px)

    @cached_property
    def has_distortion(self) -> bool:
        return bool(np.any(self.distortion != 0.0))

    @cached_property
    def _radial_tangential(self) -> tuple[float, ...]:
        """``(k1, k2, p1, p2, k3, k4, k5, k6)`` as floats, zeros for the coefficients not given."""
        d = [float(v) for v in self.distortion[:8]]
        return tuple(d + [0.0] * (8 - len(d)))

    @property
    def transform_world_to_camera(self) -> np.ndarray:
        """Inverse of :attr:`transform_camera_to_world`; raises when the camera has no pose."""
        T = self.require_pose()
        inv = np.eye(4)
        inv[:3, :3] = T[:3, :3].T
        inv[:3, 3] = -T[:3, :3].T @ T[:3, 3]
        return inv

    def require_pose(self) -> np.ndarray:
        """The pose in the world; raises a :class:`CalibrationError` saying how to add one."""
        if self.transform_camera_to_world is None:
            raise CalibrationError(
                "this camera has no pose in the world; add a 4x4 'camera_pose' matrix "
                "(p_world = camera_pose @ p_camera) to its calibration file",
                key="camera_pose",
            )
        return self.transform_camera_to_world

    def with_pose(self, transform_camera_to_world: np.ndarray | None) -> PinholeCamera:
        """A copy of this camera placed at another pose."""
        return PinholeCamera(
            self.camera_matrix, self.distortion, self.width_px, self.height_px,
            transform_camera_to_world,
        )

    # ------------------------------------------------------------------ projection
    def distort_normalized(self, xy: np.ndarray) -> np.ndarray:
        """Apply the distortion model to normalised coordinates, shape (..., 2) -> (..., 2)."""
        xy = np.asarray(xy, dtype=float)
        if not self.has_distortion:
            return xy.copy()
        if self.distortion.size > 8:
            # Thin prism / tilted sensor: defer to OpenCV on the unit focal camera.
            pts = np.concatenate([xy.reshape(-1, 2), np.ones((xy.reshape(-1, 2).shape[0], 1))], 1)
            out, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), np.eye(3), self.distortion)
            return out.reshape(xy.shape)
        k1, k2, p1, p2, k3, k4, k5, k6 = self._radial_tangential
        x, y = xy[..., 0], xy[..., 1]
        r2 = x * x + y * y
        radial = (1 + r2 * (k1 + r2 * (k2 + r2 * k3))) / (1 + r2 * (k4 + r2 * (k5 + r2 * k6)))
        out = np.empty(xy.shape[:-1] + (2,))
        out[..., 0] = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
        out[..., 1] = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
        return out

    def normalized_to_pixel(self, xy: np.ndarray) -> np.ndarray:
        """Distort and apply the intrinsics: normalised ``(x, y)`` (..., 2) to pixels ``uv_px`` (..., 2)."""
        xd = self.distort_normalized(xy)
        out = np.empty(xd.shape[:-1] + (2,))
        out[..., 0] = self.fx * xd[..., 0] + self.skew * xd[..., 1] + self.cx
        out[..., 1] = self.fy * xd[..., 1] + self.cy
        return out

    def pixel_to_normalized(self, uv_px: np.ndarray) -> np.ndarray:
        """Undo intrinsics and distortion: pixels (..., 2) to undistorted normalised ``(x, y)`` (..., 2)."""
        uv = np.asarray(uv_px, dtype=float)
        flat = uv.reshape(-1, 2)
        if not self.has_distortion:
            y = (flat[:, 1] - self.cy) / self.fy
            x = (flat[:, 0] - self.cx - self.skew * y) / self.fx
            return np.stack([x, y], axis=-1).reshape(uv.shape)
        criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-12)
        src = flat.reshape(-1, 1, 2)
        if hasattr(cv2, "undistortPointsIter"):  # OpenCV 4
            out = cv2.undistortPointsIter(src, self.camera_matrix, self.distortion, None, None, criteria)
        else:  # OpenCV 5 folded the iteration criteria into undistortPoints
            out = cv2.undistortPoints(src, self.camera_matrix, self.distortion, criteria=criteria)
        return out.reshape(uv.shape)

    def project(self, points_camera_m: np.ndarray) -> np.ndarray:
        """Project camera-frame points (..., 3) to pixels ``uv_px`` (..., 2).

        Points with ``Z <= 0`` give NaN pixels; use :meth:`in_front` to test first.
        """
        p = np.asarray(points_camera_m, dtype=float)
        if p.shape[-1] != 3:
            raise ValueError(f"points must have shape (..., 3), got {p.shape}")
        z = p[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            xy = p[..., :2] / np.where(z > 0, z, np.nan)[..., None]
        return self.normalized_to_pixel(xy)

    def project_world(self, points_world_m: np.ndarray) -> np.ndarray:
        """Project world-frame points (..., 3) to pixels; needs the camera pose."""
        T = self.transform_world_to_camera
        p = np.asarray(points_world_m, dtype=float)
        return self.project(p @ T[:3, :3].T + T[:3, 3])

    def world_to_camera(self, points_world_m: np.ndarray) -> np.ndarray:
        """Express world-frame points (..., 3) in the camera frame."""
        T = self.transform_world_to_camera
        return np.asarray(points_world_m, dtype=float) @ T[:3, :3].T + T[:3, 3]

    @staticmethod
    def in_front(points_camera_m: np.ndarray, min_depth_m: float = 1e-6) -> np.ndarray:
        """Boolean mask of points strictly in front of the camera."""
        return np.asarray(points_camera_m)[..., 2] > min_depth_m

    def lines_of_sight(self, uv_px: np.ndarray) -> np.ndarray:
        """Unit directions (..., 3) in the camera frame of the rays through pixels (..., 2).

        The ray of pixel ``uv`` is ``{s * d : s > 0}``, passing through the optical centre.
        """
        xy = self.pixel_to_normalized(uv_px)
        d = np.concatenate([xy, np.ones(xy.shape[:-1] + (1,))], axis=-1)
        return d / np.linalg.norm(d, axis=-1, keepdims=True)

    def in_image(self, uv_px: np.ndarray, margin_px: float = 0.0) -> np.ndarray:
        """Boolean mask: pixel positions at least ``margin_px`` inside the image border."""
        uv = np.asarray(uv_px, dtype=float)
        u, v = uv[..., 0], uv[..., 1]
        with np.errstate(invalid="ignore"):
            return (
                (u >= margin_px - 0.5)
                & (u <= self.width_px - 0.5 - margin_px)
                & (v >= margin_px - 0.5)
                & (v <= self.height_px - 0.5 - margin_px)
            )


_CALIBRATION_FILE_NAMES = ("load_calibration", "save_calibration", "check_principal_point",
                           "PRINCIPAL_POINT_MARGIN_IMAGES")


def __getattr__(name: str):
    """The calibration file's functions, kept importable from this module (PEP 562)."""
    if name in _CALIBRATION_FILE_NAMES:
        from . import calibration_file

        return getattr(calibration_file, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
