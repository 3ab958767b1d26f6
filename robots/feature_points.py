"""Gripper feature points: small sets of points fixed in the gripper's TCP frame, seen by the camera.

The sets are data (``robots/data/robots.toml``, table ``[robot.<name>.points.<n>]``): two points (the
paper's two white dots on top of the gripper), three non-collinear points (the proposed improvement,
which fixes the rotation about the line through the first two) and four for comparison.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from handposture.values import freeze

from .errors import RobotDataError


@dataclass(frozen=True)
class FeaturePointSet:
    """Points fixed in the TCP frame of a gripper.

    Attributes
    ----------
    name:
        Set name, the number of points as a string (``"2"``, ``"3"``, ``"4"``).
    points_tcp_m:
        Shape (n, 3): point ``i`` in the TCP frame, metres. Feature vectors stack the points in this
        order, ``s = (u_0, v_0, u_1, v_1, ...)``.
    """

    name: str
    points_tcp_m: np.ndarray

    def __post_init__(self):
        pts = np.array(self.points_tcp_m, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] < 2:
            raise RobotDataError(
                f"feature point set '{self.name}': expected a list of at least two [x, y, z] points, "
                f"got shape {pts.shape}"
            )
        if not np.all(np.isfinite(pts)):
            raise RobotDataError(f"feature point set '{self.name}': contains a non-finite value")
        if np.min(np.linalg.norm(pts[:, None] - pts[None], axis=-1) + np.eye(len(pts))) < 1e-3:
            raise RobotDataError(f"feature point set '{self.name}': two points are closer than 1 mm")
        if len(pts) >= 3:
            centred = pts - pts.mean(axis=0)
            if np.linalg.matrix_rank(centred, tol=1e-3) < 2:
                raise RobotDataError(
                    f"feature point set '{self.name}': the {len(pts)} points are collinear; move one "
                    "off the line so the set fixes the gripper's rotation"
                )
        object.__setattr__(self, "points_tcp_m", freeze(pts))

    @property
    def count(self) -> int:
        """Number of points ``n``; the feature vector has ``2 n`` entries."""
        return int(self.points_tcp_m.shape[0])

    def points_world(self, transform_tcp_to_world: np.ndarray) -> np.ndarray:
        """The points in the world for a TCP pose (4, 4): shape (n, 3), ``p_w = R p_tcp + t``."""
        T = np.asarray(transform_tcp_to_world, dtype=float)
        return self.points_tcp_m @ T[:3, :3].T + T[:3, 3]
