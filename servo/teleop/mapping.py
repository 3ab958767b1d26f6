"""The master-slave setup: where the glove camera is, and how the operator's world maps to the robot's.

A :class:`ServoSetup` is read from a small TOML file (``servo/data/setup_default.toml`` documents
every key and is the default). The mapping is a similarity transform

.. math::

    p_{robot} = o + s\\, R\\, p_{operator}, \\qquad R_{robot} = R\\, R_{operator},

with offset ``o`` (metres), scale ``s`` and rotation ``R``.
"""

from __future__ import annotations

import itertools
import math
import os
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from handposture import so3
from handposture.camera import PinholeCamera
from handposture.values import frozen_array
from robots.camera import look_at
from robots.errors import RobotCameraError

from ..errors import SetupFileError


def rotation_xyz_deg(angles_deg) -> np.ndarray:
    """``Rz(c) @ Ry(b) @ Rx(a)`` for ``angles_deg = (a, b, c)``."""
    a, b, c = np.radians(np.asarray(angles_deg, dtype=float))
    ca, sa, cb, sb, cc, sc = np.cos(a), np.sin(a), np.cos(b), np.sin(b), np.cos(c), np.sin(c)
    rx = np.array([[1, 0, 0], [0, ca, -sa], [0, sa, ca]])
    ry = np.array([[cb, 0, sb], [0, 1, 0], [-sb, 0, cb]])
    rz = np.array([[cc, -sc, 0], [sc, cc, 0], [0, 0, 1]])
    return rz @ ry @ rx


def look_at_pose(eye, target, up, path: str | None = None) -> np.ndarray:
    """Camera-to-world pose (4, 4) of a camera at ``eye`` looking at ``target``, ``up`` at the top of
    the image (:func:`robots.camera.look_at`); a degenerate view is a :class:`SetupFileError`."""
    try:
        return look_at(eye, target, up)
    except RobotCameraError as exc:
        raise SetupFileError(str(exc), key="hand_camera", path=path) from None


@dataclass(frozen=True)
class ServoSetup:
    """Master-slave setup (see module docstring).

    Attributes
    ----------
    transform_handcam_to_operator:
        Default glove camera pose in the operator's world (4, 4), used when its calibration has none.
    scale, rotation, offset_m:
        The mapping operator -> robot: scalar, (3, 3), (3,).
    max_speed_m_s, max_angular_speed_rad_s:
        Desired-trajectory steps faster than these between tracked frames are jumps.
    max_gap_s:
        Longest run of frames that are not ok bridged by interpolation (longer: the pose is held).
    aperture_margin_m:
        Added to the gap between the thumb and index tip surfaces to get the gripper aperture.
    hand_smoothing_s:
        Standard deviation (seconds) of the smoothing of the thumb-index grasp geometry in the hand
        frame (:func:`servo.teleop.desired.smooth_hand_grasps`), and of the average over the frames
        before a closing's onset that the closing hold keeps (:func:`servo.teleop.grasp.settled_grasp`);
        0 for none.
    axis_min_gap_m:
        Below this distance between the thumb and index tip centres the closing axis is held
        (:func:`servo.teleop.desired.hold_closing_axis`); 0 for never.
    axis_smoothing_s:
        Time constant (seconds) of the causal fusion of the thumb and index tips that gives the
        closing axis' direction (:mod:`servo.teleop.tip_fusion`); 0 for each frame's own tips.
    hand_camera_target_m:
        Where the operator shows the grasp, operator's world (the default pose looks at it).
    hand_camera_position_range_m, hand_camera_aim_range_deg:
        The range the glove camera may stand in (:meth:`hand_camera_pose`): each coordinate of its
        position within ``±`` the first of the default, its view turned by up to the second about an
        axis across it; 0 and 0: always the default pose.
    """

    transform_handcam_to_operator: np.ndarray
    scale: float
    rotation: np.ndarray
    offset_m: np.ndarray
    max_speed_m_s: float
    max_angular_speed_rad_s: float
    max_gap_s: float
    aperture_margin_m: float
    hand_smoothing_s: float = 0.0
    axis_min_gap_m: float = 0.0
    axis_smoothing_s: float = 0.0
    hand_camera_target_m: np.ndarray | None = None
    hand_camera_position_range_m: float = 0.0
    hand_camera_aim_range_deg: float = 0.0

    def __post_init__(self):
        for name, shape in (("transform_handcam_to_operator", (4, 4)), ("rotation", (3, 3)),
                            ("offset_m", (3,))):
            value = frozen_array(getattr(self, name))
            if value.shape != shape:
                raise SetupFileError(f"{name} must have shape {shape}, got {value.shape}")
            object.__setattr__(self, name, value)
        if self.hand_camera_target_m is not None:
            object.__setattr__(self, "hand_camera_target_m", frozen_array(self.hand_camera_target_m))

    def hand_camera_pose(self, rng: np.random.Generator | None = None) -> np.ndarray:
        """The glove camera's pose in the operator's world (4, 4): the default, or with ``rng`` one
        drawn within the stated range: the centre moved by ``U(-r, r)`` per coordinate and the axes
        turned, ``R' = R exp([a u]_x)``, by ``a ~ U(0, aim)`` about a random unit axis ``u`` across
        the view (in the camera's x-y plane)."""
        T = np.array(self.transform_handcam_to_operator, dtype=float)
        r, aim = self.hand_camera_position_range_m, math.radians(self.hand_camera_aim_range_deg)
        if rng is None or (r == 0 and aim == 0):
            return T
        T[:3, 3] += rng.uniform(-r, r, 3)
        phi = rng.uniform(0.0, 2 * math.pi)
        T[:3, :3] = T[:3, :3] @ so3.exp(rng.uniform(0.0, aim) * np.array([math.cos(phi), math.sin(phi), 0.0]))
        return T

    def hand_camera_extremes(self) -> list[np.ndarray]:
        """The range's extreme poses (4, 4): every corner of the position box with the view turned by
        the largest angle about the camera's x and y axes (both signs), and the default pose."""
        T0 = np.array(self.transform_handcam_to_operator, dtype=float)
        r, aim = self.hand_camera_position_range_m, math.radians(self.hand_camera_aim_range_deg)
        out = [T0]
        for corner in itertools.product((-r, r), repeat=3):
            for w in ((aim, 0.0, 0.0), (-aim, 0.0, 0.0), (0.0, aim, 0.0), (0.0, -aim, 0.0)):
                T = T0.copy()
                T[:3, 3] += corner
                T[:3, :3] = T0[:3, :3] @ so3.exp(np.array(w))
                out.append(T)
        return out

    def transform_operator_to_robot(self) -> np.ndarray:
        """The mapping as a 4x4 matrix ``[[s R, o], [0, 1]]`` (a similarity when ``s != 1``)."""
        T = np.eye(4)
        T[:3, :3] = self.scale * self.rotation
        T[:3, 3] = self.offset_m
        return T

    def transform_handcam_to_robot(
        self, hand_camera: PinholeCamera | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Glove-camera frame to robot world: ``(M, R)`` with ``p_robot = M[:3,:3] p + M[:3,3]`` (a
        similarity, positions scaled) and ``R`` the pure rotation applied to orientations."""
        cam_pose = (hand_camera.transform_camera_to_world
                    if hand_camera is not None and hand_camera.transform_camera_to_world is not None
                    else self.transform_handcam_to_operator)
        M = self.transform_operator_to_robot() @ cam_pose
        return M, self.rotation @ cam_pose[:3, :3]


def check_hand_camera_range(setup: ServoSetup, camera: PinholeCamera, margin_frac: float = 0.1) -> None:
    """Refuse a glove-camera range that can put the shown grasp out of the camera's view.

    At every extreme pose of the range (:meth:`ServoSetup.hand_camera_extremes`) the grasp target
    must lie in front of the camera and project at least ``margin_frac`` of the image's width and
    height inside its border.

    Raises
    ------
    SetupFileError
        Naming the range and where the target lands.
    """
    if setup.hand_camera_target_m is None:
        return
    target = np.append(np.asarray(setup.hand_camera_target_m, float), 1.0)
    mu, mv = margin_frac * camera.width_px, margin_frac * camera.height_px
    for T in setup.hand_camera_extremes():
        p = np.linalg.inv(T) @ target
        uv = camera.project(p[None, :3])[0] if p[2] > 0 else None
        w, h = camera.width_px, camera.height_px
        if uv is None or not (mu <= uv[0] <= w - 1 - mu and mv <= uv[1] <= h - 1 - mv):
            where = "behind the camera" if uv is None else f"at ({uv[0]:.0f}, {uv[1]:.0f}) px"
            raise SetupFileError(
                f"the glove-camera range (position_range_m = {setup.hand_camera_position_range_m:g}, "
                f"aim_range_deg = {setup.hand_camera_aim_range_deg:g}) can put the shown grasp out of the "
                f"{w}x{h} view (it lands {where}); narrow the range", key="hand_camera")


def _number(table: dict, key: str, dotted: str, path: str, positive: bool = False,
            nonneg: bool = False) -> float:
    if key not in table:
        raise SetupFileError("missing", key=dotted, path=path)
    value = table[key]
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise SetupFileError(f"expected a finite number, got {value!r}", key=dotted, path=path)
    if positive and value <= 0:
        raise SetupFileError(f"must be positive, got {value!r}", key=dotted, path=path)
    if nonneg and value < 0:
        raise SetupFileError(f"must be zero or positive, got {value!r}", key=dotted, path=path)
    return float(value)


def _vector(table: dict, key: str, dotted: str, path: str) -> np.ndarray:
    if key not in table:
        raise SetupFileError("missing", key=dotted, path=path)
    try:
        value = np.array(table[key], dtype=float)
    except (TypeError, ValueError):
        raise SetupFileError(f"expected three numbers, got {table[key]!r}", key=dotted, path=path) from None
    if value.shape != (3,) or not np.all(np.isfinite(value)):
        raise SetupFileError(f"expected three finite numbers, got {table[key]!r}", key=dotted, path=path)
    return value


def _table(data: dict, key: str, path: str) -> dict:
    value = data.get(key)
    if not isinstance(value, dict):
        raise SetupFileError("missing table", key=key, path=path)
    return value


def setup_from_dict(data: dict, path: str = "<setup>") -> ServoSetup:
    """Validate the parsed TOML; missing keys are taken from the default setup."""
    cam = _table(data, "hand_camera", path)
    mapping = _table(data, "mapping", path)
    desired = _table(data, "desired", path)
    target = _vector(cam, "look_at_m", "hand_camera.look_at_m", path)
    pose = look_at_pose(_vector(cam, "position_m", "hand_camera.position_m", path), target,
                        _vector(cam, "up", "hand_camera.up", path), path)
    return ServoSetup(
        transform_handcam_to_operator=pose,
        hand_camera_target_m=target,
        hand_camera_position_range_m=_number(cam, "position_range_m", "hand_camera.position_range_m", path,
                                             nonneg=True) if "position_range_m" in cam else 0.0,
        hand_camera_aim_range_deg=_number(cam, "aim_range_deg", "hand_camera.aim_range_deg", path,
                                          nonneg=True) if "aim_range_deg" in cam else 0.0,
        scale=_number(mapping, "scale", "mapping.scale", path, positive=True),
        rotation=rotation_xyz_deg(_vector(mapping, "rotation_deg", "mapping.rotation_deg", path)),
        offset_m=_vector(mapping, "offset_m", "mapping.offset_m", path),
        max_speed_m_s=_number(desired, "max_speed_m_s", "desired.max_speed_m_s", path, positive=True),
        max_angular_speed_rad_s=math.radians(_number(desired, "max_angular_speed_deg_s",
                                                     "desired.max_angular_speed_deg_s", path, positive=True)),
        max_gap_s=_number(desired, "max_gap_s", "desired.max_gap_s", path, nonneg=True),
        aperture_margin_m=_number(desired, "aperture_margin_m", "desired.aperture_margin_m", path),
        hand_smoothing_s=_number(desired, "hand_smoothing_s", "desired.hand_smoothing_s", path, nonneg=True),
        axis_min_gap_m=_number(desired, "axis_min_gap_m", "desired.axis_min_gap_m", path, nonneg=True),
        axis_smoothing_s=_number(desired, "axis_smoothing_s", "desired.axis_smoothing_s", path, nonneg=True),
    )


def _default_dict() -> dict:
    text = resources.files("servo").joinpath("data/setup_default.toml").read_text("utf-8")
    return tomllib.loads(text)


def load_setup(path: str | os.PathLike | None = None) -> ServoSetup:
    """Read a setup TOML (``None``: the default). Tables and keys left out take the default values.

    Raises
    ------
    SetupFileError
        If the file is missing or not TOML, or a value is bad (the key is named).
    """
    data = _default_dict()
    if path is None:
        return setup_from_dict(data, "<default setup>")
    path_str = str(path)
    if not Path(path_str).is_file():
        raise SetupFileError(
            "file not found; pass the path of a setup TOML (see servo/data/setup_default.toml)", path=path_str
        )
    try:
        user = tomllib.loads(Path(path_str).read_text("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise SetupFileError(f"is not valid TOML ({exc})", path=path_str) from None
    for key, value in user.items():
        if key not in data:
            raise SetupFileError(f"unknown table; expected one of {sorted(data)}", key=key, path=path_str)
        if not isinstance(value, dict):
            raise SetupFileError("expected a table", key=key, path=path_str)
        for sub in value:
            if sub not in data[key]:
                raise SetupFileError(f"unknown key; expected one of {sorted(data[key])}",
                                     key=f"{key}.{sub}", path=path_str)
        data[key].update(value)
    return setup_from_dict(data, path_str)
