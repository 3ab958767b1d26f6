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
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from .atomic import atomic_path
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
    @property
    def fx(self) -> float:
        return float(self.camera_matrix[0, 0])

    @property
    def fy(self) -> float:
        return float(self.camera_matrix[1, 1])

    @property
    def cx(self) -> float:
        return float(self.camera_matrix[0, 2])

    @property
    def cy(self) -> float:
        return float(self.camera_matrix[1, 2])

    @property
    def skew(self) -> float:
        return float(self.camera_matrix[0, 1])

    @property
    def image_size(self) -> tuple[int, int]:
        """``(width_px, height_px)``, the order OpenCV uses."""
        return (self.width_px, self.height_px)

    @property
    def has_distortion(self) -> bool:
        return bool(np.any(self.distortion != 0.0))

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
        d = np.zeros(8)
        n = min(self.distortion.size, 8)
        d[:n] = self.distortion[:n]
        if self.distortion.size > 8:
            # Thin prism / tilted sensor: defer to OpenCV on the unit focal camera.
            pts = np.concatenate([xy.reshape(-1, 2), np.ones((xy.reshape(-1, 2).shape[0], 1))], 1)
            out, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), np.eye(3), self.distortion)
            return out.reshape(xy.shape)
        k1, k2, p1, p2, k3, k4, k5, k6 = d
        x, y = xy[..., 0], xy[..., 1]
        r2 = x * x + y * y
        radial = (1 + r2 * (k1 + r2 * (k2 + r2 * k3))) / (1 + r2 * (k4 + r2 * (k5 + r2 * k6)))
        xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
        yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
        return np.stack([xd, yd], axis=-1)

    def normalized_to_pixel(self, xy: np.ndarray) -> np.ndarray:
        """Distort and apply the intrinsics: normalised ``(x, y)`` (..., 2) to pixels ``uv_px`` (..., 2)."""
        xd = self.distort_normalized(xy)
        u = self.fx * xd[..., 0] + self.skew * xd[..., 1] + self.cx
        v = self.fy * xd[..., 1] + self.cy
        return np.stack([u, v], axis=-1)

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


# ---------------------------------------------------------------------- files
def _read_matrix(fs: cv2.FileStorage, key: str, path: str, required: bool = True):
    """The matrix under ``key`` (a number gives a 1x1 matrix), or None when it is absent and optional.

    Raises
    ------
    CalibrationError
        If the key is missing but required, or is not a well-formed ``!!opencv-matrix`` (a plain list,
        rows x cols that disagree with the data, negative sizes, an unknown ``dt``).
    """
    node = fs.getNode(key)
    if node.empty():
        if required:
            raise CalibrationError("missing; see io-formats.md for the expected keys", key, path)
        return None
    if node.isInt() or node.isReal():
        return np.array([[node.real()]])
    if not node.isMap():
        raise CalibrationError(
            "is not an !!opencv-matrix (a plain list or text); write it as an !!opencv-matrix with "
            "rows, cols, dt and data (io-formats.md)", key, path)
    _check_matrix_size(node, key, path)
    try:
        mat = node.mat()
    except cv2.error as exc:
        raise CalibrationError(
            f"is not a well-formed !!opencv-matrix ({_cv_detail(exc)}); check its dt (d for double) "
            "and data", key, path) from None
    if mat is None:
        raise CalibrationError("is not an !!opencv-matrix", key, path)
    return np.asarray(mat, dtype=float)


def _check_matrix_size(node, key: str, path: str) -> None:
    """Refuse rows or cols that are not positive integers, or that disagree with the data's length."""
    sizes = []
    for name in ("rows", "cols"):
        sub = node.getNode(name)
        value = sub.real() if sub.isInt() or sub.isReal() else None
        if value is None or not math.isfinite(value) or value != int(value) or value < 1:
            shown = "missing" if value is None else f"{value:g}"
            raise CalibrationError(f"{name} must be a positive integer, got {shown}", key, path)
        sizes.append(int(value))
    data = node.getNode("data")
    count = data.size() if data.isSeq() else None
    if count is not None and count != sizes[0] * sizes[1]:
        raise CalibrationError(
            f"rows x cols = {sizes[0]}x{sizes[1]} = {sizes[0] * sizes[1]} values, but data holds "
            f"{count}; make them agree", key, path)


def _image_size(node, key: str, path: str) -> int:
    """``image_width`` or ``image_height``: a positive whole number of pixels (NaN, infinities,
    fractions and values below 1 are refused, as :class:`CalibrationError` naming the key)."""
    if node.empty() or not (node.isInt() or node.isReal()):
        raise CalibrationError("missing or not a number", key, path)
    value = node.real()
    if not math.isfinite(value) or value != int(value) or value < 1:
        raise CalibrationError(f"must be a positive whole number of pixels, got {value:g}", key, path)
    return int(value)


def _cv_detail(exc: BaseException) -> str:
    """The last line of an OpenCV error message, without the source file and line."""
    text = str(exc).strip()
    last = text.splitlines()[-1].strip() if text else type(exc).__name__
    return last.split(" error: ", 1)[-1]


#: How far the principal point may lie outside the image, in image sizes (one image size each side).
PRINCIPAL_POINT_MARGIN_IMAGES = 1.0


def check_principal_point(K: np.ndarray, width_px: int, height_px: int, path: str | None = None) -> None:
    """Refuse a principal point farther than :data:`PRINCIPAL_POINT_MARGIN_IMAGES` image sizes outside
    the image (a real lens has it near the image centre; far off, it is a typo or a wrong unit).

    Raises
    ------
    CalibrationError
        Naming ``camera_matrix`` and the allowed range.
    """
    m = PRINCIPAL_POINT_MARGIN_IMAGES
    for value, size, name in ((K[0, 2], width_px, "cx"), (K[1, 2], height_px, "cy")):
        lo, hi = -m * size, (1 + m) * size
        if not lo <= value <= hi:
            raise CalibrationError(
                f"principal point {name} = {value:g} px lies far outside the {width_px}x{height_px} "
                f"image; it must lie within the image or within one image size of it "
                f"({lo:g}..{hi:g} px); check the calibration", "camera_matrix", path)


def load_calibration(path: str | os.PathLike) -> PinholeCamera:
    """Read a camera from an OpenCV ``FileStorage`` calibration YAML (io-formats.md).

    Keys: ``image_width``, ``image_height``, ``camera_matrix`` (3x3), ``distortion_coefficients``
    (1xN or Nx1) and, optionally, ``camera_pose`` (4x4, ``p_world = camera_pose @ p_camera``).

    Raises
    ------
    CalibrationError
        If the file is missing or unreadable, or a key is missing or has the wrong shape.
    """
    path = str(path)
    if not Path(path).is_file():
        raise CalibrationError("file not found; pass the path of an OpenCV calibration YAML", path=path)
    try:
        fs = cv2.FileStorage(path, cv2.FILE_STORAGE_READ)
    except (cv2.error, SystemError) as exc:
        raise CalibrationError(
            f"cannot be parsed as OpenCV FileStorage YAML ({_cv_detail(exc)})", path=path
        ) from None
    if not fs.isOpened():
        raise CalibrationError("cannot be opened as OpenCV FileStorage YAML", path=path)
    try:
        return _camera_from_storage(fs, path)
    except cv2.error as exc:  # e.g. a document whose top level is a list, not the keys
        raise CalibrationError(
            f"is not an OpenCV FileStorage mapping of the calibration keys ({_cv_detail(exc)})", path=path
        ) from None
    finally:
        fs.release()


def _camera_from_storage(fs: cv2.FileStorage, path: str) -> PinholeCamera:
    """The camera of an opened calibration (see :func:`load_calibration`)."""
    if not fs.root().isMap():
        raise CalibrationError("is not a mapping of the calibration keys (image_width, camera_matrix, ...)",
                               path=path)
    size = []
    for key in ("image_width", "image_height"):
        size.append(_image_size(fs.getNode(key), key, path))
    K = _read_matrix(fs, "camera_matrix", path)
    if K.shape != (3, 3):
        raise CalibrationError(f"expected a 3x3 matrix, got {K.shape}", "camera_matrix", path)
    dist = _read_matrix(fs, "distortion_coefficients", path, required=False)
    if dist is None:
        dist = np.zeros(5)
    elif 1 not in dist.shape:
        raise CalibrationError(
            f"expected a 1xN or Nx1 matrix, got {dist.shape}", "distortion_coefficients", path
        )
    pose = _read_matrix(fs, "camera_pose", path, required=False)
    if pose is not None and pose.shape != (4, 4):
        raise CalibrationError(f"expected a 4x4 matrix, got {pose.shape}", "camera_pose", path)
    try:
        camera = PinholeCamera(K, dist.ravel(), size[0], size[1], pose)
    except CalibrationError as exc:
        raise CalibrationError(str(exc), path=path) from None
    check_principal_point(camera.camera_matrix, camera.width_px, camera.height_px, path)
    return camera


def save_calibration(camera: PinholeCamera, path: str | os.PathLike) -> None:
    """Write ``camera`` as an OpenCV ``FileStorage`` YAML, atomically."""
    with atomic_path(path, suffix=".yaml") as tmp:
        fs = cv2.FileStorage(str(tmp), cv2.FILE_STORAGE_WRITE)
        fs.write("image_width", camera.width_px)
        fs.write("image_height", camera.height_px)
        fs.write("camera_matrix", np.asarray(camera.camera_matrix, dtype=np.float64))
        fs.write("distortion_coefficients", camera.distortion.reshape(1, -1).astype(np.float64))
        if camera.transform_camera_to_world is not None:
            fs.write("camera_pose", np.asarray(camera.transform_camera_to_world, dtype=np.float64))
        fs.release()
