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

Per frame the thumb is one point: its closed-form IK (the quartic in ``u = cos q2`` of
:mod:`handposture.ik`, then ``q1``, ``q0``, then two Newton steps on the tip with the analytic
Jacobian) runs on plain floats (:func:`thumb_ik_point`); the vectorised
:func:`handposture.ik.thumb_ik`, as :func:`thumb_ik_samples` (the same steps, the tip's
finite-difference neighbours evaluated together), serves the search along the line of sight when
that point is out of reach.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .ik import REACH_TOL_M, IKResult, _excess, _thumb_angles_from_q2
from .model import FingerModel, HandModel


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

    Same solutions as :func:`handposture.ik.thumb_ik` for a reachable tip (the quartic's real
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


def _tips(finger: FingerModel, q: np.ndarray) -> np.ndarray:
    """Thumb tips (..., 3) of angles (..., 3): the tip row of ``finger_points_hand``, same operations.

    Only the tip is computed, so the search along the line of sight can evaluate a pose and its
    finite-difference neighbours in one call.
    """
    d0, d1, d2, d3 = finger.lengths_m
    q1, q2 = q[..., 1], q[..., 2]
    q3 = finger.coupling * q2
    a3 = (d1 + d2 * np.cos(q2)) + d3 * np.cos(q2 + q3)
    b3 = d2 * np.sin(q2) + d3 * np.sin(q2 + q3)
    x, y, z = d0 + a3 * np.cos(q1), a3 * np.sin(q1), -b3
    q0 = q[..., 0]
    c, s = np.cos(q0), np.sin(q0)
    return np.stack([c * x + s * z, y, -s * x + c * z], axis=-1)


_EYE = np.eye(3)


def _polish(finger: FingerModel, p: np.ndarray, q: np.ndarray, iterations: int = 3, h: float = 1e-6
            ) -> np.ndarray:
    """``handposture.ik._polish`` of the thumb: the pose and its six central-difference neighbours
    in one :func:`_tips` call."""
    offsets = np.concatenate([[np.zeros(3)], h * _EYE, -h * _EYE]).reshape((7,) + (1,) * (q.ndim - 1) + (3,))
    for _ in range(iterations):
        tips = _tips(finger, q[None] + offsets)
        r = tips[0] - p
        J = np.stack([(tips[1 + k] - tips[4 + k]) / (2 * h) for k in range(3)], axis=-1)
        JT = np.swapaxes(J, -1, -2)
        step = -np.linalg.solve(JT @ J + 1e-12 * _EYE, (JT @ r[..., None]))[..., 0]
        q_new = q + step
        better = np.linalg.norm(_tips(finger, q_new) - p, axis=-1) < np.linalg.norm(r, axis=-1)
        q = np.where(better[..., None], q_new, q)
    return q


def _project_nearest(finger: FingerModel, p: np.ndarray, q: np.ndarray, iterations: int) -> np.ndarray:
    """``handposture.ik._project_nearest`` of the thumb, with the same iterates.

    A pose and its forward-difference neighbours come from one :func:`_tips` call, made at the
    step's candidate ``q_new``: where the step is kept they are the next iteration's pose and
    neighbours, elsewhere those of the current iteration are kept, so each iteration evaluates
    the kinematics once instead of five times.
    """
    lo, hi = finger.lower_rad, finger.upper_rad
    lo_tol, hi_tol = lo + 1e-12, hi - 1e-12
    h = 1e-6
    offsets = np.concatenate([[np.zeros(3)], h * _EYE])[:, None, :]
    tips = _tips(finger, q[None] + offsets)  # (4, n, 3): pose, then +h along q0, q1, q2
    dist = np.linalg.norm(tips[0] - p, axis=-1)
    for _ in range(iterations):
        tip = tips[0]
        r = tip - p
        J = np.stack([(tips[1 + k] - tip) / h for k in range(3)], axis=-1)  # (n, 3, 3)
        grad = np.einsum("nij,ni->nj", J, r)
        active = ((q <= lo_tol) & (grad > 0)) | ((q >= hi_tol) & (grad < 0))
        Jf = J * (~active)[:, None, :]
        H = np.einsum("nij,nik->njk", Jf, Jf) + 1e-9 * _EYE
        step = -np.linalg.solve(H, np.einsum("nij,ni->nj", Jf, r)[..., None])[..., 0]
        q_new = np.minimum(np.maximum(q + step, lo), hi)
        tips_new = _tips(finger, q_new[None] + offsets)
        dist_new = np.linalg.norm(tips_new[0] - p, axis=-1)
        better = dist_new < dist
        q = np.where(better[:, None], q_new, q)
        if not np.any(better):
            break
        tips = np.where(better[None, :, None], tips_new, tips)
        dist = np.where(better, dist_new, dist)
    return q


def thumb_ik_samples(finger: FingerModel, tip_hand_m: np.ndarray, q_hint_rad: np.ndarray,
                     refine_iterations: int = 30) -> IKResult:
    """:func:`handposture.ik.thumb_ik` of tips (n, 3), with the thumb-only kinematics of this module.

    The same steps (closed-form roots of the quartic, polish, choice nearest the hint within the
    limits, box-constrained descent for the unreachable) and the same operations on the tip; only
    the finite-difference neighbours are evaluated together, about 2.5 times faster.
    """
    pf = np.asarray(tip_hand_m, dtype=float)
    lo, hi = finger.lower_rad, finger.upper_rad
    d0, d1, d2, d3 = finger.lengths_m
    a2, a1, a0 = 2 * d3, d2, d1 - d3
    r2, r1, r0 = 4 * d1 * d3, 2 * (d1 * d2 + d2 * d3), d1**2 + d2**2 + d3**2 - 2 * d1 * d3
    P2 = np.sum(pf * pf, axis=-1)
    w2 = np.full(P2.shape, -r2 / (2 * d0))
    w1 = np.full(P2.shape, -r1 / (2 * d0))
    w0 = (P2 - d0**2 - r0) / (2 * d0)
    coeffs = np.stack([a2 * a2 - w2 * w2, 2 * a2 * a1 - 2 * w2 * w1,
                       a1 * a1 + 2 * a2 * a0 - (w1 * w1 + 2 * w2 * w0), 2 * a1 * a0 - 2 * w1 * w0,
                       a0 * a0 - w0 * w0 - pf[:, 1] ** 2], axis=-1)
    n = coeffs.shape[0]
    companion = np.zeros((n, 4, 4))
    companion[:, 0, :] = -coeffs[:, 1:] / coeffs[:, :1]
    companion[:, 1, 0] = companion[:, 2, 1] = companion[:, 3, 2] = 1.0
    roots = np.linalg.eigvals(companion)
    real = np.abs(roots.imag) <= 1e-5 * np.maximum(1.0, np.abs(roots.real))
    u = np.clip(roots.real, -1.0, 1.0)
    valid_u = real & (np.abs(roots.real) <= 1.0 + 1e-5)
    q2 = np.concatenate([np.arccos(u), -np.arccos(u)], axis=1)
    valid = np.concatenate([valid_u, valid_u], axis=1)
    targets = np.repeat(pf[:, None, :], 8, axis=1)
    q_all = _thumb_angles_from_q2(finger, targets, q2)
    # Only valid roots are ever used (each root is polished on its own): polish those.
    q_all[valid] = _polish(finger, targets[valid], q_all[valid])
    err = np.linalg.norm(_tips(finger, q_all) - pf[:, None, :], axis=-1)
    valid &= err <= 1e-6
    excess = _excess(q_all, lo, hi)
    inside = valid & np.all(excess <= 1e-6, axis=-1)
    hint = np.broadcast_to(np.asarray(q_hint_rad, dtype=float), (n, 3))
    dist_hint = np.linalg.norm(q_all - hint[:, None, :], axis=-1)
    score = np.where(inside, dist_hint, np.inf)
    best = np.argmin(score, axis=1)
    rows = np.arange(n)
    reachable = np.isfinite(score[rows, best])
    score_out = np.where(valid, excess.sum(-1), np.inf)
    best_out = np.argmin(score_out, axis=1)
    has_valid = np.isfinite(score_out[rows, best_out])
    pick = np.where(reachable, best, best_out)
    q = np.where(reachable[:, None] | has_valid[:, None], q_all[rows, pick], hint)
    limit_excess = np.where(has_valid[:, None] & ~reachable[:, None], excess[rows, best_out], 0.0)
    q = np.clip(q, lo, hi)
    if np.any(~reachable):
        sub = ~reachable
        q[sub] = _project_nearest(finger, pf[sub], q[sub], refine_iterations)
    distance = np.linalg.norm(_tips(finger, q) - pf, axis=-1)
    reachable &= distance <= REACH_TOL_M
    distance = np.where(reachable, 0.0, distance)
    return IKResult(q, reachable, distance, limit_excess)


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
            q = thumb_ik_point(self.finger, o + lam * d, pred)
            if q is not None:
                return ThumbFit(q, True, 0.0, lam)
        else:
            # The line of sight runs along the plane: search around the wrist's depth instead.
            lam = float(d @ (-o))
        lams = lam + np.linspace(-self.search_m, self.search_m, self.samples)
        lams = lams[lams > 0]
        res = thumb_ik_samples(self.finger, o[None, :] + lams[:, None] * d[None, :], pred)
        if np.any(res.reachable):
            span = self.finger.upper_rad - self.finger.lower_rad
            cost = np.sum(((res.q_rad - pred) / span) ** 2, axis=1) + np.where(res.reachable, 0.0, np.inf)
            k = int(np.argmin(cost))
            return ThumbFit(res.q_rad[k], True, 0.0, float(lams[k]))
        k = int(np.argmin(res.distance_m))
        return ThumbFit(res.q_rad[k], False, float(res.distance_m[k]), float(lams[k]))
