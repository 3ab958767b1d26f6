"""Forward kinematics of the whole hand on plain floats, for the tracker's per-frame calls."""

from __future__ import annotations

import math

import numpy as np

from .model import HandModel


class HandPointsFK:
    """Forward kinematics of all five fingers and the markers, on plain floats.

    The same maths as :func:`handposture.kinematics.hand_points_camera` (see that module), written
    once for the five fingers instead of once per finger, for the tracker's per-frame calls. In the
    finger's plane, with ``psi = (0, q2, q2 + q3)``, ``a_k = sum_{j<=k} d_j cos psi_j`` and
    ``b_k = sum_{j<=k} d_j sin psi_j``; a planar finger turns ``(a, b)`` by ``q1`` in its (x, y)
    plane, the thumb turns ``a`` by ``q1`` about z and bends ``b`` along -z:

    .. math::

        x = d_0 + a \\cos q_1 - [\\text{planar}]\\, b \\sin q_1, \\quad
        y = a \\sin q_1 + [\\text{planar}]\\, b \\cos q_1, \\quad
        z = -[\\text{thumb}]\\, b,

    then ``R_Y(q0)`` into the hand frame and ``R p + t`` into the camera frame. :meth:`hand` is
    the array form (hand frame); :meth:`__call__` the same on plain floats (twenty points cost
    fewer Python operations than NumPy calls).
    """

    def __init__(self, model: HandModel):
        L = np.array([f.lengths_m for f in model.fingers], float)  # (5, 4)
        self.d0 = L[:, 0:1]
        self.d = L[:, 1:]  # (5, 3)
        self.coupling = np.array([f.coupling for f in model.fingers], float)
        self.thumb = np.array([f.is_thumb for f in model.fingers], float)[:, None]
        self.planar = 1.0 - self.thumb
        self.markers = np.asarray(model.markers_hand_m, float)
        # Plain-float constants for __call__: (d0, d1, d2, d3, 1 + coupling, is_thumb) per finger.
        self._fingers = [(float(f.lengths_m[0]), float(f.lengths_m[1]), float(f.lengths_m[2]),
                          float(f.lengths_m[3]), 1.0 + float(f.coupling), bool(f.is_thumb))
                         for f in model.fingers]
        self._markers = self.markers.tolist()

    def hand(self, angles_rad: np.ndarray) -> np.ndarray:
        """Finger points O, J1, J2, M in the hand frame, (5, 3) angles -> (5, 4, 3)."""
        q = np.asarray(angles_rad, float)
        q0, q1, q2 = q[:, 0:1], q[:, 1:2], q[:, 2]
        psi = np.stack([np.zeros(5), q2, q2 * (1.0 + self.coupling)], axis=1)  # (5, 3)
        a = np.cumsum(self.d * np.cos(psi), axis=1)
        b = np.cumsum(self.d * np.sin(psi), axis=1)
        c1, s1 = np.cos(q1), np.sin(q1)
        x = np.concatenate([self.d0, self.d0 + a * c1 - self.planar * b * s1], axis=1)  # (5, 4)
        y = np.concatenate([np.zeros((5, 1)), a * s1 + self.planar * b * c1], axis=1)
        z = np.concatenate([np.zeros((5, 1)), -self.thumb * b], axis=1)
        c0, s0 = np.cos(q0), np.sin(q0)
        return np.stack([c0 * x + s0 * z, y, -s0 * x + c0 * z], axis=-1)

    def __call__(self, rotation: np.ndarray, translation_m: np.ndarray, angles_rad: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
        """``(fingers_camera_m (5, 4, 3), markers_camera_m (3, 3))`` for one wrist pose."""
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = np.asarray(rotation, float).tolist()
        tx, ty, tz = np.asarray(translation_m, float).tolist()
        # Plain floats (five fingers of four points: fewer operations than NumPy calls).
        cos, sin = math.cos, math.sin
        fingers = []
        for (d0, d1, d2, d3, k3, thumb), (q0, q1, q2) in zip(self._fingers,
                                                             np.asarray(angles_rad, float).tolist(),
                                                             strict=True):
            c2, s2, c3, s3 = cos(q2), sin(q2), cos(q2 * k3), sin(q2 * k3)
            a1, a2 = d1, d1 + d2 * c2
            a3 = a2 + d3 * c3
            b2 = d2 * s2
            b3 = b2 + d3 * s3
            c1, s1, c0, s0 = cos(q1), sin(q1), cos(q0), sin(q0)
            pts = [(c0 * d0, 0.0, -s0 * d0)]
            for a, b in ((a1, 0.0), (a2, b2), (a3, b3)):
                if thumb:
                    x, y, z = d0 + a * c1, a * s1, -b
                else:
                    x, y, z = d0 + a * c1 - b * s1, a * s1 + b * c1, 0.0
                pts.append((c0 * x + s0 * z, y, -s0 * x + c0 * z))
            fingers.append([(r00 * x + r01 * y + r02 * z + tx, r10 * x + r11 * y + r12 * z + ty,
                             r20 * x + r21 * y + r22 * z + tz) for x, y, z in pts])
        markers = [(r00 * x + r01 * y + r02 * z + tx, r10 * x + r11 * y + r12 * z + ty,
                    r20 * x + r21 * y + r22 * z + tz) for x, y, z in self._markers]
        return np.array(fingers), np.array(markers)
