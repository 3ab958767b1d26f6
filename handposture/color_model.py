"""The glove's colour model: what a tip pixel and a palm-dot pixel look like in this camera, now.

Pixels are classified in OpenCV's HSV (H in 0..180, S and V in 0..255), which separates
chromaticity (hue, saturation) from brightness (value). A pixel belongs to tip ``k`` when

.. math::

    d_H(H, H_k) \\le \\tau_k, \\qquad S \\ge S_{min,k}, \\qquad V \\ge V_{min},

with the circular hue distance ``d_H`` and a tolerance ``tau_k`` of 45 % of the hue distance to the
nearest other tip colour (capped at 12), so neighbouring colours never share a pixel. A pixel seeds a
palm dot when it is unsaturated (``S <= S_max``) and either bright for this scene (``V >= V_seed``)
or a bright spot on its surround: its white top-hat (``V`` minus the morphological opening of ``V``
by a square larger than a dot, i.e. its excess over the dark glove around it) is at least
``C_min`` (see :func:`handposture.blobs.white_mask`).

The model starts from the hand model's colours (:func:`cue_colors`) and :class:`ColorAdapter`
re-estimates it on every confidently tracked frame: the palm dots' peak value ``V_d`` and the
glove's value ``V_g`` around them (the scene's exposure), each tip's hue and saturation. With the
contrast ``c = V_d - V_g``,

.. math::

    V_{seed} = V_g + 0.7\\, c, \\qquad C_{min} = 0.35\\, c, \\qquad
    H_k \\leftarrow (1 - a) H_k + a\\, \\bar H_k, \\qquad S_{min,k} = 0.45\\, \\bar S_k,

with a forgetting rate ``a`` (1 on the first confident frame, so a dim or bright camera is adopted
at once), each tip's hue kept within half its tolerance of the model's (a tip never drifts into
its neighbour's colour). A lamp switched on mid-video is followed within a few frames.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import cv2
import numpy as np

from .errors import TrackingError
from .model import FINGER_NAMES, HandModel


def _hsv(rgb: np.ndarray) -> np.ndarray:
    bgr = np.uint8([[np.clip(np.round(np.asarray(rgb, float)[::-1]), 0, 255)]])
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV)[0, 0].astype(float)


def _hue_distance(a: float, b: float) -> float:
    d = abs(a - b) % 180.0
    return min(d, 180.0 - d)


@dataclass(frozen=True)
class CueColors:
    """Segmentation thresholds (OpenCV HSV units), from the model's colours or adapted to the scene.

    Attributes
    ----------
    tip_ranges:
        Per tip, a tuple of one or two ``(lower, upper)`` HSV bounds for ``cv2.inRange`` (two when
        the hue interval wraps past 0, as for red).
    tip_hue, tip_tolerance, tip_min_saturation:
        Per tip, hue centre, half-width (0..180 scale) and least saturation.
    white_max_saturation, white_seed_value, min_value:
        Palm-dot thresholds and the darkest pixel any cue may have.
    glove_value:
        The glove's V, the darkness expected around a palm dot.
    dot_value:
        The palm dots' peak V in this scene.
    white_min_contrast:
        Least white top-hat (excess of V over the dark surround) of a palm-dot seed pixel.
    """

    tip_ranges: tuple
    tip_hue: np.ndarray
    tip_tolerance: np.ndarray
    tip_min_saturation: np.ndarray
    white_max_saturation: float
    white_seed_value: float
    min_value: float
    glove_value: float
    dot_value: float
    white_min_contrast: float

    @property
    def dot_contrast(self) -> float:
        """``V_d - V_g``: how much brighter the dots are than the glove."""
        return self.dot_value - self.glove_value

    @property
    def dark_value(self) -> float:
        """``V_g + 0.35 c``: at or below this brightness a pixel is glove (an occluding finger, the
        dark phalanx a tip is attached to)."""
        return self.glove_value + 0.35 * self.dot_contrast


def tip_ranges(hue: np.ndarray, tolerance: np.ndarray, min_saturation: np.ndarray,
               min_value: float) -> tuple:
    """``cv2.inRange`` bounds per tip: one or two ``(lower, upper)`` pairs (two where the hue
    interval wraps past 0 or 180)."""
    ranges = []
    for h, t, s_min in zip(np.asarray(hue, float), np.asarray(tolerance, float),
                           np.asarray(min_saturation, float), strict=True):
        lo, hi = h - t, h + t
        if lo < 0:
            parts = [((0, s_min, min_value), (hi, 255, 255)), ((180 + lo, s_min, min_value), (180, 255, 255))]
        elif hi > 179:
            parts = [((lo, s_min, min_value), (180, 255, 255)), ((0, s_min, min_value), (hi - 180, 255, 255))]
        else:
            parts = [((lo, s_min, min_value), (hi, 255, 255))]
        ranges.append(tuple((np.array(a, float), np.array(b, float)) for a, b in parts))
    return tuple(ranges)


def _check_colours(model: HandModel, tips: list, marker: np.ndarray, glove: np.ndarray, where: str) -> list:
    """Raise for colours that cannot be segmented; return each tip's hue tolerance."""
    for f, hsv in zip(model.fingers, tips, strict=True):
        if hsv[1] < 0.35 * 255:
            raise TrackingError(
                f"{where}key 'fingers.{f.name}.tip_color': colour {f.tip_color_rgb.astype(int).tolist()} "
                f"is too grey (saturation {hsv[1] / 2.55:.0f} %) to be segmented by hue; "
                "use a saturated colour (>= 35 %)")
        if hsv[2] < 0.3 * 255:
            raise TrackingError(
                f"{where}key 'fingers.{f.name}.tip_color': colour is too dark to tell from the glove")
    tol = []
    for i, (f, hsv) in enumerate(zip(model.fingers, tips, strict=True)):
        others = [_hue_distance(hsv[0], o[0]) for j, o in enumerate(tips) if j != i]
        nearest = min(others)
        if nearest < 6.0:
            j = [k for k in range(5) if k != i][int(np.argmin(others))]
            raise TrackingError(
                f"{where}keys 'fingers.{f.name}.tip_color' and 'fingers.{FINGER_NAMES[j]}.tip_color': "
                f"hues are only {2 * nearest:.0f} degrees apart; tip colours must differ by >= 12 degrees "
                "of hue so that each tip can be told from the others")
        tol.append(min(0.45 * nearest, 12.0))
    if marker[1] > 0.25 * 255 or marker[2] < 0.6 * 255:
        raise TrackingError(
            f"{where}key 'palm.marker_color': {model.marker_color_rgb.astype(int).tolist()} is not "
            "white enough (needs saturation <= 25 % and value >= 60 %) to be told from the tips")
    if glove[2] > 0.5 * marker[2]:
        raise TrackingError(
            f"{where}key 'glove.color': the glove must be dark (value below half the markers') so "
            "the white dots and the tips stand out against it")
    return tol


def cue_colors(model: HandModel, path: str | None = None) -> CueColors:
    """Thresholds from the model's colours; raises :class:`TrackingError` for colours that cannot work.

    The tip colours must be saturated (S >= 35 %) and their hues at least 12 degrees apart, the
    palm markers nearly white (S <= 25 %, V >= 60 %), and the glove darker than half the markers.
    """
    tips = [_hsv(f.tip_color_rgb) for f in model.fingers]
    marker, glove = _hsv(model.marker_color_rgb), _hsv(model.glove_color_rgb)
    tol = np.array(_check_colours(model, tips, marker, glove, f"{path}: " if path else ""))
    hue = np.array([h[0] for h in tips])
    s_min = np.array([max(70.0, 0.45 * h[1]) for h in tips])
    return CueColors(
        tip_ranges=tip_ranges(hue, tol, s_min, 25.0), tip_hue=hue, tip_tolerance=tol,
        tip_min_saturation=s_min,
        white_max_saturation=70.0, white_seed_value=max(0.78 * marker[2], glove[2] + 60), min_value=25.0,
        glove_value=float(glove[2]), dot_value=float(marker[2]),
        white_min_contrast=25.0)  # the scene's exposure is not known yet: a noise floor


def _circular_mean_hue(h: np.ndarray) -> float:
    """Mean of OpenCV hues (0..180, circular), in 0..180."""
    a = np.asarray(h, float) * (math.pi / 90.0)
    return float(math.atan2(np.sin(a).mean(), np.cos(a).mean()) * 90.0 / math.pi) % 180.0


class ColorAdapter:
    """Re-estimates the scene's exposure and each cue's colour on confidently tracked frames.

    Parameters
    ----------
    prior:
        The model's colours (:func:`cue_colors`): the starting point and the anchor of the tip hues.
    rate:
        Forgetting rate ``a`` per confident frame after the first (see the module docstring).
    every:
        Sample one confident frame in ``every`` (the others are skipped), folded in with the rate
        of ``every`` frames, ``1 - (1 - a)^every``: the same time constant at a third of the cost.
    """

    def __init__(self, prior: CueColors, rate: float = 0.3, every: int = 3):
        self.prior = prior
        self.rate = float(rate)
        self.every = max(1, int(every))
        self.reset()

    def reset(self) -> None:
        self.colors = self.prior
        self.frames = 0
        self._skipped = 0

    def update(self, image_bgr: np.ndarray, uv_px: np.ndarray, radius_px: np.ndarray,
               seen: np.ndarray) -> CueColors:
        """Fold in one confident frame's cues (the :class:`~handposture.cues.CueSet` arrays: palm
        dots 0..2 then tips); returns (and keeps) the adapted :class:`CueColors`."""
        if self.frames and self._skipped + 1 < self.every:
            self._skipped += 1
            return self.colors
        self._skipped = 0
        dots = [self._dot_sample(image_bgr, uv_px[i], radius_px[i]) for i in range(3) if seen[i]]
        dots = [d for d in dots if d is not None]
        if not dots:
            return self.colors
        peak = float(np.median([d[0] for d in dots]))
        glove = float(np.median([d[1] for d in dots]))
        if peak - glove < 20.0:  # not a white dot on a dark glove: nothing to learn from
            return self.colors
        a = 1.0 if self.frames == 0 else 1.0 - (1.0 - self.rate) ** self.every
        c = self.colors
        dot_v = (1 - a) * c.dot_value + a * peak
        glove_v = (1 - a) * c.glove_value + a * glove
        contrast = dot_v - glove_v
        hue, s_min = c.tip_hue.copy(), c.tip_min_saturation.copy()
        for k in range(5):
            if not seen[3 + k]:
                continue
            sample = self._tip_sample(image_bgr, uv_px[3 + k], radius_px[3 + k], c, k)
            if sample is None:
                continue
            h_obs, s_obs = sample
            prior_h, tol = float(self.prior.tip_hue[k]), float(self.prior.tip_tolerance[k])
            d = ((h_obs - hue[k] + 90.0) % 180.0) - 90.0
            h_new = (hue[k] + a * d) % 180.0
            off = ((h_new - prior_h + 90.0) % 180.0) - 90.0
            hue[k] = (prior_h + min(max(off, -0.5 * tol), 0.5 * tol)) % 180.0
            s_min[k] = (1 - a) * s_min[k] + a * min(max(0.45 * s_obs, 40.0), 120.0)
        min_value = min(25.0, max(8.0, glove_v + 0.1 * contrast))
        self.colors = dataclasses.replace(
            c, tip_hue=hue, tip_min_saturation=s_min,
            tip_ranges=tip_ranges(hue, c.tip_tolerance, s_min, min_value), min_value=min_value,
            white_seed_value=glove_v + 0.7 * contrast, glove_value=glove_v, dot_value=dot_v,
            white_min_contrast=max(15.0, 0.35 * contrast))
        self.frames += 1
        return self.colors

    @staticmethod
    def _patch(image_bgr: np.ndarray, uv, radius: float, reach: float):
        if not (np.all(np.isfinite(uv)) and math.isfinite(radius) and radius >= 1.0):
            return None
        half = int(math.ceil(reach * radius)) + 1
        u, v = int(round(float(uv[0]))), int(round(float(uv[1])))
        h, w = image_bgr.shape[:2]
        if u - half < 0 or v - half < 0 or u + half >= w or v + half >= h:
            return None
        hsv = cv2.cvtColor(image_bgr[v - half:v + half + 1, u - half:u + half + 1], cv2.COLOR_BGR2HSV)
        yy, xx = np.mgrid[-half:half + 1, -half:half + 1]
        return hsv, np.hypot(xx + (u - float(uv[0])), yy + (v - float(uv[1])))

    def _dot_sample(self, image_bgr, uv, radius) -> tuple[float, float] | None:
        """``(peak V, glove V)`` of one palm dot: 90th percentile inside 0.7 r, 20th percentile of the
        ring 1.8-2.6 r (the glove around it; a dot near the hand's silhouette has background on
        part of its ring)."""
        got = self._patch(image_bgr, uv, float(radius), 2.6)
        if got is None:
            return None
        hsv, dist = got
        value = hsv[..., 2]
        inner, ring = value[dist <= 0.7 * radius], value[(dist >= 1.8 * radius) & (dist <= 2.6 * radius)]
        if inner.size < 3 or ring.size < 8:
            return None
        return float(np.percentile(inner, 90)), float(np.percentile(ring, 20))

    @staticmethod
    def _tip_sample(image_bgr, uv, radius, colors: CueColors, k: int) -> tuple[float, float] | None:
        """``(mean hue, median saturation)`` of the tip-coloured pixels inside 0.8 r of a tip."""
        got = ColorAdapter._patch(image_bgr, uv, float(radius), 1.0)
        if got is None:
            return None
        hsv, dist = got
        mask = np.zeros(dist.shape, bool)
        for lo, hi in colors.tip_ranges[k]:
            mask |= cv2.inRange(hsv, lo, hi) > 0
        mask &= dist <= 0.8 * radius
        if np.count_nonzero(mask) < 4:
            return None
        return _circular_mean_hue(hsv[..., 0][mask]), float(np.median(hsv[..., 1][mask]))
