"""A desired feature trajectory ``s*(t)``, ``ṡ*(t)`` (:class:`FeatureTrajectory`), and the one of a
sampled TCP pose trajectory (:func:`feature_trajectory_from_poses`), ready for
:func:`servo.control.simulation.simulate`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from handposture.camera import PinholeCamera
from robots.feature_points import FeaturePointSet

from ..errors import DesiredFeatureError
from ._values import freeze_fields
from .features import project_gripper_points


@dataclass(frozen=True)
class FeatureTrajectory:
    """A desired feature trajectory ``s*(t)``, ``ṡ*(t)``, sampled at increasing times.

    Attributes
    ----------
    time_s:
        Sample times (T,), strictly increasing.
    s_px:
        Desired features (T, 2n), stacked as in :class:`GripperPointFeatures`.
    s_dot_px_s:
        Their rate (T, 2n), pixels per second (the feed-forward term).
    transform_tcp_to_world:
        The TCP poses (T, 4, 4) the features were made from, or ``None`` (then no pose errors are logged).
    aperture_m:
        Commanded gripper aperture (T,), or ``None`` (keep the current aperture).

    Between samples :meth:`at` interpolates linearly; before the first and after the last sample
    it holds the end values with zero rate.
    """

    time_s: np.ndarray
    s_px: np.ndarray
    s_dot_px_s: np.ndarray
    transform_tcp_to_world: np.ndarray | None = None
    aperture_m: np.ndarray | None = None

    def __post_init__(self):
        t = np.array(self.time_s, dtype=float)
        s = np.array(self.s_px, dtype=float)
        sd = np.array(self.s_dot_px_s, dtype=float)
        if t.ndim != 1 or t.size < 2 or np.any(np.diff(t) <= 0):
            raise DesiredFeatureError("time_s must be a 1-D array of at least 2 strictly increasing times")
        if s.ndim != 2 or s.shape[0] != t.size or s.shape[1] % 2 or s.shape != sd.shape:
            raise DesiredFeatureError(
                f"s_px and s_dot_px_s must both have shape (T, 2n) with T = {t.size}, got {s.shape} "
                f"and {sd.shape}")
        if not (np.all(np.isfinite(s)) and np.all(np.isfinite(sd))):
            raise DesiredFeatureError("desired features contain non-finite values")
        T = self.transform_tcp_to_world
        if T is not None and np.shape(T) != (t.size, 4, 4):
            raise DesiredFeatureError(f"transform_tcp_to_world must have shape ({t.size}, 4, 4)")
        if self.aperture_m is not None and np.shape(self.aperture_m) != t.shape:
            raise DesiredFeatureError(f"aperture_m must have shape ({t.size},)")
        freeze_fields(self, ("time_s", "s_px", "s_dot_px_s", "transform_tcp_to_world", "aperture_m"))

    @property
    def size(self) -> int:
        """Feature vector length ``2 n``."""
        return int(self.s_px.shape[1])

    @property
    def duration_s(self) -> float:
        return float(self.time_s[-1] - self.time_s[0])

    def check_in_image(self, camera: PinholeCamera, margin_px: float = 0.0) -> None:
        """Raise :class:`DesiredFeatureError` if a desired feature lies outside the image."""
        uv = self.s_px.reshape(len(self.time_s), -1, 2)
        inside = camera.in_image(uv, margin_px)
        if not np.all(inside):
            k, i = np.argwhere(~inside)[0]
            raise DesiredFeatureError(
                f"desired feature of point {i} at t = {self.time_s[k]:.3f} s is at "
                f"{np.round(uv[k, i], 1).tolist()} px, outside the {camera.width_px}x{camera.height_px} "
                f"image (margin {margin_px} px); bring the desired trajectory into the camera's view")

    def index(self, t_s: float) -> tuple[int, float]:
        """``(k, w)`` with ``time_s[k] <= t < time_s[k+1]`` and interpolation weight ``w`` in [0, 1]."""
        ts = self.time_s
        if t_s <= ts[0]:
            return 0, 0.0
        if t_s >= ts[-1]:
            return len(ts) - 2, 1.0
        k = int(np.searchsorted(ts, t_s, side="right")) - 1
        return k, float((t_s - ts[k]) / (ts[k + 1] - ts[k]))

    def at(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """``(s*, ṡ*)`` at time ``t_s``, linearly interpolated (zero rate outside the time range)."""
        k, w = self.index(t_s)
        s = (1.0 - w) * self.s_px[k] + w * self.s_px[k + 1]
        if t_s <= self.time_s[0] or t_s >= self.time_s[-1]:
            return s, np.zeros(self.size)
        return s, (1.0 - w) * self.s_dot_px_s[k] + w * self.s_dot_px_s[k + 1]

    def pose_at(self, t_s: float) -> np.ndarray | None:
        """The desired TCP pose at ``t_s`` (nearest earlier sample's pose interpolated on SE(3))."""
        if self.transform_tcp_to_world is None:
            return None
        k, w = self.index(t_s)
        a = pin.SE3(self.transform_tcp_to_world[k])
        b = pin.SE3(self.transform_tcp_to_world[k + 1])
        return (a * pin.exp6(w * pin.log6(a.actInv(b)))).homogeneous

    def aperture_at(self, t_s: float) -> float | None:
        """The commanded aperture at ``t_s``, or ``None``."""
        if self.aperture_m is None:
            return None
        k, w = self.index(t_s)
        return float((1.0 - w) * self.aperture_m[k] + w * self.aperture_m[k + 1])


def feature_trajectory_from_poses(camera: PinholeCamera, point_set: FeaturePointSet, time_s: np.ndarray,
                                  transform_tcp_to_world: np.ndarray, aperture_m: np.ndarray | None = None,
                                  margin_px: float = 0.0) -> FeatureTrajectory:
    """Desired features along a sampled TCP pose trajectory.

    ``s*_k`` is the projection of the point set at pose ``k``; its rate ``ṡ*_k`` is the second-order
    finite difference in time (:func:`numpy.gradient`, one-sided at the ends). Sample at the control
    rate or faster for an accurate feed-forward.

    Parameters
    ----------
    camera, point_set:
        The robot camera and the gripper feature points.
    time_s:
        Sample times (T,), strictly increasing.
    transform_tcp_to_world:
        Desired TCP poses (T, 4, 4) in the world frame.
    aperture_m:
        Optional gripper aperture command (T,).
    margin_px:
        Every desired feature must lie at least this far inside the image.

    Raises
    ------
    DesiredFeatureError
        A desired point is behind the camera or outside the image, or the arrays disagree in shape.
    """
    t = np.asarray(time_s, dtype=float)
    T = np.asarray(transform_tcp_to_world, dtype=float)
    if T.shape != (t.size, 4, 4):
        raise DesiredFeatureError(
            f"transform_tcp_to_world must have shape ({t.size}, 4, 4) to match time_s, got {T.shape}")
    if t.size < 2 or np.any(np.diff(t) <= 0):
        raise DesiredFeatureError("time_s must hold at least 2 strictly increasing times")
    s = project_gripper_points(camera, point_set, T, margin_px=margin_px)
    s_dot = np.gradient(s, t, axis=0, edge_order=2 if t.size > 2 else 1)
    return FeatureTrajectory(t, s, s_dot, T, aperture_m)
