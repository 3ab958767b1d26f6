"""Glove cues: colour segmentation, blob scoring and windowed tracking of the 5 tips and 3 palm dots.

Colours come from the hand model. A pixel belongs to tip ``k`` when, in OpenCV's HSV (H in 0..180,
S and V in 0..255),

.. math::

    d_H(H, H_k) \\le \\tau_k, \\qquad S \\ge S_{min,k}, \\qquad V \\ge V_{min},

with the circular hue distance ``d_H`` and a tolerance ``tau_k`` of 45 % of the hue distance to the
nearest other tip colour (capped), so neighbouring colours never share a pixel. A pixel is a palm-dot
pixel when it is unsaturated and bright (``S <= S_max``, ``V >= V_seed``); the dot is then re-grown at
a lower, local threshold halfway between the surrounding glove and the dot's peak, so that the
shaded side of the sphere is included and the centroid is not pulled towards the light.

Every connected blob in a search window is scored (``score`` in 0..1, the product of)

* area against the expected area ``pi r^2`` (``r`` from the predicted depth, if known),
* fill ratio ``area / (pi (max(w, h) / 2)^2)`` (a disk fills ~1, streaks and clutter less),
* distance to the predicted position relative to the window,
* for palm dots, darkness of the ring around the blob (a dot sits on the dark glove; highlights on
  coloured tips and the bright background do not),

and the best blob above :data:`MIN_SCORE` is the cue, its centroid the sub-pixel position (pixel
centres at integer coordinates, as in :mod:`handposture.camera`) and its score the confidence.

Search is windowed: each cue is looked for in a square around its prediction whose half-size grows
when the cue is lost; only when the palm is lost is the whole frame searched. The three identical palm
dots are labelled by their previous positions when there are any, otherwise by the winding of the
image triangle (the dots sit on the back of the hand, so the camera sees the model triangle with one
orientation) and by the side-length ratios of the scalene triangle.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from .color_model import CueColors, cue_colors, tip_ranges
from .model import FINGER_NAMES, HandModel
from .tip_circle import unoccluded_circle

#: Blobs scoring below this are rejected.
MIN_SCORE = 0.15

#: Palm-dot seeding, tried in turn until enough dots are found: the scene's brightness threshold
#: alone (None), then with bright spots on their surround at these fractions of the brightest spot.
WHITE_CONTRAST_LEVELS: tuple[float | None, ...] = (None, 0.8)

#: A tip blob covering this fraction of its fitted disk keeps its centroid (see _tip_centre).
WHOLE_DISK_FRACTION = 1.01

#: Widening of a tip's hue tolerance for the mask whose outline is fitted with a circle.
OUTLINE_HUE_FACTOR = 1.6

#: Least ring factor of a white blob in the last round of a whole-frame search (see find_whites).
WEAK_RING_SCORE = 0.25

#: Cue order of a :class:`CueSet`: the three palm dots, then the five tips thumb..little.
CUE_ORDER: tuple[str, ...] = ("palm0", "palm1", "palm2") + FINGER_NAMES


# ---------------------------------------------------------------------- results
@dataclass(frozen=True)
class CueSet:
    """The cues of one frame.

    Attributes
    ----------
    uv_px:
        Shape (8, 2): palm dots 0..2 (in ``palm.markers`` order) then tips thumb..little; NaN where
        not seen.
    seen:
        Shape (8,), bool.
    confidence:
        Shape (8,), blob score in 0..1 (0 when not seen).
    radius_px:
        Shape (8,), equivalent radius ``sqrt(area / pi)`` of the blob (NaN when not seen).
    full_frame:
        Whether the whole frame was searched for this frame.
    palm_candidates_px, palm_candidate_radius_px, palm_candidate_weak:
        After a whole-frame search, every palm-dot blob found, (n, 2), (n,) and (n,) (weak: with
        background rather than glove around it), best first (the three in ``uv_px`` are the
        likeliest triple among them); None otherwise.
    """

    uv_px: np.ndarray
    seen: np.ndarray
    confidence: np.ndarray
    radius_px: np.ndarray
    full_frame: bool = False
    palm_candidates_px: np.ndarray | None = None
    palm_candidate_radius_px: np.ndarray | None = None
    palm_candidate_weak: np.ndarray | None = None

    @property
    def palm_uv_px(self) -> np.ndarray:
        return self.uv_px[:3]

    @property
    def tip_uv_px(self) -> np.ndarray:
        return self.uv_px[3:]

    @property
    def palm_seen(self) -> np.ndarray:
        return self.seen[:3]

    @property
    def tip_seen(self) -> np.ndarray:
        return self.seen[3:]

    @staticmethod
    def empty() -> CueSet:
        return CueSet(np.full((8, 2), np.nan), np.zeros(8, bool), np.zeros(8), np.full(8, np.nan))


@dataclass
class CuePrediction:
    """Where to look: predicted positions (8, 2) (NaN = unknown) and expected radii (8,) in pixels."""

    uv_px: np.ndarray
    radius_px: np.ndarray = field(default_factory=lambda: np.full(8, np.nan))


@dataclass(frozen=True)
class _Blob:
    uv: np.ndarray
    area: float
    score: float
    weak: bool = False  # kept only by a ring floor: background, not glove, around it


# ---------------------------------------------------------------------- detector
def _all_finite(a) -> bool:
    """``numpy.all(numpy.isfinite(a))`` for a few numbers, without the NumPy call overhead."""
    return all(map(math.isfinite, np.asarray(a, float).ravel().tolist()))


def _nanmean_if_finite(values: list[float]) -> float:
    """``numpy.nanmean(values)`` if any value is finite, else NaN (plain floats; NumPy sums a few
    numbers in order, so the result is the same to the bit)."""
    if not any(map(math.isfinite, values)):
        return math.nan
    total, n = 0.0, 0
    for v in values:
        if v == v:
            total += v
            n += 1
    return total / n


def _components(mask: np.ndarray, connectivity: int):
    """``cv2.connectedComponentsWithStats`` with 16-bit labels whenever they cannot overflow.

    Same components, stats and centroids; 16-bit labels take OpenCV's sequential path, 2-3 times
    faster on the tracker's small windows. The most components a ``h x w`` mask can hold is
    ``ceil(h/2) ceil(w/2)`` (8-connectivity) or ``ceil(h w / 2)`` (4-connectivity, a checkerboard).
    """
    h, w = mask.shape[:2]
    most = ((h + 1) // 2) * ((w + 1) // 2) if connectivity == 8 else (h * w + 1) // 2
    ltype = cv2.CV_16U if most + 1 <= 65535 else cv2.CV_32S
    return cv2.connectedComponentsWithStats(mask, connectivity=connectivity, ltype=ltype)


class CueDetector:
    """Finds the eight cues in BGR frames, searching small windows near predictions.

    Parameters
    ----------
    model:
        The hand model (colours and marker geometry).
    image_size:
        ``(width_px, height_px)``.
    window_px:
        Minimal half-size of a search window.
    max_window_px:
        Half-size beyond which a lost cue is searched in the whole frame instead.
    """

    def __init__(self, model: HandModel, image_size: tuple[int, int], window_px: int = 14,
                 max_window_px: int = 120, colors: CueColors | None = None):
        self.model = model
        self.colors = colors or cue_colors(model)
        self.width, self.height = int(image_size[0]), int(image_size[1])
        self.window_px = int(window_px)
        self.max_window_px = int(max_window_px)
        m = model.markers_hand_m
        self._model_sides = np.array([np.linalg.norm(m[1] - m[2]), np.linalg.norm(m[2] - m[0]),
                                      np.linalg.norm(m[0] - m[1])])
        # Sign of the triangle's winding seen from the back of the hand (-Y side): the camera looks
        # along +Y there, so the image winding (y down) is that of the model triangle in (X, Z)
        # viewed from -Y.
        a, b = m[1] - m[0], m[2] - m[0]
        self._model_winding = np.sign(np.cross(a, b)[1])

    @property
    def _loose_ranges(self) -> tuple:
        """:meth:`_tip_mask`'s loose ranges, computed once per colour model."""
        c = self.colors
        if getattr(self, "_loose_for", None) is not c:
            self._loose_cache = tip_ranges(c.tip_hue, OUTLINE_HUE_FACTOR * c.tip_tolerance,
                                           c.tip_min_saturation, c.min_value)
            self._loose_for = c
        return self._loose_cache

    # -------------------------------------------------------------- segmentation
    def _window(self, uv: np.ndarray, half: float) -> tuple[int, int, int, int]:
        u, v = float(uv[0]), float(uv[1])
        u0 = max(0, math.floor(u - half))
        v0 = max(0, math.floor(v - half))
        u1 = min(self.width, math.ceil(u + half) + 1)
        v1 = min(self.height, math.ceil(v + half) + 1)
        return u0, v0, u1, v1

    def _tip_mask(self, hsv: np.ndarray, k: int, loose: bool = False) -> np.ndarray:
        """Pixels of tip ``k``'s colour; ``loose``: with the hue tolerance widened by
        :data:`OUTLINE_HUE_FACTOR` (the shaded limb of the sphere drifts in hue), for its outline."""
        parts = self._loose_ranges[k] if loose else self.colors.tip_ranges[k]
        mask = cv2.inRange(hsv, parts[0][0], parts[0][1])
        if len(parts) > 1:
            mask |= cv2.inRange(hsv, parts[1][0], parts[1][1])
        return mask

    def _white_mask(self, hsv: np.ndarray, radius: float, level: float | None) -> np.ndarray:
        """Palm-dot seed pixels of a window: unsaturated and bright for this scene or, with a
        ``level``, also bright spots on their surround (white top-hat, see
        :mod:`handposture.color_model`) at least ``level`` times as bright as the brightest of them.

        The top-hat's square is wider than a dot (``2.5 r``, or 4 % of the image width when the
        dot's size is not known), so the opening keeps the glove's and the background's level and
        removes the dots. The contrast a seed needs is the scene's ``C_min``, or 40 % of the
        strongest unsaturated spot of the window, whichever is larger (noise alone never seeds).
        A bright gap of background between dark fingers is such a spot too; ``level`` (tried from
        high to low by :meth:`find_whites`) keeps it apart from the dots, which are brighter.
        """
        c = self.colors
        mask = cv2.inRange(hsv, (0, 0, c.white_seed_value), (180, c.white_max_saturation, 255))
        if level is None:
            return mask
        side = 2.5 * radius if math.isfinite(radius) and radius > 0 else 0.04 * self.width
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

    def _blobs(self, mask: np.ndarray, offset: tuple[int, int], predicted: np.ndarray | None,
               radius: float, window: float, hsv: np.ndarray | None = None,
               white: bool = False, max_blobs: int = 1, ring_floor: float = 0.0) -> list[_Blob]:
        # Label only the box around the mask's pixels (most of a window is empty).
        bx, by, bw, bh = cv2.boundingRect(mask)
        if bw == 0 or bh == 0:
            return []
        n, labels, stats, centroids = _components(mask[by:by + bh, bx:bx + bw], 8)
        if n <= 1:
            return []
        ox, oy = float(offset[0] + bx), float(offset[1] + by)
        if white and hsv is not None:
            pieces = self._white_pieces(hsv[by:by + bh, bx:bx + bw], labels, stats, centroids, radius)
            # Ring boxes back in the window's coordinates (the ring may reach past the mask's box).
            pieces = [(c, a, w, h, (b[0] + bx, b[1] + by, b[2], b[3])) for c, a, w, h, b in pieces]
        else:
            st, ce = stats.tolist(), centroids.tolist()
            pieces = [(ce[j], float(st[j][4]), st[j][2], st[j][3], None) for j in range(1, n)]
        if not pieces:
            return []
        # A handful of blobs per window: scored on plain floats (see the module docstring).
        sized = math.isfinite(radius) and radius > 0
        min_area = max(3.0, 0.06 * math.pi * radius * radius) if sized else 3.0
        preds = None
        if predicted is not None and _all_finite(predicted):
            preds = np.asarray(predicted, float).reshape(-1, 2).tolist()
        win = max(window, 1.0)
        near_scale = max(2.0 * radius, 3.0) if sized else 0.0
        big = 0.02 * self.width * self.height
        out = []
        for c, area, w, h, box in pieces:
            weak = False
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
            if white and hsv is not None and score >= MIN_SCORE:
                # A dot on the hand's silhouette has background, not glove, around part of it: a
                # blob of the expected size right where the posture predicts a dot needs no ring.
                # With a ``ring_floor`` such a dot stays a (weak) candidate: the acquisition's
                # search over triples tells it from white spots of the background.
                ring = self._ring_darkness(hsv, box)
                factor = ring + (1.0 - ring) * s_near
                weak = factor < ring_floor
                score = score * max(factor, ring_floor)
            if score >= MIN_SCORE:
                out.append((score, u, v, area, weak))
        out.sort(key=lambda b: -b[0])
        return [_Blob(np.array([u, v]), area, score, weak) for score, u, v, area, weak in out[:max_blobs]]

    def _white_pieces(self, hsv: np.ndarray, labels: np.ndarray, stats: np.ndarray,
                      centroids: np.ndarray, radius: float) -> list[tuple]:
        """White components, each split into the dots it holds: ``(uv_local, area, w, h, box)``.

        Seen obliquely, two palm dots can touch in the image and make one component. Such a
        component has more than one brightness maximum (each dot is a shaded sphere, brightest
        near its centre): thresholds rising from the seed level to ``peak`` are tried until the
        component breaks into several cores of comparable size, far enough apart to be distinct
        dots (at least 0.6 of the distance ``2 sqrt(A / (n pi))`` of ``n`` touching disks of total
        area ``A``); the component's pixels are then shared among the cores by nearest core
        (Voronoi), so each dot gets its own centroid. ``box`` is the whole component's box (the
        dark ring a dot sits in surrounds the touching pair, not each dot).
        """
        out = []
        for j in range(1, stats.shape[0]):
            x, y, w, h, area = (int(v) for v in stats[j, :5])
            box = (x, y, w, h)
            if area < 3:
                continue
            expected = np.pi * radius * radius if np.isfinite(radius) and radius > 0 else None
            if area < 16 or (expected is not None and area < 1.5 * expected):
                out.append((centroids[j], float(area), w, h, box))
                continue
            comp = labels[y:y + h, x:x + w] == j
            val = hsv[y:y + h, x:x + w, 2]
            vals = np.where(comp, val, 0)
            peak = float(vals.max())
            # Seeds found by contrast may be darker than the scene's seed level.
            seed_v = min(self.colors.white_seed_value, float(val[comp].min()))
            big = expected * 4.0 if expected is not None else 0.02 * self.width * self.height
            if area > big:
                # A bright background the dot touches: keep only the dot-sized cores brighter
                # than it (centroids of the brightest part; coarser than a whole dot's).
                out.extend(self._bright_cores(vals, x, y, seed_v, peak, expected))
                continue
            cores = None
            for frac in (0.25, 0.45, 0.6, 0.7, 0.8, 0.87):
                thr = seed_v + frac * (peak - seed_v)
                m = (vals > thr).astype(np.uint8)
                nc, _, cs, cc = _components(m, 4)
                if nc <= 2:
                    continue
                a = cs[1:, cv2.CC_STAT_AREA]
                big = np.nonzero((a >= 3) & (a >= 0.2 * a.max()))[0]
                if big.size < 2:
                    continue
                c = cc[1 + big]
                d = np.linalg.norm(c[:, None] - c[None], axis=-1)
                sep = 2.0 * np.sqrt(area / (np.pi * big.size))
                if np.min(d[np.triu_indices(big.size, 1)]) >= 0.6 * sep:
                    cores = c
                    break
            if cores is None:
                # One dot merged with a bright background it touches (on the hand's silhouette):
                # its brighter core, if there is one of a dot's size; else the whole component.
                found = self._bright_cores(vals, x, y, seed_v, peak, expected) if expected else []
                out.extend(found or [(centroids[j], float(area), w, h, box)])
                continue
            ys, xs = np.nonzero(comp)
            d2 = (xs[:, None] - cores[None, :, 0]) ** 2 + (ys[:, None] - cores[None, :, 1]) ** 2
            own = np.argmin(d2, axis=1)
            for k in range(len(cores)):
                sel = own == k
                if not np.any(sel):
                    continue
                px, py = xs[sel], ys[sel]
                out.append((np.array([x + px.mean(), y + py.mean()]), float(sel.sum()),
                            int(px.max() - px.min() + 1), int(py.max() - py.min() + 1), box))
        return out

    def _bright_cores(self, vals: np.ndarray, x: int, y: int, seed_v: float, peak: float,
                      expected: float | None) -> list[tuple]:
        """Dot-sized cores of a large bright region, at the lowest level that isolates some."""
        largest = 2.5 * expected if expected is not None else 400.0
        for frac in (0.45, 0.6, 0.7, 0.8, 0.87):
            m = (vals > seed_v + frac * (peak - seed_v)).astype(np.uint8)
            nc, _, cs, cc = _components(m, 4)
            found = []
            for k in range(1, nc):
                cx, cy, cw, ch, ca = (int(v) for v in cs[k, :5])
                if ca >= 4 and ca <= largest and ca >= 0.5 * np.pi * (max(cw, ch) / 2.0) ** 2:
                    found.append((cc[k] + [x, y], float(ca), cw, ch, (x + cx, y + cy, cw, ch)))
            if found:
                return found
        return []

    def _ring_darkness(self, hsv: np.ndarray, box: tuple[int, int, int, int]) -> float:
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
        dark = np.count_nonzero(ring <= 0.5 * (self.colors.white_seed_value + self.colors.glove_value))
        return min(max((dark / ring.size - 0.3) / 0.5, 0.0), 1.0)

    def _refine_white(self, hsv: np.ndarray, blob_uv_local: np.ndarray, radius: float,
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
            if peak - floor < min(40.0, 0.3 * self.colors.dot_contrast):
                return None
            thr = floor + 0.25 * (peak - floor)
            # val >= thr and S <= S_max + 30, in one inRange (integer V: val >= ceil(thr)).
            mask = cv2.inRange(patch, (0, 0, math.ceil(thr)),
                               (255, self.colors.white_max_saturation + 30, 255))
            if others_local is not None and len(others_local):
                # Nearer this dot than dot o: a half-plane, 2 (o - c).g <= |o|^2 - |c|^2.
                gx = np.arange(x0, x1, dtype=float)[None, :]
                gy = np.arange(y0, y1, dtype=float)[:, None]
                bu, bv = float(blob_uv_local[0]), float(blob_uv_local[1])
                keep = mask > 0
                for ox, oy in others_local:
                    lim = ox * ox + oy * oy - bu * bu - bv * bv
                    keep &= (2.0 * (ox - bu)) * gx + (2.0 * (oy - bv)) * gy <= lim
                mask = keep.astype(np.uint8)
            n, labels, stats, centroids = _components(mask, 8)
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

    # -------------------------------------------------------------- searching
    def window_hsv(self, image_bgr: np.ndarray, rect: tuple[int, int, int, int],
                   shared: tuple | None = None) -> np.ndarray:
        """HSV of the window ``rect = (u0, v0, u1, v1)``: a view of ``shared`` when it holds it.

        ``shared`` is ``(hsv, (u0, v0, u1, v1))``, the HSV of a region converted once per frame for
        several windows (:meth:`CueTracker.update`), so no pixel is converted twice.
        """
        u0, v0, u1, v1 = rect
        if shared is not None:
            hsv, (su0, sv0, su1, sv1) = shared
            if su0 <= u0 and sv0 <= v0 and u1 <= su1 and v1 <= sv1:
                return hsv[v0 - sv0:v1 - sv0, u0 - su0:u1 - su0]
        return cv2.cvtColor(image_bgr[v0:v1, u0:u1], cv2.COLOR_BGR2HSV)

    def tip_rect(self, predicted: np.ndarray | None, half: float | None) -> tuple[int, int, int, int]:
        """Search window of a tip: around ``predicted``, or the whole frame."""
        if half is None or predicted is None or not _all_finite(predicted):
            return 0, 0, self.width, self.height
        return self._window(predicted, half)

    def find_tip(self, image_bgr: np.ndarray, k: int, predicted: np.ndarray | None, radius: float,
                 half: float | None, shared: tuple | None = None) -> _Blob | None:
        """Best blob of tip ``k`` in a window of half-size ``half`` around ``predicted``.

        ``half`` or ``predicted`` None: the whole frame. ``shared``: see :meth:`window_hsv`.
        """
        if half is None or predicted is None or not _all_finite(predicted):
            u0, v0, u1, v1 = 0, 0, self.width, self.height
            predicted, half = None, float(max(self.width, self.height))
        else:
            u0, v0, u1, v1 = self._window(predicted, half)
            if u1 - u0 < 3 or v1 - v0 < 3:
                return None
        hsv = self.window_hsv(image_bgr, (u0, v0, u1, v1), shared)
        blobs = self._blobs(self._tip_mask(hsv, k), (u0, v0), predicted, radius, half)
        if not blobs:
            return None
        return self._tip_centre(hsv, self._tip_mask(hsv, k, loose=True), blobs[0], (u0, v0))

    def _tip_centre(self, hsv: np.ndarray, mask: np.ndarray, blob: _Blob,
                    origin: tuple[int, int]) -> _Blob:
        """The blob with its centre moved to the disk fitted to its unoccluded outline
        (:func:`handposture.tip_circle.unoccluded_circle`) in the loose colour ``mask``, when the
        outline allows a fit and the blob covers less than :data:`WHOLE_DISK_FRACTION` of that disk
        (a partly hidden tip, whose centroid is pulled away from the centre)."""
        r = math.sqrt(blob.area / math.pi)
        half = int(math.ceil(2.2 * r)) + 3
        lu, lv = float(blob.uv[0]) - origin[0], float(blob.uv[1]) - origin[1]
        x0, y0 = max(0, int(lu) - half), max(0, int(lv) - half)
        x1, y1 = min(mask.shape[1], int(lu) + half + 1), min(mask.shape[0], int(lv) + half + 1)
        patch = hsv[y0:y1, x0:x1]
        fit = unoccluded_circle(np.ascontiguousarray(mask[y0:y1, x0:x1]), np.ascontiguousarray(patch[..., 2]),
                                self.colors.dark_value, np.array([lu - x0, lv - y0]), r,
                                saturation=np.ascontiguousarray(patch[..., 1]))
        if fit is None or blob.area >= WHOLE_DISK_FRACTION * math.pi * fit[1] ** 2:
            return blob  # no arc to fit, or the disk is nearly whole: its centroid is the better centre
        centre, _ = fit
        return _Blob(centre + [x0 + origin[0], y0 + origin[1]], blob.area, blob.score, blob.weak)

    def find_whites(self, image_bgr: np.ndarray, predicted: np.ndarray | None, radius: float,
                    half: float | None, max_blobs: int = 3, hsv: np.ndarray | None = None,
                    origin: tuple[int, int] = (0, 0), shared: tuple | None = None,
                    weak: bool | None = None) -> list[_Blob]:
        """Palm-dot blobs near ``predicted`` (or in the whole frame), refined to sub-pixel centres.

        ``weak``: whether a last round keeps blobs with background around them (default: in a
        whole-frame search only).

        ``predicted`` is one position (2,) or several (n, 2); the window then spans them all, grown
        by ``half``, and a blob's distance score is to the nearest of them.
        """
        if hsv is None:
            if half is None or predicted is None or not _all_finite(predicted):
                u0, v0, u1, v1 = 0, 0, self.width, self.height
                predicted, half = None, float(max(self.width, self.height))
            else:
                pr = np.asarray(predicted, float).reshape(-1, 2)
                a, b = self._window(pr.min(axis=0), half), self._window(pr.max(axis=0), half)
                u0, v0, u1, v1 = a[0], a[1], b[2], b[3]
                if u1 - u0 < 3 or v1 - v0 < 3:
                    return []
            hsv = self.window_hsv(image_bgr, (u0, v0, u1, v1), shared)
            origin = (u0, v0)
        # The scene's brightness threshold first; where it finds fewer dots than are looked for (a
        # darker scene than the colour model knows, a dot dimmed by compression), bright spots on
        # their surround as well.
        wanted = 3 if predicted is None else len(np.asarray(predicted, float).reshape(-1, 2))
        win = half if half is not None else float(self.width)
        # Last, in a whole-frame search, dots with background around them (on the hand's silhouette)
        # as weak candidates.
        weak = predicted is None if weak is None else weak
        floors = (0.0, WEAK_RING_SCORE) if weak else (0.0,)
        masks: dict = {}  # a level's mask serves every floor
        for floor, level in itertools.product(floors, WHITE_CONTRAST_LEVELS):
            if level not in masks:
                masks[level] = self._white_mask(hsv, radius, level)
            blobs = self._blobs(masks[level], origin, predicted, radius, win,
                                hsv=hsv, white=True, max_blobs=max(max_blobs, 8), ring_floor=floor)
            if len(blobs) >= wanted:
                break
        org = np.array(origin, float)
        ox, oy = float(org[0]), float(org[1])
        centres = [(float(b.uv[0]) - ox, float(b.uv[1]) - oy) for b in blobs]
        out = []
        for i, b in enumerate(blobs[:max_blobs]):
            r = radius if math.isfinite(radius) and radius > 0 else math.sqrt(b.area / math.pi)
            local = b.uv - org
            lx, ly = centres[i]
            lim = (8.0 * r) ** 2
            near = [c for j, c in enumerate(centres) if j != i and (c[0] - lx) ** 2 + (c[1] - ly) ** 2 < lim]
            refined = self._refine_white(hsv, local, max(r, math.sqrt(b.area / math.pi)), near)
            uv = b.uv if refined is None else refined + org
            out.append(_Blob(uv, b.area, b.score, b.weak))
        return out

    # -------------------------------------------------------------- palm labelling
    def label_palm(self, uv_px: np.ndarray, previous: np.ndarray | None = None) -> np.ndarray:
        """Order three image dots (3, 2) as the model's markers 0, 1, 2.

        With ``previous`` positions (3, 2, finite), the permutation nearest them. Otherwise among the
        three permutations whose image winding matches the back-of-hand view, the one whose side
        lengths are proportional to the model's (least squares on log ratios).
        """
        uv = np.asarray(uv_px, float)
        perms = list(itertools.permutations(range(3)))
        if previous is not None and np.all(np.isfinite(previous)):
            cost = [np.sum(np.linalg.norm(uv[list(p)] - previous, axis=1) ** 2) for p in perms]
            return uv[list(perms[int(np.argmin(cost))])]
        best, best_cost = perms[0], np.inf
        for p in perms:
            q = uv[list(p)]
            a, b = q[1] - q[0], q[2] - q[0]
            winding = np.sign(a[0] * b[1] - a[1] * b[0])
            sides = np.array([np.linalg.norm(q[1] - q[2]), np.linalg.norm(q[2] - q[0]),
                              np.linalg.norm(q[0] - q[1])])
            if np.any(sides <= 0):
                continue
            lr = np.log(sides / self._model_sides)
            cost = float(np.sum((lr - lr.mean()) ** 2)) + (0.0 if winding == self._winding_image else 10.0)
            if cost < best_cost:
                best, best_cost = p, cost
        return uv[list(best)]

    @property
    def _winding_image(self) -> float:
        # Seen from the -Y side with image axes (u right, v down), the model's (X, Z) winding sign
        # turns into the opposite sign of the cross product in the image (a mirror is involved
        # when looking at the XZ-plane from -Y, then v down flips again): net, same as cross_y.
        return float(self._model_winding)


class CueTracker:
    """Windowed tracking of the eight cues from frame to frame.

    Each cue is searched near its prediction (given by the caller, for instance from the posture, or
    else extrapolated at constant velocity from the last two positions) in a window whose half-size
    doubles every frame the cue stays lost, up to ``max_window_px``. The palm dots, when all lost, are
    searched in the whole frame; a tip lost beyond the largest window is left unseen until the
    posture predicts it somewhere (no full-frame search per lost tip, so a hidden tip costs little).
    """

    def __init__(self, model: HandModel, image_size: tuple[int, int], colors: CueColors | None = None,
                 window_px: int = 14, max_window_px: int = 120):
        self.detector = CueDetector(model, image_size, window_px, max_window_px, colors)
        # How far a fingertip can be from the palm dots' centroid, in units of the dots' largest
        # spacing (an upper bound: knuckle distance plus the straight finger).
        m = np.asarray(model.markers_hand_m, float)
        centre = m.mean(axis=0)
        spacing = max(float(np.linalg.norm(m[a] - m[b])) for a, b in ((0, 1), (1, 2), (0, 2)))
        reach = max(float(np.hypot(f.lengths_m[0] - centre[0], centre[2])) + float(np.sum(f.lengths_m[1:]))
                    for f in model.fingers) + model.tip_radius_m
        self._reach_ratio = reach / spacing
        self.reset()

    def reset(self) -> None:
        self.last = np.full((8, 2), np.nan)
        self.velocity = np.zeros((8, 2))
        self.radius = np.full(8, np.nan)
        self.lost = np.full(8, 1000, dtype=int)

    def _half(self, i: int) -> float:
        d = self.detector
        r = float(self.radius[i])
        base = max(d.window_px, 2.0 * (r if math.isfinite(r) else 8.0))
        return float(min(base * (2.0 ** min(int(self.lost[i]), 8)), d.max_window_px))

    def update(self, image_bgr: np.ndarray, prediction: CuePrediction | None = None) -> CueSet:
        """Detect the cues of a new frame and update the tracking state."""
        d = self.detector
        pred = self.last + self.velocity
        radius = self.radius.copy()
        if prediction is not None:
            p = np.asarray(prediction.uv_px, float)
            good = np.all(np.isfinite(p), axis=1)
            pred = np.where(good[:, None], p, pred)
            r = np.asarray(prediction.radius_px, float)
            radius = np.where(np.isfinite(r), r, radius)
        uv = np.full((8, 2), np.nan)
        conf = np.zeros(8)
        rad = np.full(8, np.nan)
        full_frame = False
        candidates = None
        shared = None  # HSV of a region converted once for several windows
        # ---------------- palm dots
        palm_pred = pred[:3]
        have_pred = np.all(np.isfinite(palm_pred), axis=1)
        r_palm = _nanmean_if_finite(radius[:3].tolist())
        if np.any(have_pred) and np.all(self.lost[:3] < 8):
            # One window around all predicted dots, blobs assigned to the predictions jointly.
            half = max(self._half(i) for i in range(3) if have_pred[i])
            blobs = d.find_whites(image_bgr, palm_pred[have_pred], r_palm, half, max_blobs=5)
            for i, b in self._assign(palm_pred, have_pred, blobs, half):
                uv[i], conf[i], rad[i] = b.uv, b.score, np.sqrt(b.area / np.pi)
            got = np.isfinite(uv[:3, 0])
            if got.sum() == 2 and have_pred.all():
                # Two dots found: the image similarity taking their predictions onto them
                # re-predicts the third (fast turns move the dots farther than the window).
                (i, j), k = np.nonzero(got)[0], int(np.nonzero(~got)[0][0])
                zi, zj = complex(*palm_pred[i]), complex(*palm_pred[j])
                wi, wj = complex(*uv[i]), complex(*uv[j])
                if abs(zj - zi) > 1e-6:
                    zk = wi + (wj - wi) / (zj - zi) * (complex(*palm_pred[k]) - zi)
                    guess = np.array([zk.real, zk.imag])
                    # Pinned down by the two found dots: a dot with background around it will do.
                    again = [b for b in d.find_whites(image_bgr, guess, radius[k], half, max_blobs=3,
                                                      weak=True)
                             if min(np.linalg.norm(b.uv - uv[i]), np.linalg.norm(b.uv - uv[j])) > 1.0]
                    if again:
                        b = min(again, key=lambda b: np.linalg.norm(b.uv - guess))
                        if np.linalg.norm(b.uv - guess) < half:
                            uv[k], conf[k], rad[k] = b.uv, b.score, np.sqrt(b.area / np.pi)
        if np.sum(np.isfinite(uv[:3, 0])) < 3 and not np.all(np.isfinite(uv[:3, 0])):
            n_found = int(np.sum(np.isfinite(uv[:3, 0])))
            if n_found < 2 or not np.all(self.lost[:3] < 8):
                # Palm lost: search the whole frame, label by geometry (and previous positions).
                full_frame = True
                shared = (cv2.cvtColor(image_bgr, cv2.COLOR_BGR2HSV), (0, 0, d.width, d.height))
                # The dots' size is not known either (a stale size would select specks of its size).
                blobs = d.find_whites(image_bgr, None, math.nan, None, max_blobs=6, shared=shared)
                uv[:3], conf[:3], rad[:3] = np.nan, 0.0, np.nan
                if len(blobs) >= 3:
                    candidates = (np.array([b.uv for b in blobs]),
                                  np.sqrt(np.array([b.area for b in blobs]) / np.pi),
                                  np.array([b.weak for b in blobs]))
                    triple = self._best_triple(blobs)
                    pts = np.array([b.uv for b in triple])
                    prev = self.last[:3] if np.all(self.lost[:3] < 3) else None
                    labelled = d.label_palm(pts, prev)
                    for i in range(3):
                        j = int(np.argmin(np.linalg.norm(pts - labelled[i], axis=1)))
                        uv[i], conf[i] = labelled[i], triple[j].score
                        rad[i] = np.sqrt(triple[j].area / np.pi)
        # ---------------- tips
        searches = {}
        hand = self._hand_window(uv[:3]) if full_frame else (None, None)
        for k in range(5):
            i = 3 + k
            if _all_finite(pred[i]):
                searches[k] = (pred[i], self._half(i))
            elif full_frame or self.lost[i] >= 1000:
                searches[k] = hand
        if shared is None and len(searches) > 1:
            # One conversion for all tip windows when their union is no bigger than their sum.
            rects = [d.tip_rect(p, h) for p, h in searches.values()]
            union = (min(r[0] for r in rects), min(r[1] for r in rects),
                     max(r[2] for r in rects), max(r[3] for r in rects))
            w, h = union[2] - union[0], union[3] - union[1]
            area = w * h
            if w > 0 and h > 0 and area <= sum((r[2] - r[0]) * (r[3] - r[1]) for r in rects):
                u0, v0, u1, v1 = union
                shared = (cv2.cvtColor(image_bgr[v0:v1, u0:u1], cv2.COLOR_BGR2HSV), union)
        for k in range(5):
            i = 3 + k
            blob = None
            if k in searches:
                p, h = searches[k]
                blob = d.find_tip(image_bgr, k, p, radius[i], h, shared=shared)
            if blob is not None:
                uv[i], conf[i], rad[i] = blob.uv, blob.score, np.sqrt(blob.area / np.pi)
        # ---------------- state
        seen = np.all(np.isfinite(uv), axis=1)
        new_vel = np.where((seen & (self.lost == 0))[:, None], uv - self.last, 0.0)
        self.velocity = np.where(seen[:, None], new_vel, self.velocity * 0.5)
        self.last = np.where(seen[:, None], uv, self.last)
        self.radius = np.where(seen, rad, self.radius)
        self.lost = np.where(seen, 0, np.minimum(self.lost + 1, 1000))
        return CueSet(uv, seen, np.where(seen, conf, 0.0), rad, full_frame,
                      *(candidates if candidates is not None else (None, None, None)))

    def _hand_window(self, palm_uv_px: np.ndarray) -> tuple[np.ndarray | None, float | None]:
        """``(centre, half-size)`` of the square that holds every fingertip the palm dots allow: the
        dots' centroid, and 1.5 times the hand's reach in units of the dots' largest image spacing
        (the least foreshortened); ``(None, None)`` (the whole frame) without three dots."""
        if not _all_finite(palm_uv_px):
            return None, None
        p = np.asarray(palm_uv_px, float)
        spacing = max(float(np.hypot(*(p[a] - p[b]))) for a, b in ((0, 1), (1, 2), (0, 2)))
        return p.mean(axis=0), 1.5 * self._reach_ratio * spacing

    @staticmethod
    def _assign(predicted: np.ndarray, have: np.ndarray, blobs: list[_Blob], gate: float
                ) -> list[tuple[int, _Blob]]:
        """Distinct blobs for the predicted dots, minimising ``sum (d / gate)^2 - score``.

        A dot may stay unassigned at cost 1 (as if one gate away with no score); a blob farther
        than ``gate`` from a prediction is not assigned to it.
        """
        dots = [i for i in range(len(predicted)) if have[i]]
        g2 = gate * gate
        # cost[a][j]: dot dots[a] takes blob j (inf beyond the gate); unassigned costs 1.
        cost = []
        for i in dots:
            pu, pv = float(predicted[i][0]), float(predicted[i][1])
            row = []
            for b in blobs:
                dd = ((b.uv[0] - pu) ** 2 + (b.uv[1] - pv) ** 2) / g2
                row.append(math.inf if dd > 1.0 else dd - b.score)
            cost.append(row)
        best, best_cost = [None] * len(dots), float(len(dots))

        def search(a: int, used: frozenset, chosen: list, total: float) -> None:
            nonlocal best, best_cost
            if a == len(dots):
                if total < best_cost:
                    best, best_cost = chosen[:], total
                return
            for j, c in enumerate(cost[a]):
                if j not in used and math.isfinite(c):
                    chosen.append(j)
                    search(a + 1, used | {j}, chosen, total + c)
                    chosen.pop()
            chosen.append(None)
            search(a + 1, used, chosen, total + 1.0)
            chosen.pop()

        search(0, frozenset(), [], 0.0)
        return [(i, blobs[j]) for i, j in zip(dots, best, strict=True) if j is not None]

    @staticmethod
    def _best_triple(blobs: list[_Blob]) -> list[_Blob]:
        """Three blobs of similar size, close together, with the best scores."""
        best, best_cost = blobs[:3], np.inf
        for tri in itertools.combinations(blobs, 3):
            areas = np.array([b.area for b in tri])
            pts = np.array([b.uv for b in tri])
            r = np.sqrt(areas.mean() / np.pi)
            span = max(np.linalg.norm(pts[a] - pts[b]) for a, b in ((0, 1), (1, 2), (0, 2)))
            size_spread = np.std(np.log(areas))
            cost = -sum(b.score for b in tri) + 2.0 * size_spread + (0.0 if span < 25 * r else 5.0)
            if cost < best_cost:
                best, best_cost = list(tri), cost
        return best
