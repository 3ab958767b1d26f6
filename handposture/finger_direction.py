"""Where a fingertip's finger leaves it in the image: a second cue that fixes the abduction.

One tip cue leaves a finger's posture a one-parameter family (the abduction ``q0``,
:mod:`handposture.fingers`). The dark glove finger, though, is attached to the coloured tip sphere
along the direction of its last phalanx, and wherever the finger is seen against something lighter
than the glove (the background, a lit object) that direction is measurable: on a ring of radius
``rho`` around the tip centre, the glove-dark samples form one arc whose width matches the phalanx,

.. math::

    \\Delta\\theta \\approx 2 \\arcsin(w / \\rho),

with ``w`` the phalanx radius in pixels. The arc's circular mean is the observed direction
``theta_obs``. Each candidate of the family predicts it as the image direction from the projected
tip ``M`` to the projected distal joint ``J2``; candidates are weighed by

.. math::

    \\log L(q_0) = -\\frac{\\nu + 1}{2} \\log\\Big(1 + \\frac{d_\\theta(\\theta(q_0), \\theta_{obs})^2}
        {\\nu \\sigma_\\theta^2}\\Big),

``d_theta`` the circular difference: a Student-t of ``nu`` (:data:`NU`) degrees of freedom, since a
direction measured on another finger's edge, or on a tip half hidden behind one, says little of this
finger, and a Gaussian let one such measurement outweigh every other term of the family by up to 30
nats; its log grows only logarithmically in the difference, yet still prefers the nearer candidate
when every one is far (a measurement biased for all of them). A ring that is dark almost all round
(the finger seen against the palm or another finger), or whose dark part is not one arc of a
phalanx's width, gives no direction: the family is left to the other terms.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from .camera import PinholeCamera
from .kinematics import finger_points_hand
from .model import FingerModel, HandModel

#: Samples on the ring around a tip.
RING_SAMPLES = 64

#: Ring radii, in tip radii (two rings: a dark arc must be on both).
RING_RADII = (1.45, 1.9)

#: A ring whose dark part covers more than this fraction gives no direction (seen against the hand).
MAX_DARK_FRACTION = 0.5

#: Scale of the observed direction's error, radians: the Student-t's (its standard deviation is
#: sqrt(NU / (NU - 2)) = 1.7 times this), and three of it the most the two rings' arcs may differ.
SIGMA_RAD = 0.12

#: Degrees of freedom of the direction's Student-t likelihood. Measured on the first 40 grasp
#: demonstrations (9183 directions of tips at least half visible, against the true tip-to-J2 image
#: direction): the core is narrow (median error 0.015 rad) but 11.9 % lie beyond 3 sigma (0.36 rad),
#: 26 % of the partly hidden tips' and 35 % of the little finger's. A mixture with a uniform outlier
#: share of 12 % (flat beyond 0.4 rad) lost the candidates' order where a measurement was biased for
#: all of them (sample_wave's ring and little: 3 -> 10 mm); the t's tails keep it.
NU = 3.0


#: The ring's unit offsets (RING_SAMPLES,), computed once; their extremes (exactly +-1, at 0, pi/2,
#: pi, 3pi/2) bound a ring of any positive radius.
_RING_ANGLES = np.arange(RING_SAMPLES) * (2 * math.pi / RING_SAMPLES)
_RING_COS, _RING_SIN = np.cos(_RING_ANGLES), np.sin(_RING_ANGLES)
_COS_MIN, _COS_MAX = float(_RING_COS.min()), float(_RING_COS.max())
_SIN_MIN, _SIN_MAX = float(_RING_SIN.min()), float(_RING_SIN.max())


def _ring_dark(value: np.ndarray, centre: np.ndarray, radius: float,
               dark_value: float) -> np.ndarray | None:
    """Dark flags (RING_SAMPLES,) of the ring (``radius > 0``), or None when it leaves the image."""
    h, w = value.shape[:2]
    cx, cy = float(centre[0]), float(centre[1])
    # The ring's extremes without a reduction: c + r * cos is monotone in cos for r > 0.
    if (cx + radius * _COS_MIN < 0 or cy + radius * _SIN_MIN < 0 or cx + radius * _COS_MAX > w - 1
            or cy + radius * _SIN_MAX > h - 1):
        return None
    x = cx + radius * _RING_COS
    y = cy + radius * _RING_SIN
    samples = cv2.remap(value, x.astype(np.float32)[None], y.astype(np.float32)[None], cv2.INTER_LINEAR)
    return samples[0] <= dark_value


def _single_arc(dark: np.ndarray) -> tuple[float, int] | None:
    """``(centre angle, length in samples)`` of the only run of dark samples of a circular ring."""
    flags = dark.tobytes()  # one byte (0 or 1) a sample: the runs found by bytes' search
    count = flags.count(1)
    if count == 0 or count == len(flags):
        return None
    start = flags.index(0)  # a light sample: runs do not wrap across it
    d = flags[start:] + flags[:start]
    a = d.index(1)
    b = a + count
    if d.count(0, a, b):  # the dark samples are not one run
        return None
    mid = (start + (a + b - 1) / 2.0) % RING_SAMPLES
    return mid * 2 * math.pi / RING_SAMPLES, b - a


def attachment_direction(value: np.ndarray, centre_uv: np.ndarray, tip_radius_px: float,
                         phalanx_radius_px: float, dark_value: float) -> float | None:
    """The image direction (radians, ``atan2(dv, du)``) in which the finger leaves its tip, or None.

    ``value`` is the image's V channel (H, W) (uint8 or float32), ``centre_uv`` the tip's centre,
    ``dark_value`` the brightness at or below which a pixel is glove.
    """
    if not (np.all(np.isfinite(centre_uv)) and tip_radius_px > 1.0 and phalanx_radius_px > 0.5):
        return None
    value = value if value.dtype == np.float32 else value.astype(np.float32)
    angles = []
    for k in RING_RADII:
        rho = k * tip_radius_px
        dark = _ring_dark(value, centre_uv, rho, dark_value)
        if dark is None or np.count_nonzero(dark) / len(dark) > MAX_DARK_FRACTION:
            return None
        arc = _single_arc(dark)
        if arc is None:
            return None
        expected = 2.0 * math.asin(min(1.0, phalanx_radius_px / rho)) * RING_SAMPLES / (2 * math.pi)
        if not 0.4 * expected <= arc[1] <= 2.5 * expected + 2:
            return None
        angles.append(arc[0])
    diff = (angles[1] - angles[0] + math.pi) % (2 * math.pi) - math.pi
    if abs(diff) > 3 * SIGMA_RAD:
        return None
    return (angles[0] + 0.5 * diff) % (2 * math.pi)


def direction_log_likelihood(predicted_rad: np.ndarray, observed_rad: float) -> np.ndarray:
    """``log L`` of candidates whose predicted directions are ``predicted_rad`` (any shape): the
    Student-t of the module docstring, 0 at the observed direction."""
    d = (np.asarray(predicted_rad, float) - observed_rad + math.pi) % (2 * math.pi) - math.pi
    return -0.5 * (NU + 1.0) * np.log1p((d / SIGMA_RAD) ** 2 / NU)


def observed_directions(image_bgr: np.ndarray, cues_uv_px: np.ndarray, cues_radius_px: np.ndarray,
                        cues_seen: np.ndarray, predicted_radius_px: np.ndarray | None,
                        phalanx_to_tip_ratio: float, dark_value: float,
                        fingers: tuple[int, ...] = (1, 2, 3, 4)) -> np.ndarray:
    """The attachment direction (:func:`attachment_direction`) of each of ``fingers`` (0 the thumb) in
    a frame, NaN where its tip is not seen, its patch leaves the image or no single arc is found.

    The cues are in the tracker's order (palm dots 0..2, then the tips): finger ``f``'s tip is cue
    ``3 + f``. Each tip is measured in a patch of half-size ``2 r + 3`` px around its centre, ``r``
    its radius (at least the predicted one), on the patch's brightness ``V = max(B, G, R)``, with a
    phalanx of radius ``phalanx_to_tip_ratio * r``.
    """
    out = np.full(len(fingers), np.nan)
    h, w = image_bgr.shape[:2]
    for i, f in enumerate(fingers):
        k = 3 + f
        if not cues_seen[k]:
            continue
        r = float(cues_radius_px[k])
        if predicted_radius_px is not None and math.isfinite(float(predicted_radius_px[k])):
            r = max(r, float(predicted_radius_px[k]))
        uv = cues_uv_px[k]
        half = int(math.ceil(2.0 * r)) + 3
        u0, v0 = int(uv[0]) - half, int(uv[1]) - half
        if u0 < 0 or v0 < 0 or u0 + 2 * half + 1 > w or v0 + 2 * half + 1 > h:
            continue
        patch = image_bgr[v0:v0 + 2 * half + 1, u0:u0 + 2 * half + 1]
        value = cv2.max(cv2.max(patch[..., 0], patch[..., 1]), patch[..., 2])
        got = attachment_direction(value, uv - [u0, v0], r, phalanx_to_tip_ratio * r, dark_value)
        if got is not None:
            out[i] = got
    return out


def candidate_direction_loglik(finger: FingerModel, camera: PinholeCamera, q: np.ndarray, R: np.ndarray,
                               t: np.ndarray, direction: float) -> np.ndarray:
    """``log L`` (K,) of a finger's candidate angles ``q`` (K, 3) under the wrist pose ``(R, t)``:
    the image direction from its projected tip M to its projected distal joint J2 against the
    observed ``direction`` (:func:`direction_log_likelihood`); zeros when a candidate's points are
    behind the camera."""
    pts = finger_points_hand(finger, q)[:, 2:] @ R.T + t
    if np.any(pts[..., 2] <= 0.01):
        return np.zeros(len(q))
    uv = camera.project(pts.reshape(-1, 3)).reshape(-1, 2, 2)  # (K, [J2, M], 2)
    d = uv[:, 0] - uv[:, 1]
    return direction_log_likelihood(np.arctan2(d[:, 1], d[:, 0]), direction)


def family_direction_scores(model: HandModel, camera: PinholeCamera, R: np.ndarray, t: np.ndarray,
                            cand: np.ndarray, directions: np.ndarray, seen: np.ndarray) -> np.ndarray:
    """``log L`` (4, K) of the candidates ``cand`` (4, K, 3) of index..little against their observed
    directions (4,) (:func:`candidate_direction_loglik`; zeros where a finger is not seen or has no
    direction)."""
    out = np.zeros(cand.shape[:2])
    for i in np.nonzero(np.isfinite(directions) & seen)[0]:
        out[i] = candidate_direction_loglik(model.fingers[1 + i], camera, np.nan_to_num(cand[i]), R, t,
                                            float(directions[i]))
    return out
