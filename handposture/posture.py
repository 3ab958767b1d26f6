"""Values of a hand posture: the wrist pose and the finger angles (26 degrees of freedom)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import so3
from .errors import KinematicsError
from .kinematics import full_angles, hand_points_camera
from .model import FINGER_NAMES, HandModel
from .values import freeze


def _frozen(value, shape, name) -> np.ndarray:
    array = np.array(value, dtype=float)
    if array.shape != shape:
        raise KinematicsError(f"{name} must have shape {shape}, got {array.shape}")
    return freeze(array)


@dataclass(frozen=True)
class WristPose:
    """The hand frame's pose in the camera frame: ``p_camera = rotation @ p_hand + translation_m``.

    Attributes
    ----------
    rotation:
        Shape (3, 3), a proper rotation.
    translation_m:
        Shape (3,), metres.
    """

    rotation: np.ndarray
    translation_m: np.ndarray

    def __post_init__(self):
        object.__setattr__(self, "rotation", _frozen(self.rotation, (3, 3), "rotation"))
        object.__setattr__(self, "translation_m", _frozen(self.translation_m, (3,), "translation_m"))

    @property
    def matrix(self) -> np.ndarray:
        """Homogeneous 4x4 ``transform_hand_to_camera``."""
        T = np.eye(4)
        T[:3, :3] = self.rotation
        T[:3, 3] = self.translation_m
        return T

    def apply(self, points_hand_m: np.ndarray) -> np.ndarray:
        """Hand-frame points (..., 3) to the camera frame."""
        return np.asarray(points_hand_m, dtype=float) @ self.rotation.T + self.translation_m

    @staticmethod
    def identity() -> WristPose:
        return WristPose(np.eye(3), np.zeros(3))


@dataclass(frozen=True)
class HandPosture:
    """A full posture: wrist pose and, per finger from thumb to little, ``(q0, q1, q2)`` in radians.

    ``q3`` is not stored: it follows ``q2`` by the coupling of the model (see :func:`full_angles`).
    """

    wrist: WristPose
    angles_rad: np.ndarray

    def __post_init__(self):
        object.__setattr__(self, "angles_rad", _frozen(self.angles_rad, (5, 3), "angles_rad"))

    def points_camera(self, model: HandModel) -> tuple[np.ndarray, np.ndarray]:
        """Finger points (5, 4, 3) and palm markers (3, 3) in the camera frame."""
        return hand_points_camera(model, self.wrist.rotation, self.wrist.translation_m,
                                  self.angles_rad)

    def angles_deg_dict(self, model: HandModel) -> dict[str, list[float]]:
        """``{finger: [q0, q1, q2, q3]}`` in degrees, as the posture track writes them."""
        q = np.degrees(full_angles(model, self.angles_rad))
        return {name: q[i].tolist() for i, name in enumerate(FINGER_NAMES)}

    def as_vector(self, model: HandModel) -> np.ndarray:
        """The 26-vector: rotation vector (3), translation (3), then q0..q3 per finger (20), radians."""
        return np.concatenate([so3.log(self.wrist.rotation), self.wrist.translation_m,
                               full_angles(model, self.angles_rad).ravel()])


def rotation_angle_deg(Ra: np.ndarray, Rb: np.ndarray) -> np.ndarray:
    """Geodesic angle between rotations (..., 3, 3), in degrees: ``|log(Ra^T Rb)|``.

    :func:`handposture.so3.angle` in degrees, the one the project uses: ``acos((tr(Ra^T Rb) - 1) / 2)``
    in exact arithmetic, but computed with ``atan2`` so it keeps its precision near 0 and 180 degrees.
    """
    return np.degrees(so3.angle(Ra, Rb))
