"""Forward kinematics of the 26-degree-of-freedom hand (hand-model.md), vectorised over postures.

Index to little, in the finger frame obtained by ``R[Y, q0]`` from the hand frame Rc, with
``phi_1 = q1``, ``phi_2 = q1 + q2``, ``phi_3 = q1 + q2 + q3`` and ``q3 = 2 q2 / 3``:

.. math::

    O = (d_0, 0, 0), \\quad
    J_1 = O + d_1 (\\cos\\phi_1, \\sin\\phi_1, 0), \\quad
    J_2 = J_1 + d_2 (\\cos\\phi_2, \\sin\\phi_2, 0), \\quad
    M = J_2 + d_3 (\\cos\\phi_3, \\sin\\phi_3, 0).

Thumb, with ``x_1 = (\\cos q_1, \\sin q_1, 0)``, ``z_1 = (0, 0, 1)`` and ``q3 = q2``:

.. math::

    J_1 = O + d_1 x_1, \\quad
    J_2 = J_1 + d_2 (\\cos q_2\\, x_1 - \\sin q_2\\, z_1), \\quad
    M = J_2 + d_3 (\\cos(q_2 + q_3)\\, x_1 - \\sin(q_2 + q_3)\\, z_1).

Finally every point is turned by ``R_Y(q0) = [[c, 0, s], [0, 1, 0], [-s, 0, c]]`` into Rc, and by the
wrist pose ``p_camera = R p_hand + t`` into the camera frame. Angles are radians throughout.
"""

from __future__ import annotations

import numpy as np

from .errors import KinematicsError
from .model import FingerModel, HandModel


def rotation_y(theta: np.ndarray) -> np.ndarray:
    """Rotation matrices about Y by ``theta`` (radians), shape (...,) -> (..., 3, 3)."""
    theta = np.asarray(theta, dtype=float)
    c, s = np.cos(theta), np.sin(theta)
    out = np.zeros(theta.shape + (3, 3))
    out[..., 0, 0] = c
    out[..., 0, 2] = s
    out[..., 1, 1] = 1.0
    out[..., 2, 0] = -s
    out[..., 2, 2] = c
    return out


def _check_angles(q: np.ndarray, trailing: tuple[int, ...], what: str) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    if q.shape[q.ndim - len(trailing):] != trailing:
        raise KinematicsError(f"{what} must have shape (..., {', '.join(map(str, trailing))}), "
                              f"got {q.shape}")
    return q


def finger_points_in_finger_frame(finger: FingerModel, q_rad: np.ndarray) -> np.ndarray:
    """Points O, J1, J2, M of one finger in its frame after ``R[Y, q0]`` (q0 is ignored).

    Parameters
    ----------
    finger:
        The finger's model.
    q_rad:
        ``(q0, q1, q2)`` in radians, shape (..., 3).

    Returns
    -------
    numpy.ndarray
        Shape (..., 4, 3), rows O, J1, J2, M.
    """
    q = _check_angles(q_rad, (3,), "finger angles")
    d0, d1, d2, d3 = finger.lengths_m
    q1, q2 = q[..., 1], q[..., 2]
    q3 = finger.coupling * q2
    out = np.zeros(q.shape[:-1] + (4, 3))
    out[..., :, 0] = d0
    if finger.is_thumb:
        a2 = d1 + d2 * np.cos(q2)
        a3 = a2 + d3 * np.cos(q2 + q3)
        b2 = d2 * np.sin(q2)
        b3 = b2 + d3 * np.sin(q2 + q3)
        c1, s1 = np.cos(q1), np.sin(q1)
        for k, (a, b) in enumerate(((d1, 0.0), (a2, b2), (a3, b3)), start=1):
            out[..., k, 0] = d0 + a * c1
            out[..., k, 1] = a * s1
            out[..., k, 2] = -b
    else:
        phi1, phi2 = q1, q1 + q2
        phi3 = phi2 + q3
        x = d0
        y = 0.0
        for k, (d, phi) in enumerate(((d1, phi1), (d2, phi2), (d3, phi3)), start=1):
            x = x + d * np.cos(phi)
            y = y + d * np.sin(phi)
            out[..., k, 0] = x
            out[..., k, 1] = y
    return out


def finger_points_hand(finger: FingerModel, q_rad: np.ndarray) -> np.ndarray:
    """Points O, J1, J2, M of one finger in the hand frame Rc, shape (..., 3) -> (..., 4, 3)."""
    local = finger_points_in_finger_frame(finger, q_rad)
    q0 = np.asarray(q_rad, dtype=float)[..., 0]
    c, s = np.cos(q0)[..., None], np.sin(q0)[..., None]
    x, y, z = local[..., 0], local[..., 1], local[..., 2]
    out = np.empty(local.shape)
    out[..., 0], out[..., 1], out[..., 2] = c * x + s * z, y, -s * x + c * z
    return out


def hand_points_hand(model: HandModel, angles_rad: np.ndarray) -> np.ndarray:
    """All finger points in the hand frame.

    Parameters
    ----------
    angles_rad:
        Shape (..., 5, 3): per finger (thumb to little) ``(q0, q1, q2)``.

    Returns
    -------
    numpy.ndarray
        Shape (..., 5, 4, 3): finger, point (O, J1, J2, M), xyz.
    """
    q = _check_angles(angles_rad, (5, 3), "hand angles")
    return np.stack([finger_points_hand(f, q[..., i, :]) for i, f in enumerate(model.fingers)],
                    axis=-3)


def transform_points(rotation: np.ndarray, translation: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply ``p' = R p + t`` with batched ``R`` (..., 3, 3), ``t`` (..., 3) to ``points`` (..., N..., 3).

    ``points`` may carry extra point axes after the batch axes of ``R``; they are broadcast.
    """
    R = np.asarray(rotation, dtype=float)
    t = np.asarray(translation, dtype=float)
    p = np.asarray(points, dtype=float)
    extra = p.ndim - (R.ndim - 1)
    R_b = R.reshape(R.shape[:-2] + (1,) * (extra - 1) + (3, 3)) if extra > 1 else R
    t_b = t.reshape(t.shape[:-1] + (1,) * (extra - 1) + (3,)) if extra > 1 else t
    return np.einsum("...ij,...j->...i", R_b, p) + t_b


def hand_points_camera(model: HandModel, rotation: np.ndarray, translation_m: np.ndarray,
                       angles_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Finger points and palm markers in the camera frame for wrist poses and angles.

    Parameters
    ----------
    rotation, translation_m:
        Wrist pose(s), shapes (..., 3, 3) and (..., 3): ``p_camera = R p_hand + t``.
    angles_rad:
        Shape (..., 5, 3).

    Returns
    -------
    fingers_camera_m, markers_camera_m:
        Shapes (..., 5, 4, 3) and (..., 3, 3).
    """
    fingers = hand_points_hand(model, angles_rad)
    R = np.asarray(rotation, dtype=float)
    t = np.asarray(translation_m, dtype=float)
    if R.shape[-2:] != (3, 3) or t.shape[-1:] != (3,):
        raise KinematicsError(f"wrist pose must be R (..., 3, 3) and t (..., 3), got {R.shape}, "
                              f"{t.shape}")
    fingers_cam = np.einsum("...ij,...fpj->...fpi", R, fingers) + t[..., None, None, :]
    markers_cam = np.einsum("...ij,mj->...mi", R, model.markers_hand_m) + t[..., None, :]
    return fingers_cam, markers_cam


def full_angles(model: HandModel, angles_rad: np.ndarray) -> np.ndarray:
    """Append the coupled ``q3`` to ``(q0, q1, q2)``: shape (..., 5, 3) -> (..., 5, 4)."""
    q = _check_angles(angles_rad, (5, 3), "hand angles")
    coupling = np.array([f.coupling for f in model.fingers])
    return np.concatenate([q, (q[..., 2] * coupling)[..., None]], axis=-1)
