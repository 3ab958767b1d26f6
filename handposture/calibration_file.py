"""The calibration file of a camera: OpenCV FileStorage YAML, read and written with checks.

The file holds ``image_width`` and ``image_height`` (pixels), ``camera_matrix`` (3x3 intrinsics
``K``), optionally ``distortion_coefficients`` (OpenCV order, 4 to 14 values) and ``camera_pose``
(4x4 ``transform_camera_to_world``, metres). Every problem is reported as a
:class:`~handposture.errors.CalibrationError` naming the file and the key. The principal point must
lie within :data:`PRINCIPAL_POINT_MARGIN_IMAGES` image sizes of the image.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import cv2
import numpy as np

from .atomic import atomic_path
from .camera import PinholeCamera
from .errors import CalibrationError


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
