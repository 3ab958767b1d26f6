"""Inverse kinematics of the fingers (section 2 of the paper), vectorised.

Index to little (planar, ``q3 = 2 q2 / 3``)
-------------------------------------------
In the finger's plane (the frame after ``R[Y, q0]``, coordinates ``(x, y)``), the tip relative to the
knuckle ``O = (d0, 0)`` is

.. math::

    M - O = R(q_1) \\, S(q_2), \\qquad
    S(q_2) = d_1 + d_2 e^{i q_2} + d_3 e^{i (q_2 + q_3)} \\quad (\\text{as a complex number}),

so ``|M - O| = |S(q2)|`` depends on ``q2`` alone. ``q2`` is the root of ``|S(q2)| - |M - O| = 0``,
found by a vectorised bracketed solver (bisection safeguarded regula falsi, Illinois variant) on the
brackets where the sign changes over the joint range; ``q1 = arg(M - O) - arg S(q2)``.

The thumb's closed form (``q3 = q2``) is in :mod:`handposture.thumb_ik`; :func:`thumb_ik` and
:func:`thumb_ik_solutions` stay importable from here.

Every result reports whether the target was reachable and inside the limits, how far the returned
(always finite, always within limits) configuration's tip lies from the target, and by how much the
exact solution would exceed the limits.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import KinematicsError
from .kinematics import finger_points_hand, finger_points_in_finger_frame
from .model import FingerModel

#: Tolerance (metres) under which a target counts as reached.
REACH_TOL_M = 1e-7

#: Tolerance (radians) of the joint limits: rounding past a bound by less counts as inside.
ANGLE_TOL_RAD = 1e-9


@dataclass(frozen=True)
class IKResult:
    """Result of a (vectorised) finger inverse kinematics.

    Attributes
    ----------
    q_rad:
        ``(q0, q1, q2)``, shape (..., 3), always finite and within the joint limits.
    reachable:
        Shape (...): the target lies on the finger's reachable set within the limits (up to
        :data:`REACH_TOL_M`); when False, ``q_rad`` is the nearest configuration found.
    distance_m:
        Shape (...): distance from the target to the tip at ``q_rad`` (0 when reachable).
    limit_excess_rad:
        Shape (..., 3): how far the exact solution (ignoring the limits) lies outside the limits per
        joint (0 inside). NaN-free; for targets out of the finger's length it is 0 and only
        ``distance_m`` tells.
    """

    q_rad: np.ndarray
    reachable: np.ndarray
    distance_m: np.ndarray
    limit_excess_rad: np.ndarray

    def __post_init__(self):
        q = np.asarray(self.q_rad)
        if q.shape[-1:] != (3,):
            raise KinematicsError(f"q_rad must have shape (..., 3), got {q.shape}")
        for name in ("reachable", "distance_m"):
            if np.shape(getattr(self, name)) != q.shape[:-1]:
                raise KinematicsError(f"{name} must have shape {q.shape[:-1]}")
        if np.shape(self.limit_excess_rad) != q.shape:
            raise KinematicsError(f"limit_excess_rad must have shape {q.shape}")


def _wrap(angle: np.ndarray) -> np.ndarray:
    return (angle + np.pi) % (2 * np.pi) - np.pi


def _excess(value: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """How far ``value`` lies outside ``[lo, hi]``; rounding within :data:`ANGLE_TOL_RAD` is 0."""
    out = np.maximum(lo - value, 0.0) + np.maximum(value - hi, 0.0)
    return np.where(out <= ANGLE_TOL_RAD, 0.0, out)


def chain_vector(finger: FingerModel, q2_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The in-plane vector ``S(q2)`` from the knuckle to the tip at ``q1 = 0`` (planar fingers).

    Returns ``(Sx, Sy)``, each of the shape of ``q2_rad``.
    """
    _, d1, d2, d3 = finger.lengths_m
    q2 = np.asarray(q2_rad, dtype=float)
    q23 = q2 * (1.0 + finger.coupling)
    return d1 + d2 * np.cos(q2) + d3 * np.cos(q23), d2 * np.sin(q2) + d3 * np.sin(q23)


def bracketed_root(fun, lo: np.ndarray, hi: np.ndarray, f_lo: np.ndarray, f_hi: np.ndarray,
                   xtol: float = 1e-13, max_iter: int = 100) -> np.ndarray:
    """Vectorised bracketed root of ``fun`` on ``[lo, hi]`` where ``f_lo * f_hi <= 0``.

    Illinois regula falsi with a bisection fallback whenever the false-position step does not
    shrink the bracket by half; converges for every element (the bracket always contains a root).
    """
    a, b = np.array(lo, dtype=float), np.array(hi, dtype=float)
    fa, fb = np.array(f_lo, dtype=float), np.array(f_hi, dtype=float)
    side = np.zeros(a.shape, dtype=int)
    for _ in range(max_iter):
        width = b - a
        if np.all(np.abs(width) <= xtol):
            break
        denom = fb - fa
        with np.errstate(divide="ignore", invalid="ignore"):
            x = np.where(denom != 0, b - fb * width / denom, 0.5 * (a + b))
        bad = ~np.isfinite(x) | (x <= np.minimum(a, b)) | (x >= np.maximum(a, b))
        x = np.where(bad, 0.5 * (a + b), x)
        fx = fun(x)
        left = np.sign(fx) == np.sign(fa)
        # Root in [x, b] when f(x) has the sign of f(a).
        new_a = np.where(left, x, a)
        new_fa = np.where(left, fx, fa)
        new_b = np.where(left, b, x)
        new_fb = np.where(left, fb, fx)
        # Illinois: halve the stale end's value when the same side is kept twice.
        stale_b = left & (side == 1)
        stale_a = ~left & (side == -1)
        new_fb = np.where(stale_b, new_fb * 0.5, new_fb)
        new_fa = np.where(stale_a, new_fa * 0.5, new_fa)
        side = np.where(left, 1, -1)
        # Bisection fallback when the bracket does not halve.
        slow = np.abs(new_b - new_a) > 0.5 * np.abs(width)
        if np.any(slow):
            m = 0.5 * (a + b)
            fm = fun(m)
            keep_left = np.sign(fm) == np.sign(fa)
            new_a = np.where(slow, np.where(keep_left, m, a), new_a)
            new_fa = np.where(slow, np.where(keep_left, fm, fa), new_fa)
            new_b = np.where(slow, np.where(keep_left, b, m), new_b)
            new_fb = np.where(slow, np.where(keep_left, fb, fm), new_fb)
            side = np.where(slow, 0, side)
        exact = fx == 0
        new_a = np.where(exact, x, new_a)
        new_b = np.where(exact, x, new_b)
        a, b, fa, fb = new_a, new_b, new_fa, new_fb
    return np.where(np.abs(fa) <= np.abs(fb), a, b)


def planar_q2_from_distance(finger: FingerModel, distance_m: np.ndarray, grid: int = 64,
                            q2_hint_rad: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Solve ``|S(q2)| = distance`` for ``q2`` within the limits (planar fingers).

    The joint range is sampled on ``grid`` points to find brackets; among several roots the one
    nearest ``q2_hint_rad`` (default: the smallest flexion) is refined by :func:`bracketed_root`.
    Distances outside the reachable span give the range end whose ``|S|`` is nearest.

    Returns
    -------
    q2_rad, reachable:
        Arrays of the shape of ``distance_m``.
    """
    if finger.is_thumb:
        raise KinematicsError("planar_q2_from_distance is for index to little; use thumb_ik")
    r = np.asarray(distance_m, dtype=float)
    lo, hi = finger.flexion_rad[1]
    samples = np.linspace(lo, hi, grid)
    sx, sy = chain_vector(finger, samples)
    norm = np.hypot(sx, sy)
    f = norm[None, :] - r.reshape(-1, 1)  # (N, G)
    f = np.where(np.abs(f) <= 1e-15, 0.0, f)  # a target on a sample (a range end) is a root
    change = (f[:, :-1] * f[:, 1:]) <= 0
    hint = np.full(r.size, lo) if q2_hint_rad is None else np.broadcast_to(
        np.asarray(q2_hint_rad, dtype=float), r.shape).reshape(-1)
    mid = 0.5 * (samples[:-1] + samples[1:])
    cost = np.where(change, np.abs(mid[None, :] - hint[:, None]), np.inf)
    k = np.argmin(cost, axis=1)
    found = np.isfinite(cost[np.arange(r.size), k])

    def fun(x):
        ax, ay = chain_vector(finger, x)
        return np.hypot(ax, ay) - r.reshape(-1)

    q2 = bracketed_root(fun, samples[k], samples[k + 1], f[np.arange(r.size), k],
                        f[np.arange(r.size), k + 1])
    nearest = samples[np.argmin(np.abs(f), axis=1)]
    # Unreachable: the end of the range (or sample) whose |S| is nearest the distance.
    q2 = np.where(found, q2, nearest)
    return q2.reshape(r.shape), found.reshape(r.shape)


def planar_finger_ik(finger: FingerModel, tip_in_plane_m: np.ndarray, q0_rad: np.ndarray | float = 0.0,
                     q2_hint_rad: np.ndarray | None = None) -> IKResult:
    """q1, q2 of a finger (index to little) from its tip in the finger's plane.

    Parameters
    ----------
    finger:
        The finger (not the thumb).
    tip_in_plane_m:
        Shape (..., 2): the tip ``(x, y)`` in the frame after ``R[Y, q0]`` (x along the finger's
        direction in the palm plane, y the palm normal Y).
    q0_rad:
        The abduction, broadcast to (...); it is returned as given, clipped to its limits.
    q2_hint_rad:
        Preferred flexion when several roots exist (prediction from the previous frame).
    """
    p = np.asarray(tip_in_plane_m, dtype=float)
    if p.shape[-1:] != (2,):
        raise KinematicsError(f"tip_in_plane_m must have shape (..., 2), got {p.shape}")
    d0 = finger.lengths_m[0]
    a, b = p[..., 0] - d0, p[..., 1]
    dist = np.hypot(a, b)
    q2, found = planar_q2_from_distance(finger, dist, q2_hint_rad=q2_hint_rad)
    sx, sy = chain_vector(finger, q2)
    q1_exact = _wrap(np.arctan2(b, a) - np.arctan2(sy, sx))
    (q1_lo, q1_hi) = finger.flexion_rad[0]
    q1 = np.clip(q1_exact, q1_lo, q1_hi)
    q0 = np.broadcast_to(np.asarray(q0_rad, dtype=float), q1.shape)
    q0_lo, q0_hi = finger.abduction_rad
    q = np.stack([np.clip(q0, q0_lo, q0_hi), q1, q2], axis=-1)
    local = finger_points_in_finger_frame(finger, q)[..., 3, :2]
    distance = np.hypot(local[..., 0] - p[..., 0], local[..., 1] - p[..., 1])
    excess = np.stack([_excess(q0, q0_lo, q0_hi), _excess(q1_exact, q1_lo, q1_hi),
                       np.zeros_like(q2)], axis=-1)
    # Reachable: the configuration clipped into the limits hits the target. (Near the straight-finger
    # singularity q2 = 0 the exact q1 may round a hair past a bound while the clipped one still hits.)
    reachable = found & (distance <= REACH_TOL_M)
    return IKResult(q, reachable, np.where(reachable, 0.0, distance), excess)


def palm_plane_angle(points_hand_m: np.ndarray) -> np.ndarray:
    """Angle of points (..., 3) in the palm plane, from X towards −Z: ``atan2(-z, x)``."""
    p = np.asarray(points_hand_m, dtype=float)
    return np.arctan2(-p[..., 2], p[..., 0])


def finger_ik(finger: FingerModel, tip_hand_m: np.ndarray,
              q2_hint_rad: np.ndarray | None = None) -> IKResult:
    """Full inverse kinematics of a finger from its tip in the hand frame, shape (..., 3).

    For index to little, the finger's plane contains Y and the tip, so ``q0 = atan2(-z, x)``
    and the in-plane coordinates are ``(hypot(x, z), y)``; then :func:`planar_finger_ik`.
    For the thumb, :func:`thumb_ik`.
    """
    p = np.asarray(tip_hand_m, dtype=float)
    if p.shape[-1:] != (3,):
        raise KinematicsError(f"tip_hand_m must have shape (..., 3), got {p.shape}")
    if finger.is_thumb:
        from .thumb_ik import thumb_ik  # thumb_ik builds on this module's IKResult and helpers

        return thumb_ik(finger, p)
    q0_exact = palm_plane_angle(p)
    in_plane = np.stack([np.hypot(p[..., 0], p[..., 2]), p[..., 1]], axis=-1)
    result = planar_finger_ik(finger, in_plane, q0_exact, q2_hint_rad)
    q = result.q_rad
    tip = finger_points_hand(finger, q)[..., 3, :]
    distance = np.linalg.norm(tip - p, axis=-1)
    reachable = result.reachable & (distance <= REACH_TOL_M)
    return IKResult(q, reachable, np.where(reachable, 0.0, distance), result.limit_excess_rad)


def __getattr__(name: str):
    """The thumb's inverse kinematics, kept importable from this module (PEP 562)."""
    if name in ("thumb_ik", "thumb_ik_solutions"):
        from . import thumb_ik

        return getattr(thumb_ik, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
