"""The thumb from its tip cue: line of sight meets the thumb's plane of motion, closed-form IK (3.4).

The thumb's last two phalanges turn about the axis ``y_1`` of the frame after ``R[Y, q0] T[x, d0]
R[z, q1]``, so ``J1``, ``J2`` and ``M`` lie in the plane through the knuckle ``O = R_Y(q0) (d0, 0, 0)``
with normal

.. math::

    n(q_0, q_1) = R_Y(q_0) (-\\sin q_1, \\cos q_1, 0).

With the predicted ``(q0, q1)``, the line of sight ``o + lambda d`` (hand frame) meets it at
``lambda = n . (O - o) / n . d``; the closed-form IK of :func:`handposture.thumb_ik.thumb_ik` then gives
all three angles of that point (nearest the prediction among its solutions). When the point is out
of reach, the line of sight is sampled around it and the reachable point whose angles are nearest
the prediction is kept; if none is reachable, the one nearest the reachable set (smallest IK
distance). A reachable result lies on the line of sight, so it reprojects onto the cue.

Per frame the thumb is one point: its closed-form IK (the quartic in ``u = cos q2`` of
:mod:`handposture.ik`, then ``q1``, ``q0``, then two Newton steps on the tip with the analytic
Jacobian) runs on plain floats (:func:`thumb_ik_point`); the vectorised
:func:`handposture.thumb_ik.thumb_ik` serves the search along the line of sight when that point is out
of reach.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .ik import REACH_TOL_M
from .model import FingerModel, HandModel
from .thumb_ik import thumb_ik

#: Samples of the line of sight for the thumb tip's depth spread (ThumbSolver.depth_moments).
SPREAD_SAMPLES = 13


def _thumb_tip(d, q0: float, q1: float, q2: float):
    """Thumb tip in the hand frame and its Jacobian columns, plain floats (``q3 = q2``)."""
    d0, d1, d2, d3 = d
    c2, s2, c22, s22 = math.cos(q2), math.sin(q2), math.cos(2 * q2), math.sin(2 * q2)
    A = d1 + d2 * c2 + d3 * c22
    B = d2 * s2 + d3 * s22
    dA = -d2 * s2 - 2 * d3 * s22
    dB = d2 * c2 + 2 * d3 * c22
    c1, s1, c0, s0 = math.cos(q1), math.sin(q1), math.cos(q0), math.sin(q0)
    x, y, z = d0 + A * c1, A * s1, -B
    tip = (c0 * x + s0 * z, y, -s0 * x + c0 * z)
    j0 = (-s0 * x + c0 * z, 0.0, -c0 * x - s0 * z)
    x1, y1 = -A * s1, A * c1
    j1 = (c0 * x1, y1, -s0 * x1)
    x2, y2, z2 = dA * c1, dA * s1, -dB
    j2 = (c0 * x2 + s0 * z2, y2, -s0 * x2 + c0 * z2)
    return tip, j0, j1, j2


def _solve3(j0, j1, j2, r):
    """Solve ``[j0 j1 j2] x = r`` (columns) by Cramer's rule; None when singular."""
    def det(a, b, c):
        return (a[0] * (b[1] * c[2] - b[2] * c[1]) - b[0] * (a[1] * c[2] - a[2] * c[1])
                + c[0] * (a[1] * b[2] - a[2] * b[1]))
    D = det(j0, j1, j2)
    if abs(D) < 1e-18:
        return None
    return det(r, j1, j2) / D, det(j0, r, j2) / D, det(j0, j1, r) / D


def thumb_ik_point(finger: FingerModel, tip_hand_m, q_hint_rad) -> np.ndarray | None:
    """Closed-form thumb IK of one tip (3,), within the limits and nearest the hint; None if none.

    Same solutions as :func:`handposture.thumb_ik.thumb_ik` for a reachable tip (the quartic's real
    roots, each polished on the tip position); None sends the caller to that function for the
    nearest reachable posture.
    """
    if finger.coupling != 1.0:
        return None
    d = tuple(float(v) for v in finger.lengths_m)
    d0, d1, d2, d3 = d
    px, py, pz = (float(v) for v in tip_hand_m)
    P2 = px * px + py * py + pz * pz
    a2, a1, a0 = 2 * d3, d2, d1 - d3
    r2, r1, r0 = 4 * d1 * d3, 2 * (d1 * d2 + d2 * d3), d1**2 + d2**2 + d3**2 - 2 * d1 * d3
    w2, w1, w0 = -r2 / (2 * d0), -r1 / (2 * d0), (P2 - d0**2 - r0) / (2 * d0)
    coeffs = [a2 * a2 - w2 * w2, 2 * a2 * a1 - 2 * w2 * w1, a1 * a1 + 2 * a2 * a0 - (w1 * w1 + 2 * w2 * w0),
              2 * a1 * a0 - 2 * w1 * w0, a0 * a0 - w0 * w0 - py * py]
    lo = [float(v) for v in finger.lower_rad]
    hi = [float(v) for v in finger.upper_rad]
    hint = [float(v) for v in q_hint_rad]
    best, best_d = None, math.inf
    for root in np.roots(coeffs):
        if abs(root.imag) > 1e-5 * max(1.0, abs(root.real)) or abs(root.real) > 1.0 + 1e-5:
            continue
        a = math.acos(max(-1.0, min(1.0, float(root.real))))
        for q2 in (a, -a):
            A = d1 + d2 * math.cos(q2) + d3 * math.cos(2 * q2)
            B = d2 * math.sin(q2) + d3 * math.sin(2 * q2)
            W = (P2 - d0 * d0 - A * A - B * B) / (2 * d0)
            sg = 1.0 if A >= 0 else -1.0
            q1 = math.atan2(sg * py, sg * W)
            q0 = math.atan2(-pz, px) - math.atan2(B, d0 + A * math.cos(q1))
            q0 = (q0 + math.pi) % (2 * math.pi) - math.pi
            q = [q0, q1, q2]
            for _ in range(3):
                tip, j0, j1, j2 = _thumb_tip(d, *q)
                r = (px - tip[0], py - tip[1], pz - tip[2])
                if r[0] * r[0] + r[1] * r[1] + r[2] * r[2] < 1e-24:
                    break
                step = _solve3(j0, j1, j2, r)
                if step is None:
                    break
                q = [q[0] + step[0], q[1] + step[1], q[2] + step[2]]
            if any(q[k] < lo[k] - 1e-6 or q[k] > hi[k] + 1e-6 for k in range(3)):
                continue
            q = [min(max(q[k], lo[k]), hi[k]) for k in range(3)]
            tip = _thumb_tip(d, *q)[0]
            if (tip[0] - px) ** 2 + (tip[1] - py) ** 2 + (tip[2] - pz) ** 2 > REACH_TOL_M**2:
                continue
            dist = sum((q[k] - hint[k]) ** 2 for k in range(3))
            if dist < best_d:
                best, best_d = q, dist
    return None if best is None else np.array(best)


@dataclass(frozen=True)
class ThumbFit:
    """Thumb angles ``(q0, q1, q2)`` (3,), whether the tip was reached, the IK distance (m), the
    distance of the tip along its line of sight (m) and, where computed, its standard deviation over
    the reachable part of the line of sight (m; NaN otherwise)."""

    q_rad: np.ndarray
    reachable: bool
    distance_m: float
    depth_m: float
    depth_sigma_m: float = math.nan
    #: The mean of the tip's distance over the same part of the line of sight (m; NaN where not computed).
    depth_mean_m: float = math.nan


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

    def _plane_crossing(self, R: np.ndarray, t: np.ndarray, ray_camera: np.ndarray, pred: np.ndarray):
        """``(o, d, lambda)``: optical centre and line of sight in the hand frame, and where the line
        meets the predicted plane of motion (None when it runs along the plane or behind)."""
        o = -(R.T @ t)
        d = R.T @ np.asarray(ray_camera, float)
        O, n = self.plane(pred)
        nd = float(n @ d)
        lam = float(n @ (O - o)) / nd if abs(nd) > 1e-9 else math.nan
        return o, d, (lam if math.isfinite(lam) and lam > 0 else None)

    def _along_line_of_sight(self, o: np.ndarray, d: np.ndarray, lam: float | None, pred: np.ndarray,
                             samples: int | None = None, project: bool = True):
        """The line of sight sampled (``samples``, default :attr:`samples`) over ``±search_m`` around
        ``lam`` (or, when it runs along the plane, around the wrist's depth) and
        :func:`handposture.thumb_ik.thumb_ik` of every sample (``project``: the unreachable ones projected
        onto the nearest reachable tip; not needed where only the reachable ones are used)."""
        centre = float(d @ (-o)) if lam is None else lam
        n = self.samples if samples is None else samples
        lams = centre + np.linspace(-self.search_m, self.search_m, n)
        lams = lams[lams > 0]
        return lams, thumb_ik(self.finger, o[None, :] + lams[:, None] * d[None, :], pred,
                              project_unreachable=project)

    def fit(self, rotation: np.ndarray, translation_m: np.ndarray, ray_camera: np.ndarray,
            predicted_rad: np.ndarray | None = None) -> ThumbFit:
        """Thumb angles from the unit line of sight ``ray_camera`` (3,) of its tip cue."""
        R = np.asarray(rotation, float)
        t = np.asarray(translation_m, float)
        pred = self.finger.rest_rad if predicted_rad is None else np.asarray(predicted_rad, float)
        o, d, lam = self._plane_crossing(R, t, ray_camera, pred)
        if lam is not None:
            q = thumb_ik_point(self.finger, o + lam * d, pred)
            if q is not None:
                return ThumbFit(q, True, 0.0, lam)
        lams, res = self._along_line_of_sight(o, d, lam, pred, project=False)
        if not np.any(res.reachable):  # the nearest tips are wanted: project the unreachable ones
            lams, res = self._along_line_of_sight(o, d, lam, pred)
        if np.any(res.reachable):
            span = self.finger.upper_rad - self.finger.lower_rad
            cost = np.sum(((res.q_rad - pred) / span) ** 2, axis=1) + np.where(res.reachable, 0.0, np.inf)
            k = int(np.argmin(cost))
            return ThumbFit(res.q_rad[k], True, 0.0, float(lams[k]))
        k = int(np.argmin(res.distance_m))
        return ThumbFit(res.q_rad[k], False, float(res.distance_m[k]), float(lams[k]))

    def fit_scored(self, rotation: np.ndarray, translation_m: np.ndarray, ray_camera: np.ndarray,
                   score, predicted_rad: np.ndarray | None = None) -> ThumbFit:
        """The reachable point of the line of sight (sampled over ``±search_m`` around where the
        predicted plane meets it) whose angles maximise ``score(q (S, 3)) (S,)`` minus the distance to
        the prediction, ``sum_k ((q_k - pred_k) / range_k)^2``; :meth:`fit` when none is reachable."""
        R = np.asarray(rotation, float)
        t = np.asarray(translation_m, float)
        pred = self.finger.rest_rad if predicted_rad is None else np.asarray(predicted_rad, float)
        o, d, lam = self._plane_crossing(R, t, ray_camera, pred)
        lams, res = self._along_line_of_sight(o, d, lam, pred, project=False)
        if not np.any(res.reachable):
            return self.fit(R, t, ray_camera, predicted_rad)
        span = self.finger.upper_rad - self.finger.lower_rad
        loglik = np.asarray(score(res.q_rad), float)
        total = loglik - np.sum(((res.q_rad - pred) / span) ** 2, axis=1)
        k = int(np.argmax(np.where(res.reachable, total, -np.inf)))
        mean, sigma = weighted_moments(lams, res.reachable, loglik)
        return ThumbFit(res.q_rad[k], True, 0.0, float(lams[k]), sigma, mean)

    def depth_moments(self, rotation: np.ndarray, translation_m: np.ndarray, ray_camera: np.ndarray,
                      predicted_rad: np.ndarray | None = None) -> tuple[float, float]:
        """Mean and standard deviation of the tip's distance along its line of sight over the part of
        it the thumb reaches (the single cue's ambiguity; NaN when it reaches none)."""
        R, t = np.asarray(rotation, float), np.asarray(translation_m, float)
        pred = self.finger.rest_rad if predicted_rad is None else np.asarray(predicted_rad, float)
        o, d, lam = self._plane_crossing(R, t, ray_camera, pred)
        lams, res = self._along_line_of_sight(o, d, lam, pred, samples=SPREAD_SAMPLES, project=False)
        return weighted_moments(lams, res.reachable, np.zeros(len(lams)))


def weighted_moments(values: np.ndarray, keep: np.ndarray, loglik: np.ndarray) -> tuple[float, float]:
    """Mean and standard deviation of ``values`` over ``keep`` with weights ``exp(loglik)``,
    ``mu = sum_k w_k v_k``, ``sigma^2 = sum_k w_k (v_k - mu)^2`` (``w`` normalised; NaN if none kept)."""
    keep = np.asarray(keep, bool)
    if not np.any(keep):
        return math.nan, math.nan
    v, ll = np.asarray(values, float)[keep], np.asarray(loglik, float)[keep]
    w = np.exp(ll - ll.max())
    w /= w.sum()
    mean = float(w @ v)
    return mean, math.sqrt(max(float(w @ (v - mean) ** 2), 0.0))
