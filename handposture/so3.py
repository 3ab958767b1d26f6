"""The rotation group SO(3): the one place of the project that holds its maths.

A rotation is a 3x3 matrix ``R`` with ``R^T R = I`` and ``det R = 1``; its tangent space at the identity
is the rotation vectors ``w`` (axis times angle, radians), written as matrices by the cross-product
(hat) map

.. math::

    [w]_\\times = \\begin{pmatrix} 0 & -w_z & w_y \\\\ w_z & 0 & -w_x \\\\ -w_y & w_x & 0 \\end{pmatrix},
    \\qquad [w]_\\times v = w \\times v.

The exponential (Rodrigues' formula) and its inverse, the logarithm:

.. math::

    \\exp(w) = I + \\frac{\\sin\\theta}{\\theta} [w]_\\times
             + \\frac{1 - \\cos\\theta}{\\theta^2} [w]_\\times^2, \\qquad \\theta = |w|,

and ``log(R)`` the ``w`` with ``|w| <= pi`` and ``exp(w) = R``; near ``pi`` the axis comes from the
symmetric part ``(R + R^T) / 2 = cos(theta) I + (1 - cos(theta)) a a^T``, which keeps the round trip
``exp(log(R)) = R`` at rounding level there (at exactly ``pi`` either sign of the axis is right).

They are written here in NumPy, vectorised over leading axes, and held to Pinocchio's ``exp3`` and
``log3`` (and the slerp to ``pin.Quaternion.slerp``) at rounding level by ``tests/test_so3.py``. Pinocchio
itself takes one matrix a call: looped over the callers' batches it was 2-20x slower (300 vectors: 46
against 139 us; 4096 rotations' logs: 0.16 against 3.1 ms), and its last-bit differences from the
formulas the project used before changed the grasp trials' results (OSQP stops at a tolerance, so 1e-16
in a desired pose became up to 1e-4 degrees in a 2-point trial's axis error). These functions keep the
earlier formulas bit for bit except where those were wrong: ``exp`` of vectors shorter than 1e-12 (the
old one returned about ``I + |w| [w]_x``) and ``log`` within 0.1 of ``pi`` (the old axis came from
``(R + I) / 2``: 2e-5 round-trip error at ``pi - 1e-5``). Seeds 0, 1, 2, 5 of the grasp trials (tracked
and perfect vision, 2 and 3 points) give the same axis and lateral errors to 6e-11 as before.

``handposture`` knows nothing of robots: ``robots`` and ``servo`` import this module, never the
reverse.
"""

from __future__ import annotations

import numpy as np

#: Angles within this of ``pi`` (radians) take :func:`log`'s axis from the symmetric part.
NEAR_PI = 0.1


def skew(w: np.ndarray) -> np.ndarray:
    """Cross-product matrices ``[w]_x`` (..., 3, 3) of vectors ``w`` (..., 3).

    ``[w]_x v = w x v``; the matrix is antisymmetric, ``[w]_x^T = -[w]_x``.
    """
    w = np.asarray(w, dtype=float)
    x, y, z = w[..., 0], w[..., 1], w[..., 2]
    out = np.zeros(w.shape[:-1] + (3, 3))  # filled in place: one array, not four stacks
    out[..., 0, 1], out[..., 0, 2] = -z, y
    out[..., 1, 0], out[..., 1, 2] = z, -x
    out[..., 2, 0], out[..., 2, 1] = -y, x
    return out


def vee(W: np.ndarray) -> np.ndarray:
    """The vector (..., 3) of the antisymmetric part of ``W`` (..., 3, 3): ``vee([w]_x) = w``.

    ``vee(W) = (W_32 - W_23, W_13 - W_31, W_21 - W_12) / 2``.
    """
    W = np.asarray(W, dtype=float)
    return 0.5 * np.stack([W[..., 2, 1] - W[..., 1, 2], W[..., 0, 2] - W[..., 2, 0],
                           W[..., 1, 0] - W[..., 0, 1]], -1)


def exp(w: np.ndarray) -> np.ndarray:
    """Rotations ``exp([w]_x)`` (..., 3, 3) of rotation vectors ``w`` (..., 3), vectorised.

    Rodrigues' formula ``R = I + sin(t) K + (1 - cos(t)) K^2`` with ``t = |w|`` and ``K = [w / t]_x``
    (``I + [w]_x + [w]_x^2 / 2`` for ``t <= 1e-12``): a rotation by ``|w|`` radians about ``w / |w|``.
    Equal to Pinocchio's ``exp3`` to rounding (``tests/test_so3.py``); non-finite vectors give NaN.
    """
    w = np.asarray(w, dtype=float)
    if w.shape[-1:] != (3,):
        raise ValueError(f"rotation vectors must have shape (..., 3), not {w.shape}")
    t = np.linalg.norm(w, axis=-1)
    tiny = t <= 1e-12
    K = skew(w / np.where(tiny, 1.0, t)[..., None])
    s = np.where(tiny, 1.0, np.sin(t))[..., None, None]
    c = np.where(tiny, 0.5, 1.0 - np.cos(t))[..., None, None]
    return np.eye(3) + s * K + c * (K @ K)


def log(R: np.ndarray) -> np.ndarray:
    """Rotation vectors (..., 3) of rotations ``R`` (..., 3, 3), vectorised: ``|w| <= pi``, ``exp(w) = R``.

    With ``v = (R_32 - R_23, R_13 - R_31, R_21 - R_12) = 2 sin(t) a`` (``a`` the unit axis) and
    ``cos(t) = (tr R - 1) / 2``: ``w = t / (2 sin t) v`` (``v / 2`` where ``sin t < 1e-7``). Within 0.1
    of ``pi``, where ``v`` vanishes (and the error of that formula grows as ``1e-16 / sin(t)^2``), the
    axis comes from the symmetric part,
    ``(R + R^T) / 2 - cos(t) I = (1 - cos t) a a^T`` (its largest column, normalised, with the sign of
    ``a . v``), and ``t = atan2(|v|, tr R - 1)``; at exactly ``pi`` either sign is right. Equal to
    Pinocchio's ``log3`` to rounding (``tests/test_so3.py``).
    """
    R = np.asarray(R, dtype=float)
    if R.shape[-2:] != (3, 3):
        raise ValueError(f"rotations must have shape (..., 3, 3), not {R.shape}")
    cos = np.clip((np.trace(R, axis1=-2, axis2=-1) - 1) / 2, -1.0, 1.0)
    t = np.arccos(cos)
    v = 2.0 * vee(R)
    sin = np.sin(t)
    small = sin < 1e-7
    with np.errstate(invalid="ignore", divide="ignore"):
        factor = np.where(small, 0.5, t / (2 * np.where(small, 1.0, sin)))
    w = v * factor[..., None]
    near_pi = t > np.pi - NEAR_PI
    if np.any(near_pi):
        w = np.array(w)  # writable, 1-d at least through the mask below
        w[near_pi] = _log_near_pi(R[near_pi], v[near_pi])
    return w


def _log_near_pi(R: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``log`` of rotations (n, 3, 3) within ``NEAR_PI`` of ``pi``, ``v`` (n, 3) their ``2 vee(R)``.

    ``t = atan2(|v|, tr R - 1)``, and the axis ``a`` is the largest column of
    ``B = (R + R^T) / 2 - cos(t) I = (1 - cos t) a a^T``, normalised, signed so that ``a . v >= 0``.
    """
    t = np.arctan2(np.linalg.norm(v, axis=-1), np.trace(R, axis1=-2, axis2=-1) - 1.0)
    B = 0.5 * (R + np.swapaxes(R, -1, -2)) - np.cos(t)[:, None, None] * np.eye(3)
    col = np.argmax(np.diagonal(B, axis1=-2, axis2=-1), axis=-1)
    axis = B[np.arange(B.shape[0]), :, col]
    axis = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
    axis = np.where(np.sum(axis * v, axis=-1, keepdims=True) < 0, -axis, axis)
    return axis * t[:, None]


def angle(Ra: np.ndarray, Rb: np.ndarray | None = None) -> np.ndarray:
    """Geodesic angle (radians, in [0, pi]) of ``Ra`` (..., 3, 3), or between ``Ra`` and ``Rb``.

    The angle of ``R = Ra^T Rb`` (or of ``Ra`` alone): ``|log R|``, computed as
    ``atan2(|(R_32 - R_23, R_13 - R_31, R_21 - R_12)|, tr R - 1)``, since the first is ``2 sin t`` and
    the second ``2 cos t``. Unlike ``acos((tr R - 1) / 2)`` it keeps full precision near 0 and near pi
    (where ``acos`` loses half the digits: an angle of 1e-8 rad reads as 0). Broadcasts over leading
    axes.
    """
    Ra = np.asarray(Ra, dtype=float)
    R = Ra if Rb is None else np.swapaxes(Ra, -1, -2) @ np.asarray(Rb, dtype=float)
    tr = R[..., 0, 0] + R[..., 1, 1] + R[..., 2, 2]
    s = np.sqrt((R[..., 2, 1] - R[..., 1, 2]) ** 2 + (R[..., 0, 2] - R[..., 2, 0]) ** 2
                + (R[..., 1, 0] - R[..., 0, 1]) ** 2)
    return np.arctan2(s, tr - 1.0)


def slerp(Ra: np.ndarray, Rb: np.ndarray, tau: np.ndarray | float) -> np.ndarray:
    """Geodesic interpolation ``R(tau) = Ra exp(tau log(Ra^T Rb))`` (..., 3, 3).

    ``R(0) = Ra``, ``R(1) = Rb``, and the rotation turns at constant angular speed about one axis:
    ``angle(R(s), R(t)) = |s - t| angle(Ra, Rb)``. It is the matrix form of the quaternion slerp
    (``pin.Quaternion(Ra).slerp(tau, pin.Quaternion(Rb))``, the shorter way round). ``Ra``, ``Rb``
    (..., 3, 3) and ``tau`` (...) broadcast over leading axes; the logarithm is taken once per
    distinct ``(Ra, Rb)`` pair of the broadcast rotations, so single ``Ra`` and ``Rb`` with many
    ``tau`` cost one ``log`` and one ``exp`` per ``tau``.
    """
    Ra, Rb = np.asarray(Ra, dtype=float), np.asarray(Rb, dtype=float)
    w = log(np.swapaxes(Ra, -1, -2) @ Rb)  # (..., 3) over the rotations' broadcast shape
    step = exp(w * np.asarray(tau, dtype=float)[..., None])
    return Ra @ step


__all__ = ["angle", "exp", "log", "skew", "slerp", "vee"]
