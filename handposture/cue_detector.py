"""The cue detector: the eight cues of a frame found in search windows, and the palm dots labelled.

Search is windowed: each cue is looked for in a square around its prediction (the caller,
:class:`~handposture.cue_tracker.CueTracker`, grows the square when the cue is lost and searches the
whole frame when the palm is lost). A window's pixels are converted to HSV once, masked by the cue's
colour and its blobs scored (:mod:`handposture.blobs`). A tip's centre is the disk fitted to its
unoccluded outline when part of it is hidden (:func:`handposture.tip_circle.unoccluded_circle`); a
palm dot's is its re-grown centroid (:func:`handposture.blobs.refine_white`).

The three identical palm dots are labelled by their previous positions when there are any, otherwise
by the winding of the image triangle (the dots sit on the back of the hand, so the camera sees the
model triangle with one orientation) and by the side-length ratios of the scalene triangle.
"""

from __future__ import annotations

import itertools
import math

import cv2
import numpy as np

from .blobs import (
    Blob,
    all_finite,
    best_blobs,
    find_blobs,
    mask_pieces,
    range_mask,
    rate_pieces,
    refine_white,
    white_mask,
    white_seeds,
)
from .color_model import CueColors, cue_colors, tip_ranges
from .model import HandModel
from .tip_circle import blob_outline, unoccluded_circle
from .tip_ransac import known_radius_centre

#: Palm-dot seeding, tried in turn until enough dots are found: the scene's brightness threshold
#: alone (None), then with bright spots on their surround at these fractions of the brightest spot.
WHITE_CONTRAST_LEVELS: tuple[float | None, ...] = (None, 0.8)

#: A tip blob covering this fraction of its fitted disk keeps its centroid (see _tip_centre).
WHOLE_DISK_FRACTION = 1.01

#: A tip blob covering this fraction of the disk fitted to its unoccluded outline is seen whole enough
#: for the disk's radius to be its apparent size (``Blob.edge_radius_px``, :mod:`handposture.tip_size`).
#: Measured against a test of roundness over the whole outline (circle residual <= 0.35 px, arc
#: >= 330 deg), which does not need the free arcs: grasp trials 0-199, 3 points, 132 against 129
#: successes, 129 without the size term.
SIZE_DISK_FRACTION = 0.9

#: ... and at most this fraction: a blob much larger than the disk its free arc fits has an arc that is
#: not its silhouette (a grasp demonstration's index: a 5.5 px disk in a 6.9 px blob, 35 mm off).
SIZE_DISK_MAX_FRACTION = 1.15

#: A tip blob under this fraction of its predicted disk's area, with no free arc to fit, is centred by
#: the disk of the predicted radius its outline fits (:func:`handposture.tip_ransac.known_radius_centre`).
#: On 30 grasp demonstrations (16 % of the seen tips partly hidden) the cue error of tips with 50-70 %
#: of their disk visible went from 3.3 to 1.2 px median, under 50 % from 4.8 to 3.5 px.
PARTIAL_DISK_FRACTION = 0.9

#: Widening of a tip's hue tolerance for the mask whose outline is fitted with a circle.
OUTLINE_HUE_FACTOR = 1.6

#: Least ring factor of a white blob in the last round of a whole-frame search (see find_whites).
WEAK_RING_SCORE = 0.25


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
        return range_mask(hsv, self._loose_ranges[k] if loose else self.colors.tip_ranges[k])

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
        if half is None or predicted is None or not all_finite(predicted):
            return 0, 0, self.width, self.height
        return self._window(predicted, half)

    def find_tip(self, image_bgr: np.ndarray, k: int, predicted: np.ndarray | None, radius: float,
                 half: float | None, shared: tuple | None = None) -> Blob | None:
        """Best blob of tip ``k`` in a window of half-size ``half`` around ``predicted``.

        ``half`` or ``predicted`` None: the whole frame. ``shared``: see :meth:`window_hsv`.
        """
        if half is None or predicted is None or not all_finite(predicted):
            u0, v0, u1, v1 = 0, 0, self.width, self.height
            predicted, half = None, float(max(self.width, self.height))
        else:
            u0, v0, u1, v1 = self._window(predicted, half)
            if u1 - u0 < 3 or v1 - v0 < 3:
                return None
        hsv = self.window_hsv(image_bgr, (u0, v0, u1, v1), shared)
        blobs = find_blobs(self._tip_mask(hsv, k), (u0, v0), predicted, radius, half,
                           (self.width, self.height))
        if not blobs:
            return None
        return self._tip_centre(hsv, k, blobs[0], (u0, v0), radius)

    def _tip_centre(self, hsv: np.ndarray, k: int, blob: Blob, origin: tuple[int, int],
                    predicted_radius_px: float | None = None) -> Blob:
        """The blob with its centre moved to the disk fitted to its unoccluded outline
        (:func:`handposture.tip_circle.unoccluded_circle`) in tip ``k``'s loose colour mask, when the
        outline allows a fit and the blob covers less than :data:`WHOLE_DISK_FRACTION` of that disk
        (a partly hidden tip, whose centroid is pulled away from the centre); when it covers
        :data:`SIZE_DISK_FRACTION` to :data:`SIZE_DISK_MAX_FRACTION` of it, the disk's radius is the
        blob's ``edge_radius_px``. A partly hidden tip without such an arc (seen against the dark
        hand) is centred on the disk of the predicted radius ``predicted_radius_px`` that its
        outline's arcs fit (:data:`PARTIAL_DISK_FRACTION`).
        The mask is a per-pixel test: it is made for the patch around the blob only, not the whole
        window."""
        r = math.sqrt(blob.area / math.pi)
        half = int(math.ceil(2.2 * r)) + 3
        lu, lv = float(blob.uv[0]) - origin[0], float(blob.uv[1]) - origin[1]
        x0, y0 = max(0, int(lu) - half), max(0, int(lv) - half)
        x1, y1 = min(hsv.shape[1], int(lu) + half + 1), min(hsv.shape[0], int(lv) + half + 1)
        patch = hsv[y0:y1, x0:x1]
        mask = np.ascontiguousarray(self._tip_mask(patch, k, loose=True))
        _, saturation, value = cv2.split(patch)  # contiguous channels, in one call
        centroid = np.array([lu - x0, lv - y0])
        outline = blob_outline(mask, centroid)
        fit = unoccluded_circle(mask, value, self.colors.dark_value, centroid, r, saturation=saturation,
                                outline=outline)
        if fit is None and outline is not None and predicted_radius_px is not None \
                and math.isfinite(predicted_radius_px) \
                and blob.area < PARTIAL_DISK_FRACTION * math.pi * predicted_radius_px ** 2:
            # A partly hidden tip with no free arc (seen against the dark hand): the disk of the
            # predicted radius its outline's arcs fit (the outline pixels lie half a pixel inside).
            c = known_radius_centre(outline[1], predicted_radius_px - 0.5, centroid)
            if c is not None:
                return Blob(c + [x0 + origin[0], y0 + origin[1]], blob.area, blob.score, blob.weak)
        if fit is None:
            return blob  # no arc to fit
        centre, radius = fit
        cover = blob.area / (math.pi * radius ** 2)
        size = radius if SIZE_DISK_FRACTION <= cover <= SIZE_DISK_MAX_FRACTION else math.nan
        if blob.area >= WHOLE_DISK_FRACTION * math.pi * radius ** 2:
            # the disk is nearly whole: its centroid is the better centre
            return Blob(blob.uv, blob.area, blob.score, blob.weak, size)
        return Blob(centre + [x0 + origin[0], y0 + origin[1]], blob.area, blob.score, blob.weak, size)

    def find_whites(self, image_bgr: np.ndarray, predicted: np.ndarray | None, radius: float,
                    half: float | None, max_blobs: int = 3, hsv: np.ndarray | None = None,
                    origin: tuple[int, int] = (0, 0), shared: tuple | None = None,
                    weak: bool | None = None) -> list[Blob]:
        """Palm-dot blobs near ``predicted`` (or in the whole frame), refined to sub-pixel centres.

        ``weak``: whether a last round keeps blobs with background around them (default: in a
        whole-frame search only).

        ``predicted`` is one position (2,) or several (n, 2); the window then spans them all, grown
        by ``half``, and a blob's distance score is to the nearest of them.
        """
        if hsv is None:
            if half is None or predicted is None or not all_finite(predicted):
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
        blobs = self._white_blobs(hsv, origin, predicted, radius, half, max_blobs, weak)
        return self._refined(hsv, origin, blobs, radius, max_blobs)

    def _white_blobs(self, hsv: np.ndarray, origin: tuple[int, int], predicted: np.ndarray | None,
                     radius: float, half: float | None, max_blobs: int, weak: bool | None) -> list[Blob]:
        """The palm-dot blobs of a window's ``hsv``, best first, from the first seeding that finds
        as many as are looked for (:data:`WHITE_CONTRAST_LEVELS`, then :data:`WEAK_RING_SCORE`)."""
        # The scene's brightness threshold first; where it finds fewer dots than are looked for (a
        # darker scene than the colour model knows, a dot dimmed by compression), bright spots on
        # their surround as well.
        wanted = 3 if predicted is None else len(np.asarray(predicted, float).reshape(-1, 2))
        win = half if half is not None else float(self.width)
        # Last, in a whole-frame search, dots with background around them (on the hand's silhouette)
        # as weak candidates.
        weak = predicted is None if weak is None else weak
        floors = (0.0, WEAK_RING_SCORE) if weak else (0.0,)
        size = (self.width, self.height)
        rated: dict = {}  # a level's scored pieces serve every floor
        seeds = white_seeds(hsv, self.colors)  # and the seed pixels every level
        below, scores = None, []  # the previous level's pieces (its mask is within the next one's)
        for floor, level in itertools.product(floors, WHITE_CONTRAST_LEVELS):
            if level not in rated:
                mask = white_mask(hsv, self.colors, radius, level, self.width, seeds)
                found = mask_pieces(mask, origin, radius, size, hsv, self.colors, below)
                if found is not below:  # else the same mask: the same pieces and scores
                    scores = rate_pieces(found.pieces, found.origin, predicted, radius, win, size, hsv,
                                         self.colors)
                below, rated[level] = found, scores
            blobs = best_blobs(rated[level], max(max_blobs, 8), floor)
            if len(blobs) >= wanted:
                break
        return blobs

    def _refined(self, hsv: np.ndarray, origin: tuple[int, int], blobs: list[Blob], radius: float,
                 max_blobs: int) -> list[Blob]:
        """The first ``max_blobs`` palm-dot ``blobs`` at their re-grown centres
        (:func:`~handposture.blobs.refine_white`, kept off the other blobs within ``8 r``)."""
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
            refined = refine_white(hsv, local, max(r, math.sqrt(b.area / math.pi)), self.colors, near)
            uv = b.uv if refined is None else refined + org
            out.append(Blob(uv, b.area, b.score, b.weak))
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
        # |uv_i - uv_j| once per pair: a permutation's sides are these (|x| = |-x| to the bit).
        pair = {frozenset((i, j)): np.linalg.norm(uv[i] - uv[j]) for i, j in ((0, 1), (1, 2), (0, 2))}
        for p in perms:
            q = uv[list(p)]
            a, b = q[1] - q[0], q[2] - q[0]
            winding = np.sign(a[0] * b[1] - a[1] * b[0])
            sides = np.array([pair[frozenset((p[1], p[2]))], pair[frozenset((p[2], p[0]))],
                              pair[frozenset((p[0], p[1]))]])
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

