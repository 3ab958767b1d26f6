"""Colour masks and blobs: the pixels of a cue's colour, its connected blobs, their scores and centres.

Colours come from the hand model (:mod:`handposture.color_model`). A pixel belongs to tip ``k`` when,
in OpenCV's HSV (H in 0..180, S and V in 0..255),

.. math::

    d_H(H, H_k) \\le \\tau_k, \\qquad S \\ge S_{min,k}, \\qquad V \\ge V_{min},

with the circular hue distance ``d_H`` and a tolerance ``tau_k`` of 45 % of the hue distance to the
nearest other tip colour (capped), so neighbouring colours never share a pixel. A pixel is a palm-dot
pixel when it is unsaturated and bright (``S <= S_max``, ``V >= V_seed``); the dot is then re-grown at
a lower, local threshold halfway between the surrounding glove and the dot's peak, so that the
shaded side of the sphere is included and the centroid is not pulled towards the light
(:func:`refine_white`).

Every connected blob in a search window is scored (``score`` in 0..1, the product of)

* area against the expected area ``pi r^2`` (``r`` from the predicted depth, if known),
* fill ratio ``area / (pi (max(w, h) / 2)^2)`` (a disk fills ~1, streaks and clutter less),
* distance to the predicted position relative to the window,
* for palm dots, darkness of the ring around the blob (a dot sits on the dark glove; highlights on
  coloured tips and the bright background do not),

and the best blob above :data:`MIN_SCORE` is the cue, its centroid the sub-pixel position (pixel
centres at integer coordinates, as in :mod:`handposture.camera`) and its score the confidence.

Two palm dots touching in the image make one white component, and a dot on the silhouette merges with
a bright background: :mod:`handposture.white_dots` splits such components into the dots they hold.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import cv2
import numpy as np

from .color_model import CueColors
from .white_dots import (  # noqa: F401 (re-exported)
    arc_dots,
    bright_cores,
    components,
    unchanged_pieces,
    white_pieces,
)

#: Blobs scoring below this are rejected.
MIN_SCORE = 0.15


@dataclass(frozen=True)
class Blob:
    """One scored blob.

    Attributes
    ----------
    uv:
        Shape (2,), centre in frame pixels.
    area:
        Pixel count.
    score:
        Score in 0..1 (see the module docstring).
    weak:
        Kept only by a ring floor: background, not glove, around it.
    edge_radius_px:
        Sub-pixel radius of the disk fitted to the whole outline of a tip seen (nearly) whole, its
        apparent size (:mod:`handposture.tip_size`); NaN when not measured.
    """

    uv: np.ndarray
    area: float
    score: float
    weak: bool = False
    edge_radius_px: float = math.nan


def all_finite(a) -> bool:
    """``numpy.all(numpy.isfinite(a))`` for a few numbers, without the NumPy call overhead."""
    return all(map(math.isfinite, np.asarray(a, float).ravel().tolist()))


# ---------------------------------------------------------------------- masks
def range_mask(hsv: np.ndarray, parts: tuple) -> np.ndarray:
    """Pixels of ``hsv`` inside one or two ``(low, high)`` HSV ranges (a hue range may wrap)."""
    mask = cv2.inRange(hsv, parts[0][0], parts[0][1])
    if len(parts) > 1:
        mask |= cv2.inRange(hsv, parts[1][0], parts[1][1])
    return mask


def white_seeds(hsv: np.ndarray, colors: CueColors) -> np.ndarray:
    """The window's unsaturated pixels bright for this scene (``S <= S_max``, ``V >= V_seed``)."""
    return cv2.inRange(hsv, (0, 0, colors.white_seed_value), (180, colors.white_max_saturation, 255))


def white_mask(hsv: np.ndarray, colors: CueColors, radius: float, level: float | None,
               frame_width: int, seeds: np.ndarray | None = None) -> np.ndarray:
    """Palm-dot seed pixels of a window: unsaturated and bright for this scene or, with a
    ``level``, also bright spots on their surround (white top-hat, see
    :mod:`handposture.color_model`) at least ``level`` times as bright as the brightest of them.

    The top-hat's square is wider than a dot (``2.5 r``, or 4 % of the image width when the
    dot's size is not known), so the opening keeps the glove's and the background's level and
    removes the dots. The contrast a seed needs is the scene's ``C_min``, or 40 % of the
    strongest unsaturated spot of the window, whichever is larger (noise alone never seeds).
    A bright gap of background between dark fingers is such a spot too; ``level`` (tried from
    high to low by :meth:`~handposture.cue_detector.CueDetector.find_whites`) keeps it apart from
    the dots, which are brighter.

    ``seeds``: :func:`white_seeds` of ``hsv`` when the caller has it (one per window for every
    level); it is not modified.
    """
    c = colors
    mask = white_seeds(hsv, c) if seeds is None else seeds
    if level is None:
        return mask
    side = 2.5 * radius if math.isfinite(radius) and radius > 0 else 0.04 * frame_width
    k = 2 * int(math.ceil(side / 2.0)) + 1
    if min(hsv.shape[:2]) <= k:
        return mask
    value = np.ascontiguousarray(hsv[..., 2])
    tophat = cv2.morphologyEx(value, cv2.MORPH_TOPHAT, cv2.getStructuringElement(cv2.MORPH_RECT, (k, k)))
    low_s = cv2.inRange(hsv, (0, 0, c.min_value), (180, c.white_max_saturation, 255))
    peak = cv2.minMaxLoc(tophat, low_s)[1] if cv2.countNonZero(low_s) else 0.0
    thr = max(c.white_min_contrast, 0.4 * peak)
    spots = cv2.threshold(tophat, math.ceil(thr) - 1, 255, cv2.THRESH_BINARY)[1] & low_s
    if level > 0 and cv2.countNonZero(spots):
        brightest = cv2.minMaxLoc(value, spots)[1]
        spots &= cv2.threshold(value, math.ceil(level * brightest) - 1, 255, cv2.THRESH_BINARY)[1]
    return mask | spots


# ---------------------------------------------------------------------- blobs and scores
def find_blobs(mask: np.ndarray, offset: tuple[int, int], predicted: np.ndarray | None, radius: float,
               window: float, frame_size: tuple[int, int], hsv: np.ndarray | None = None,
               colors: CueColors | None = None, white: bool = False, max_blobs: int = 1,
               ring_floor: float = 0.0) -> list[Blob]:
    """The best-scoring blobs of a window's ``mask``, best first (see the module docstring).

    Parameters
    ----------
    mask:
        The window's colour mask (uint8).
    offset:
        ``(u0, v0)``, the window's top-left pixel in the frame.
    predicted:
        One predicted position (2,) or several (n, 2) in frame pixels (distance to the nearest), or
        None.
    radius:
        Expected radius in pixels (NaN: unknown).
    window:
        Window half-size, the scale of the distance score.
    frame_size:
        ``(width_px, height_px)`` of the frame.
    hsv, colors, white:
        Palm dots (``white`` with the window's ``hsv`` and the ``colors``): components split into
        the dots they hold (:func:`white_pieces`) and scored with their ring's darkness.
    max_blobs:
        How many blobs to return at most.
    ring_floor:
        Least ring factor of a white blob; a blob kept only by it is ``weak``.
    """
    white = white and hsv is not None
    found = mask_pieces(mask, offset, radius, frame_size, hsv if white else None, colors)
    return score_pieces(found.pieces, found.origin, predicted, radius, window, frame_size,
                        hsv if white else None, colors, max_blobs, ring_floor)


class WhiteSplit(NamedTuple):
    """What a white mask's split leaves for a larger mask of the same window (:func:`mask_pieces`):
    the mask, the top-left corner ``(bx, by)`` of its labelled box, the labels, the component areas
    and :func:`white_pieces` by label."""

    mask: np.ndarray
    corner: tuple[int, int]
    labels: np.ndarray
    areas: list
    by_label: dict[int, list[tuple]]


class MaskPieces(NamedTuple):
    """A mask's candidate pieces ``(uv_local, area, w, h, ring box)``, their origin in the frame and,
    for a white mask, its :class:`WhiteSplit` (else None)."""

    pieces: list[tuple]
    origin: tuple[float, float]
    split: WhiteSplit | None = None


def mask_pieces(mask: np.ndarray, offset: tuple[int, int], radius: float, frame_size: tuple[int, int],
                hsv: np.ndarray | None = None, colors: CueColors | None = None,
                sub: MaskPieces | None = None) -> MaskPieces:
    """The candidate pieces of a window's ``mask`` (:class:`MaskPieces`): its components, or with
    the window's ``hsv`` (palm dots) the dots they hold (:func:`white_pieces`). They do not depend
    on the prediction or the ring floor, so one mask's pieces serve every scoring of it
    (:func:`score_pieces`).

    ``sub``: the pieces of a white mask of the same window, radius and colours; they are the pieces
    of an equal mask (the contrast level added no pixel), and else the components the two masks
    share are not split again (:func:`unchanged_pieces`) when both are labelled in boxes with the
    same top-left corner (their centroids then have the same coordinates)."""
    if sub is not None and sub.split is not None and np.array_equal(mask, sub.split.mask):
        return sub
    # Label only the box around the mask's pixels (most of a window is empty).
    bx, by, bw, bh = cv2.boundingRect(mask)
    if bw == 0 or bh == 0:
        return MaskPieces([], (0.0, 0.0))
    box = mask[by:by + bh, bx:bx + bw]
    n, labels, stats, centroids = components(box, 8)
    if n <= 1:
        return MaskPieces([], (0.0, 0.0))
    origin = (float(offset[0] + bx), float(offset[1] + by))
    if hsv is None:
        st, ce = stats.tolist(), centroids.tolist()
        return MaskPieces([(ce[j], float(st[j][4]), st[j][2], st[j][3], None) for j in range(1, n)], origin)
    known = None
    if sub is not None and sub.split is not None and sub.split.corner == (bx, by):
        s = sub.split
        grown = (box != 0) & (s.mask[by:by + bh, bx:bx + bw] == 0)
        known = unchanged_pieces(labels, stats, grown, s.labels, s.areas, s.by_label)
    by_label = white_pieces(hsv[by:by + bh, bx:bx + bw], labels, stats, centroids, radius, colors,
                            frame_size, least_area(radius), known)
    # Ring boxes back in the window's coordinates (the ring may reach past the mask's box).
    pieces = [(c, a, w, h, (b[0] + bx, b[1] + by, b[2], b[3]))
              for found in by_label.values() for c, a, w, h, b in found]
    split = WhiteSplit(mask, (bx, by), labels, stats[:, cv2.CC_STAT_AREA].tolist(), by_label)
    return MaskPieces(pieces, origin, split)


def score_pieces(pieces: list[tuple], origin: tuple[float, float], predicted: np.ndarray | None,
                 radius: float, window: float, frame_size: tuple[int, int], hsv: np.ndarray | None,
                 colors: CueColors | None, max_blobs: int, ring_floor: float) -> list[Blob]:
    """The best ``max_blobs`` of :func:`mask_pieces`' ``pieces`` as blobs, best first (see
    :func:`find_blobs` for the parameters): :func:`best_blobs` of :func:`rate_pieces`."""
    if not pieces:
        return []
    rated = rate_pieces(pieces, origin, predicted, radius, window, frame_size, hsv, colors)
    return best_blobs(rated, max_blobs, ring_floor)


def rate_pieces(pieces: list[tuple], origin: tuple[float, float], predicted: np.ndarray | None,
                radius: float, window: float, frame_size: tuple[int, int], hsv: np.ndarray | None,
                colors: CueColors | None) -> list[tuple]:
    """The scores of ``pieces`` ``(uv_local, area, w, h, ring box)`` that do not depend on the ring
    floor: ``(score, u, v, area, factor)`` of those scoring at least :data:`MIN_SCORE` before their
    ring ``factor`` (with ``hsv``; else None), which only lowers a score (:func:`best_blobs`)."""
    # A handful of blobs per window: scored on plain floats (see the module docstring).
    ox, oy = origin
    sized = math.isfinite(radius) and radius > 0
    min_area = least_area(radius)
    preds = None
    if predicted is not None and all_finite(predicted):
        preds = np.asarray(predicted, float).reshape(-1, 2).tolist()
    win = max(window, 1.0)
    near_scale = max(2.0 * radius, 3.0) if sized else 0.0
    big = 0.02 * frame_size[0] * frame_size[1]
    rings: dict = {}  # the pieces of a split component share its ring box
    out = []
    for c, area, w, h, box in pieces:
        if area < min_area:
            continue
        u, v = float(c[0]) + ox, float(c[1]) + oy
        fill = area / (math.pi * (max(w, h) / 2.0) ** 2)
        s_fill = min(max(fill / 0.75, 0.0), 1.0) ** 2
        if sized:
            ratio = math.log(area / (math.pi * radius * radius))
            # Partly hidden blobs are smaller: penalise small ones less than big ones.
            z = ratio / 1.6 if ratio < 0 else ratio / 0.6
            s_area = math.exp(-0.5 * z * z)
        else:
            # No expected size: a cue is at least a few pixels across and not a big region.
            s_area = 0.0 if (area < 12 or area > big) else 1.0
        s_near = 0.0
        if preds is not None:
            dist = min(math.hypot(u - pu, v - pv) for pu, pv in preds)
            s_dist = math.exp(-0.5 * (dist / win) ** 2)
            if sized:
                s_near = math.exp(-0.5 * (dist / near_scale) ** 2)
        else:
            s_dist = 1.0
        score = s_fill * s_area * (0.5 + 0.5 * s_dist)
        if score < MIN_SCORE:
            continue
        factor = None
        if hsv is not None:
            # A dot on the hand's silhouette has background, not glove, around part of it: a
            # blob of the expected size right where the posture predicts a dot needs no ring.
            ring = rings.get(box)
            if ring is None:
                ring = rings[box] = ring_darkness(hsv, box, colors)
            factor = ring + (1.0 - ring) * s_near
        out.append((score, u, v, area, factor))
    return out


def best_blobs(rated: list[tuple], max_blobs: int, ring_floor: float) -> list[Blob]:
    """The best ``max_blobs`` of :func:`rate_pieces`' ``rated`` as blobs, best first, a white
    piece's score times ``max(factor, ring_floor)``. With a ``ring_floor`` a dot whose ring is not
    dark stays a (weak) candidate: the acquisition's search over triples tells it from white spots
    of the background."""
    out = []
    for score, u, v, area, factor in rated:
        weak = False
        if factor is not None:
            weak = factor < ring_floor
            score = score * max(factor, ring_floor)
        if score >= MIN_SCORE:
            out.append((score, u, v, area, weak))
    out.sort(key=lambda b: -b[0])
    return [Blob(np.array([u, v]), area, score, weak) for score, u, v, area, weak in out[:max_blobs]]


def least_area(radius: float) -> float:
    """The fewest pixels a blob of expected radius ``radius`` needs to score at all: 6 % of the disk
    ``pi r^2`` but at least 3; without an expected size (NaN) 12, under which :func:`score_pieces`'
    area score is 0."""
    if math.isfinite(radius) and radius > 0:
        return max(3.0, 0.06 * math.pi * radius * radius)
    return 12.0


def ring_darkness(hsv: np.ndarray, box: tuple[int, int, int, int], colors: CueColors) -> float:
    """1 when the ring around a blob's box ``(x, y, w, h)`` is as dark as the glove, 0 when as bright."""
    x, y, w, h = box
    pad = max(2, (max(w, h) + 1) // 2)
    x0, y0 = max(0, x - pad), max(0, y - pad)
    x1, y1 = min(hsv.shape[1], x + w + pad), min(hsv.shape[0], y + h + pad)
    v = hsv[y0:y1, x0:x1, 2]
    ring = np.concatenate([v[0], v[-1], v[:, 0], v[:, -1]])
    if ring.size == 0:
        return 0.0
    # Fraction of dark ring pixels (the mean of a boolean array); clipped on plain floats.
    dark = np.count_nonzero(ring <= 0.5 * (colors.white_seed_value + colors.glove_value))
    return min(max((dark / ring.size - 0.3) / 0.5, 0.0), 1.0)


# ---------------------------------------------------------------------- sub-pixel dot centres
def refine_white(hsv: np.ndarray, blob_uv_local: np.ndarray, radius: float, colors: CueColors,
                 others_local: list | None = None) -> np.ndarray | None:
    """Re-grow a palm dot at a local threshold; returns the centroid (local coords) or None.

    In a square around the seed, the threshold is ``floor + 0.25 (peak - floor)`` with ``floor``
    the glove's brightness on the square's border, so the whole silhouette of the shaded sphere
    is kept. Pixels nearer another dot (``others_local``, n (u, v) pairs) than this one are left out,
    so a touching neighbour is not grown into. The square grows while the dot touches its
    border; a dot still touching it at the largest size is merged with something bright, and
    None is returned (keep the seed blob).
    """
    cu, cv = int(round(float(blob_uv_local[0]))), int(round(float(blob_uv_local[1])))
    for factor in (1.6, 2.4, 3.5):
        half = int(np.ceil(factor * radius + 3))
        x0, y0 = max(0, cu - half), max(0, cv - half)
        x1, y1 = min(hsv.shape[1], cu + half + 1), min(hsv.shape[0], cv + half + 1)
        patch = hsv[y0:y1, x0:x1]
        val = patch[..., 2]
        ring = np.sort(np.concatenate([val[0], val[-1], val[:, 0], val[:, -1]]))
        # 30th percentile (linear interpolation, as numpy.percentile) without its overhead.
        pos = 0.3 * (ring.size - 1)
        k = int(pos)
        r0 = float(ring[k])
        floor = r0 + (pos - k) * (float(ring[min(k + 1, ring.size - 1)]) - r0)
        peak = float(val.max())
        if peak - floor < min(40.0, 0.3 * colors.dot_contrast):
            return None
        thr = floor + 0.25 * (peak - floor)
        # val >= thr and S <= S_max + 30, in one inRange (integer V: val >= ceil(thr)).
        mask = cv2.inRange(patch, (0, 0, math.ceil(thr)), (255, colors.white_max_saturation + 30, 255))
        if others_local is not None and len(others_local):
            mask = _nearer_than_others(mask, (x0, y0, x1, y1), blob_uv_local, others_local)
        n, labels, stats, centroids = components(mask, 8)
        if n <= 1:
            return None
        sy = min(max(cv - y0, 0), labels.shape[0] - 1)
        sx = min(max(cu - x0, 0), labels.shape[1] - 1)
        seed = labels[sy, sx]
        if seed == 0:
            seed = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
        x, y, w, h = stats[seed, :4]
        inner_x = (x > 0 or x0 == 0) and (x + w < mask.shape[1] or x1 == hsv.shape[1])
        inner_y = (y > 0 or y0 == 0) and (y + h < mask.shape[0] or y1 == hsv.shape[0])
        touches = x == 0 or y == 0 or x + w >= mask.shape[1] or y + h >= mask.shape[0]
        if not touches:
            return centroids[seed] + np.array([x0, y0], float)
        if not (inner_x and inner_y):
            continue
    return None


def _nearer_than_others(mask: np.ndarray, rect: tuple[int, int, int, int], blob_uv_local: np.ndarray,
                        others_local: list) -> np.ndarray:
    """``mask`` (of the square ``rect = (x0, y0, x1, y1)``) without the pixels nearer another dot than
    this one: for each other dot ``o``, the half-plane ``2 (o - c).g <= |o|^2 - |c|^2``."""
    x0, y0, x1, y1 = rect
    gx = np.arange(x0, x1, dtype=float)[None, :]
    gy = np.arange(y0, y1, dtype=float)[:, None]
    bu, bv = float(blob_uv_local[0]), float(blob_uv_local[1])
    keep = mask > 0
    for ox, oy in others_local:
        lim = ox * ox + oy * oy - bu * bu - bv * bv
        keep &= (2.0 * (ox - bu)) * gx + (2.0 * (oy - bv)) * gy <= lim
    return keep.astype(np.uint8)
