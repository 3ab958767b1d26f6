"""The wrist pose where the three palm dots leave it ill-conditioned: the dots fused with the prediction.

Three points fix six pose parameters exactly, but not always well. Seen near frontally, the dots'
triangle changes only to second order when the hand tilts, so the pose's tilt is ill-conditioned: a
few tenths of a pixel of dot noise move the exact solution by several degrees, and the two P3P
branches (mirror tilts) come within the noise of each other. A tracker that takes the exact
solution continuous with its prediction then slides onto the mirror branch as the hand passes there,
and stays on it while every fingertip is hidden (a fist), with nothing in the image to turn it back.

Conditioning
------------
With ``x = (w, t)`` the pose increment (``R <- exp([w]_x) R``, ``t <- t + dt``) and ``J`` the 6x6
Jacobian of the dots' normalised image points ``pi(R M_i + t)``, dot noise of standard deviation
``sigma_n`` (normalised units: ``sigma_px / f``) gives the pose the covariance

.. math::

    \\Sigma_d = \\sigma_n^2 (J^T J)^{-1},

and the rotation's worst standard deviation is the square root of the largest eigenvalue of its
3x3 rotation block.

Fusion
------
Where that exceeds :attr:`WristPrior.gate_deg` (the prediction's own standard deviation), the pose
is the maximum a posteriori one under the prediction ``(R_p, t_p)`` (the smoother's
constant-velocity prediction):

.. math::

    \\min_{R, t} \\; \\sum_i \\frac{|\\pi(R M_i + t) - m_i|^2}{\\sigma_n^2}
    + \\frac{|\\log(R R_p^T)|^2}{\\sigma_R^2} + \\frac{|t - t_p|^2}{\\sigma_t^2},

by Gauss-Newton from the prediction (the prior's residual ``log(R R_p^T)`` has Jacobian ``I`` to
first order in ``w``). The dots still fix every direction they measure well; only the weak tilt is
carried by the motion, so the pose follows the hand through the frontal view on the branch it
came on. Elsewhere the exact solution is kept unchanged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import so3
from .camera import PinholeCamera
from .posture import WristPose


@dataclass(frozen=True)
class WristPrior:
    """How the prediction steadies an ill-conditioned wrist pose (see the module docstring).

    Attributes
    ----------
    dot_sigma_px:
        Standard deviation of a palm dot's centre, pixels.
    rotation_sigma_deg, translation_sigma_m:
        Per-axis standard deviations of the prediction's error. The One Euro prediction of the
        project's rendered sequences is off by 2.2 degrees and 2.3 mm at the 68th percentile of the
        3-D error (about 1.9 per-axis sigmas) but 8.6 degrees at the 90th, and it is made from the
        tracker's own past poses (its errors persist from frame to frame): 3 degrees. The translation,
        which the dots fix well, is given room.
    gate_deg:
        The exact pose is kept while its rotation's worst standard deviation stays under this: by
        default the prediction's own, so the prediction is used only where the dots know the
        rotation worse than it does. (A prior of 1.5 degrees used from a 2 degree gate let
        ``render_wander`` drift 7 degrees within 10 frames onto a wrong palm labelling.)
    """

    dot_sigma_px: float = 0.3
    rotation_sigma_deg: float = 3.0
    translation_sigma_m: float = 0.005
    gate_deg: float = 3.0


def projection_jacobian(markers_hand_m: np.ndarray, rotation: np.ndarray, translation_m: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray]:
    """The dots' normalised image points (N, 2) under a pose and their Jacobian (2N, 6) with respect
    to ``(w, t)`` (rows ``x_0, y_0, x_1, ...``).

    With ``p = R M + t = (a, b, c) + t`` and ``z = c + t_z``: ``dp/dw = -[R M]_x``, ``dp/dt = I`` and
    ``d(x, y)/dp = [[1/z, 0, -x/z], [0, 1/z, -y/z]]``: the rows of
    :func:`handposture.palm_pose.refine_pose`'s Newton steps, which it writes on plain floats for
    speed.
    """
    rm = np.asarray(markers_hand_m, float) @ np.asarray(rotation, float).T
    p = rm + np.asarray(translation_m, float)
    iz = 1.0 / p[:, 2]
    xy = p[:, :2] * iz[:, None]
    d_proj = np.zeros((len(p), 2, 3))
    d_proj[:, 0, 0] = d_proj[:, 1, 1] = iz
    d_proj[:, :, 2] = -xy * iz[:, None]
    d_point = np.concatenate([-so3.skew(rm), np.broadcast_to(np.eye(3), (len(p), 3, 3))], axis=2)
    return xy, np.einsum("nij,njk->nik", d_proj, d_point).reshape(-1, 6)


def rotation_sigma_deg(markers_hand_m: np.ndarray, pose: WristPose, sigma_normalized: float) -> float:
    """The rotation's worst standard deviation (degrees) under dot noise ``sigma_normalized``
    (``sqrt(lambda_max)`` of the rotation block of ``sigma_n^2 (J^T J)^-1``; inf where ``J`` is singular)."""
    _, J = projection_jacobian(markers_hand_m, pose.rotation, pose.translation_m)
    try:
        cov = np.linalg.inv(J.T @ J) * sigma_normalized ** 2
    except np.linalg.LinAlgError:
        return math.inf
    return math.degrees(math.sqrt(max(float(np.linalg.eigvalsh(cov[:3, :3])[-1]), 0.0)))


def fused_pose(markers_hand_m: np.ndarray, xy_normalized: np.ndarray, prediction: WristPose,
               sigma_normalized: float, prior: WristPrior, iterations: int = 6) -> WristPose:
    """The maximum a posteriori pose of the module docstring, by Gauss-Newton from ``prediction``."""
    M = np.asarray(markers_hand_m, float)
    m = np.asarray(xy_normalized, float).ravel()
    prior_w2 = np.r_[np.full(3, math.radians(prior.rotation_sigma_deg) ** -2),
                     np.full(3, prior.translation_sigma_m ** -2)]
    R, t = np.array(prediction.rotation, float), np.array(prediction.translation_m, float)
    for _ in range(iterations):
        # Normal equations of the stacked residuals (dots / sigma_n, prior / its sigmas).
        xy, J = projection_jacobian(M, R, t)
        H = J.T @ J / sigma_normalized ** 2 + np.diag(prior_w2)
        g = J.T @ (xy.ravel() - m) / sigma_normalized ** 2 + prior_w2 * np.r_[
            so3.log(R @ prediction.rotation.T), t - prediction.translation_m]
        step = np.linalg.solve(H, -g)
        R, t = so3.exp(step[:3]) @ R, t + step[3:]
        if np.max(np.abs(step)) < 1e-8:
            break
    U, _, Vt = np.linalg.svd(R)
    return WristPose(U @ Vt, t)


def steadied_wrist(camera: PinholeCamera, markers_hand_m: np.ndarray, palm_uv_px: np.ndarray,
                   measured: WristPose, prediction: WristPose, prior: WristPrior) -> WristPose:
    """``measured`` (the exact three-dot pose) where the dots condition its rotation within
    ``prior.gate_deg``, else the dots fused with ``prediction`` (:func:`fused_pose`); ``measured``
    too when the fusion does not give a finite pose with every dot in front of the camera (a
    prediction behind it)."""
    sigma_n = prior.dot_sigma_px / camera.fx
    if rotation_sigma_deg(markers_hand_m, measured, sigma_n) < prior.gate_deg:
        return measured
    M = np.asarray(markers_hand_m, float)
    if np.any((M @ prediction.rotation.T + prediction.translation_m)[:, 2] <= 0):
        return measured
    xy = camera.pixel_to_normalized(np.asarray(palm_uv_px, float))
    with np.errstate(all="ignore"):
        fused = fused_pose(M, xy, prediction, sigma_n, prior)
    z = (M @ fused.rotation.T + fused.translation_m)[:, 2]
    if not (np.all(np.isfinite(fused.rotation)) and np.all(np.isfinite(z)) and np.all(z > 0)):
        return measured
    return fused
