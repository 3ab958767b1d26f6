"""The thumb from its tip cue: line of sight meets the thumb's plane of motion, closed-form IK (3.4).

The thumb's last two phalanges turn about the axis ``y_1`` of the frame after ``R[Y, q0] T[x, d0]
R[z, q1]``, so ``J1``, ``J2`` and ``M`` lie in the plane through the knuckle ``O = R_Y(q0) (d0, 0, 0)``
with normal

.. math::

    n(q_0, q_1) = R_Y(q_0) (-\\sin q_1, \\cos q_1, 0).

With the predicted ``(q0, q1)``, the line of sight ``o + lambda d`` (hand frame) meets it at
``lambda = n . (O - o) / n . d``; the closed-form IK of :func:`handposture.ik.thumb_ik` then gives
all three angles of that point (nearest the prediction among its solutions). When the point is out
of reach, the line of sight is sampled around it and the reachable point whose angles are nearest
the prediction is kept; if none is reachable, the one nearest the reachable set (smallest IK
distance). A reachable result lies on the line of sight, so it reprojects onto the cue.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .ik import thumb_ik
from .model import HandModel


@dataclass(frozen=True)
class ThumbFit:
    """Thumb angles ``(q0, q1, q2)`` (3,), whether the tip was reached, and the IK distance (m)."""

    q_rad: np.ndarray
    reachable: bool
    distance_m: float
    depth_m: float


class ThumbSolver:
    """Fits the thumb to the line of sight of its tip cue."""

    def __init__(self, model: HandModel, samples: int = 41, search_m: float = 0.08):
        self.finger = model.fingers[0]
        self.samples = int(samples)
        self.search_m = float(search_m)

    def plane(self, q_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Point ``O`` and unit normal of the plane of motion for ``(q0, q1, .)``, hand frame."""
        q0, q1 = float(q_rad[0]), float(q_rad[1])
        c, s = np.cos(q0), np.sin(q0)
        d0 = self.finger.lengths_m[0]
        O = np.array([c * d0, 0.0, -s * d0])
        n_local = np.array([-np.sin(q1), np.cos(q1), 0.0])
        n = np.array([c * n_local[0] + s * n_local[2], n_local[1], -s * n_local[0] + c * n_local[2]])
        return O, n

    def fit(self, rotation: np.ndarray, translation_m: np.ndarray, ray_camera: np.ndarray,
            predicted_rad: np.ndarray | None = None) -> ThumbFit:
        """Thumb angles from the unit line of sight ``ray_camera`` (3,) of its tip cue."""
        R = np.asarray(rotation, float)
        t = np.asarray(translation_m, float)
        pred = self.finger.rest_rad if predicted_rad is None else np.asarray(predicted_rad, float)
        o = -(R.T @ t)
        d = R.T @ np.asarray(ray_camera, float)
        O, n = self.plane(pred)
        nd = float(n @ d)
        lam = float(n @ (O - o)) / nd if abs(nd) > 1e-9 else np.nan
        if np.isfinite(lam) and lam > 0:
            res = thumb_ik(self.finger, o + lam * d, q_hint_rad=pred)
            if bool(res.reachable):
                return ThumbFit(res.q_rad, True, 0.0, lam)
        else:
            # The line of sight runs along the plane: search around the wrist's depth instead.
            lam = float(d @ (-o))
        lams = lam + np.linspace(-self.search_m, self.search_m, self.samples)
        lams = lams[lams > 0]
        res = thumb_ik(self.finger, o[None, :] + lams[:, None] * d[None, :], q_hint_rad=pred)
        if np.any(res.reachable):
            span = self.finger.upper_rad - self.finger.lower_rad
            cost = np.sum(((res.q_rad - pred) / span) ** 2, axis=1) + np.where(res.reachable, 0.0, np.inf)
            k = int(np.argmin(cost))
            return ThumbFit(res.q_rad[k], True, 0.0, float(lams[k]))
        k = int(np.argmin(res.distance_m))
        return ThumbFit(res.q_rad[k], False, float(res.distance_m[k]), float(lams[k]))
