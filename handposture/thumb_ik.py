"""Inverse kinematics of the thumb (section 2 of the paper): closed form, vectorised.

Thumb (closed form, ``q3 = q2``)
--------------------------------
With ``u = cos q2``, ``A = d1 + d2 u + d3 (2u^2 - 1)`` and ``B = d2 sin q2 + d3 sin 2 q2``, the tip in
the hand frame is ``p = R_Y(q0) (d0 + A cos q1, A sin q1, -B)``. Hence

.. math::

    p_Y = A \\sin q_1, \\qquad |p|^2 = d_0^2 + 2 d_0 A \\cos q_1 + A^2 + B^2,

and with ``W(u) = (|p|^2 - d_0^2 - A^2 - B^2) / (2 d_0)`` (a quadratic in ``u``, since
``A^2 + B^2 = d_1^2 + d_2^2 + d_3^2 + 2 (d_1 d_2 + d_2 d_3) u + 2 d_1 d_3 (2u^2 - 1)``), eliminating
``q1`` gives the quartic ``A(u)^2 - W(u)^2 - p_Y^2 = 0``. Its real roots in the joint range give
``q2``; then ``q1 = atan2(p_Y, W)`` (sign of ``A`` accounted for) and ``q0`` is the difference of the
angles of ``p`` and of ``(d0 + A cos q1, -B)`` in the palm plane, measured from X towards −Z.

Results are :class:`~handposture.ik.IKResult`, as for the other fingers.
"""

from __future__ import annotations

import numpy as np

from .errors import KinematicsError
from .ik import REACH_TOL_M, IKResult, _excess, _wrap, palm_plane_angle
from .model import FingerModel


def _thumb_ab(finger: FingerModel, q2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    _, d1, d2, d3 = finger.lengths_m
    return d1 + d2 * np.cos(q2) + d3 * np.cos(2 * q2), d2 * np.sin(q2) + d3 * np.sin(2 * q2)


def _thumb_angles_from_q2(finger: FingerModel, p: np.ndarray, q2: np.ndarray,
                          p_squared: np.ndarray | None = None) -> np.ndarray:
    """q0, q1 for given q2 (n, m) and tips p (n, 3) (the same tip for each of a row's ``m`` values of
    q2), by the closed form of the module docstring; ``p_squared`` (n,): ``|p|^2`` if known."""
    d0 = finger.lengths_m[0]
    A, B = _thumb_ab(finger, q2)
    if p_squared is None:
        p_squared = np.sum(p * p, axis=-1)
    W = (p_squared[:, None] - d0 * d0 - A * A - B * B) / (2 * d0)
    sgn = np.where(A >= 0, 1.0, -1.0)
    q1 = np.arctan2(sgn * p[:, 1:2], sgn * W)
    q0 = _wrap(palm_plane_angle(p)[:, None] - np.arctan2(B, d0 + A * np.cos(q1)))
    return np.stack([q0, _wrap(q1), q2], axis=-1)


def thumb_ik_solutions(finger: FingerModel, tip_hand_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """All closed-form thumb solutions for tips (..., 3), ignoring the limits.

    Returns
    -------
    q_rad, valid:
        Shapes (..., 8, 3) and (..., 8): up to four real roots ``u`` of the quartic, each with
        ``q2 = ±acos(u)``, polished on the 3D residual; ``valid`` marks real roots with
        ``|u| <= 1`` (the other rows are not solutions).
    """
    q, valid, _ = _thumb_ik_solutions(finger, tip_hand_m)
    return q, valid


def _thumb_ik_solutions(finger: FingerModel, tip_hand_m: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`thumb_ik_solutions`, and the distance (m) of each valid solution's tip to its target
    (..., 8) (``inf`` where not valid)."""
    if not finger.is_thumb:
        raise KinematicsError("thumb_ik_solutions is for the thumb")
    p = np.asarray(tip_hand_m, dtype=float)
    shape = p.shape[:-1]
    pf = p.reshape(-1, 3)
    d0, d1, d2, d3 = finger.lengths_m
    # A(u) = a2 u^2 + a1 u + a0 ; rho^2(u) = r2 u^2 + r1 u + r0
    a2, a1, a0 = 2 * d3, d2, d1 - d3
    r2, r1, r0 = 4 * d1 * d3, 2 * (d1 * d2 + d2 * d3), d1**2 + d2**2 + d3**2 - 2 * d1 * d3
    P2 = np.sum(pf * pf, axis=-1)
    # W(u) = (P2 - d0^2 - rho^2) / (2 d0) = w2 u^2 + w1 u + w0
    w2 = np.full(P2.shape, -r2 / (2 * d0))
    w1 = np.full(P2.shape, -r1 / (2 * d0))
    w0 = (P2 - d0**2 - r0) / (2 * d0)
    # A^2 - W^2 - py^2, coefficients of u^4 .. u^0
    c4 = a2 * a2 - w2 * w2
    c3 = 2 * a2 * a1 - 2 * w2 * w1
    c2 = a1 * a1 + 2 * a2 * a0 - (w1 * w1 + 2 * w2 * w0)
    c1 = 2 * a1 * a0 - 2 * w1 * w0
    c0 = a0 * a0 - w0 * w0 - pf[:, 1] ** 2
    coeffs = np.stack([c4, c3, c2, c1, c0], axis=-1)
    n = coeffs.shape[0]
    companion = np.zeros((n, 4, 4))
    companion[:, 0, :] = -coeffs[:, 1:] / coeffs[:, :1]
    companion[:, 1, 0] = companion[:, 2, 1] = companion[:, 3, 2] = 1.0
    roots = np.linalg.eigvals(companion)  # (n, 4)
    # Double roots (q2 = 0, u = 1) come out with errors of order sqrt(eps): accept them loosely
    # here; every candidate is then polished on the 3D residual and checked by forward kinematics.
    real = np.abs(roots.imag) <= 1e-5 * np.maximum(1.0, np.abs(roots.real))
    u = np.clip(roots.real, -1.0, 1.0)
    valid_u = real & (np.abs(roots.real) <= 1.0 + 1e-5)
    acos_u = np.arccos(u)
    q2 = np.concatenate([acos_u, -acos_u], axis=1)  # (n, 8)
    valid = np.concatenate([valid_u, valid_u], axis=1)
    q = _thumb_angles_from_q2(finger, pf, q2, P2)
    # Each root is polished on its own: only the valid ones (the others are never used).
    err = np.full(valid.shape, np.inf)
    if valid.any():  # else there is no root to polish (a tip out of the thumb's reach)
        q[valid], err[valid] = _thumb_polish(finger, pf[np.nonzero(valid)[0]], q[valid])
    return q.reshape(shape + (8, 3)), valid.reshape(shape + (8,)), err.reshape(shape + (8,))


def thumb_ik(finger: FingerModel, tip_hand_m: np.ndarray, q_hint_rad: np.ndarray | None = None,
             refine_iterations: int = 30, project_unreachable: bool = True) -> IKResult:
    """Thumb inverse kinematics (closed form, ``q3 = q2``) from tips in the hand frame (..., 3).

    Among the closed-form solutions (:func:`thumb_ik_solutions`) that reproduce the tip and lie
    within the limits, the one nearest ``q_hint_rad`` (default: the rest posture) is returned. When
    none does, the nearest reachable configuration is found by a box-projected Gauss-Newton descent
    started from the best clipped solution, and reported as unreachable with its distance; with
    ``project_unreachable=False`` that descent is skipped (for callers that only use the reachable
    tips): the unreachable rows then hold the clipped solution and its distance.
    """
    p = np.asarray(tip_hand_m, dtype=float)
    if p.shape[-1:] != (3,):
        raise KinematicsError(f"tip_hand_m must have shape (..., 3), got {p.shape}")
    if not finger.is_thumb:
        raise KinematicsError("thumb_ik is for the thumb")
    shape = p.shape[:-1]
    pf = p.reshape(-1, 3)
    if q_hint_rad is None:
        q_hint_rad = finger.rest_rad
    lo, hi = finger.lower_rad, finger.upper_rad
    q_all, valid, err = _thumb_ik_solutions(finger, pf)  # (n, 8, 3), (n, 8), (n, 8)
    n = pf.shape[0]
    valid &= err <= 1e-6
    excess = _excess(q_all, lo, hi)
    inside = valid & np.all(excess <= 1e-6, axis=-1)
    hint = np.broadcast_to(np.asarray(q_hint_rad, dtype=float), shape + (3,)).reshape(n, 3)
    dist_hint = _row_norm(q_all - hint[:, None, :])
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
    if project_unreachable and np.any(~reachable):
        sub = ~reachable
        q[sub] = _thumb_project_nearest(finger, pf[sub], q[sub], refine_iterations)
    distance = _row_norm(_thumb_tips(finger, q) - pf)
    reachable &= distance <= REACH_TOL_M
    distance = np.where(reachable, 0.0, distance)
    return IKResult(q.reshape(shape + (3,)), reachable.reshape(shape), distance.reshape(shape),
                    limit_excess.reshape(shape + (3,)))


def _thumb_tips(finger: FingerModel, q: np.ndarray) -> np.ndarray:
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
    out = np.empty(np.shape(x) + (3,))
    out[..., 0] = c * x + s * z
    out[..., 1] = y
    out[..., 2] = -s * x + c * z
    return out


def _row_norm(v: np.ndarray) -> np.ndarray:
    """``np.linalg.norm(v, axis=-1)`` of real ``v``, the same operations without its dispatch."""
    return np.sqrt(np.add.reduce(v * v, axis=-1))


_EYE = np.eye(3)


def _thumb_polish(finger: FingerModel, p: np.ndarray, q: np.ndarray, iterations: int = 3, h: float = 1e-6
            ) -> tuple[np.ndarray, np.ndarray]:
    """A few damped Newton steps on ``tip(q) - p`` (3 equations, 3 unknowns), kept when they help;
    the pose and its six central-difference neighbours in one :func:`_thumb_tips` call. The angles,
    and the distance ``|tip(q) - p|`` they leave (known from the last step's test). A step that helps
    no row ends the descent (the next ones would repeat it from the same poses)."""
    dist = None
    offsets = np.concatenate([[np.zeros(3)], h * _EYE, -h * _EYE]).reshape((7,) + (1,) * (q.ndim - 1) + (3,))
    for _ in range(iterations):
        tips = _thumb_tips(finger, q[None] + offsets)
        r = tips[0] - p
        # J[..., i, k] = d tip_i / d q_k, laid out (contiguous) as before for the same matmul paths.
        J = np.ascontiguousarray(np.moveaxis((tips[1:4] - tips[4:7]) / (2 * h), 0, -1))
        JT = np.swapaxes(J, -1, -2)
        step = -np.linalg.solve(JT @ J + 1e-12 * _EYE, (JT @ r[..., None]))[..., 0]
        q_new = q + step
        dist_new, dist = _row_norm(_thumb_tips(finger, q_new) - p), _row_norm(r)
        better = dist_new < dist
        if not better.any():  # the next steps would repeat this one from the same poses
            break
        q = np.where(better[..., None], q_new, q)
        dist = np.where(better, dist_new, dist)
    if dist is None:  # no step made
        dist = _row_norm(_thumb_tips(finger, q) - p)
    return q, dist


def _thumb_project_nearest(finger: FingerModel, p: np.ndarray, q: np.ndarray, iterations: int) -> np.ndarray:
    """Box-constrained Gauss-Newton towards the tip nearest ``p`` (n, 3), from ``q`` (n, 3).

    A pose and its forward-difference neighbours come from one :func:`_thumb_tips` call, made at the
    step's candidate ``q_new``: where the step is kept they are the next iteration's pose and
    neighbours, elsewhere those of the current iteration are kept, so each iteration evaluates
    the kinematics once instead of five times.
    """
    lo, hi = finger.lower_rad, finger.upper_rad
    lo_tol, hi_tol = lo + 1e-12, hi - 1e-12
    h = 1e-6
    offsets = np.concatenate([[np.zeros(3)], h * _EYE])[:, None, :]
    tips = _thumb_tips(finger, q[None] + offsets)  # (4, n, 3): pose, then +h along q0, q1, q2
    dist = _row_norm(tips[0] - p)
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
        tips_new = _thumb_tips(finger, q_new[None] + offsets)
        dist_new = _row_norm(tips_new[0] - p)
        better = dist_new < dist
        q = np.where(better[:, None], q_new, q)
        if not np.any(better):
            break
        tips = np.where(better[None, :, None], tips_new, tips)
        dist = np.where(better, dist_new, dist)
    return q
