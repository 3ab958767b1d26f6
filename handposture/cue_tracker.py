"""The cue tracker: the eight cues followed from frame to frame in windows around their predictions.

Each cue is searched (by the :class:`~handposture.cue_detector.CueDetector`) in a square around its
prediction whose half-size grows when the cue is lost; only when the palm is lost is the whole frame
searched. The palm dots' blobs are assigned to their predictions jointly; two found dots re-predict
the third by the image similarity that takes their predictions onto them. After a whole-frame search
the likeliest triple of dot blobs is labelled by the detector.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import NamedTuple

import cv2
import numpy as np

from .blobs import Blob, all_finite
from .color_model import CueColors
from .cue_detector import CueDetector
from .cues import CuePrediction, CueSet
from .model import HandModel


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


class _TipSearch(NamedTuple):
    """Where a tip is searched: around ``centre`` with half-size ``half`` (None: the whole frame)."""

    centre: np.ndarray | None
    half: float | None


class _PalmCandidates(NamedTuple):
    """Every palm-dot blob of a whole-frame search, best first (the :class:`CueSet` fields
    ``palm_candidates_px``, ``palm_candidate_radius_px``, ``palm_candidate_weak``)."""

    uv_px: np.ndarray
    radius_px: np.ndarray
    weak: np.ndarray


@dataclass(frozen=True)
class _FoundCues:
    """The cues found so far in a frame, filled in place: positions (8, 2), scores (8,), radii (8,)
    and apparent sizes (8,)."""

    uv: np.ndarray
    confidence: np.ndarray
    radius: np.ndarray
    edge_radius: np.ndarray

    @staticmethod
    def none() -> _FoundCues:
        return _FoundCues(np.full((8, 2), np.nan), np.zeros(8), np.full(8, np.nan), np.full(8, np.nan))

    def take(self, i: int, blob: Blob) -> None:
        """Cue ``i`` is ``blob`` (its equivalent radius ``sqrt(area / pi)``, its fitted disk's radius)."""
        self.uv[i], self.confidence[i], self.radius[i] = blob.uv, blob.score, np.sqrt(blob.area / np.pi)
        self.edge_radius[i] = blob.edge_radius_px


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
        """Detect the cues of a new frame and update the tracking state.

        The palm dots are searched in one window around their predictions (:meth:`_track_palm`), or,
        when the palm is lost, in the whole frame (:meth:`_acquire_palm`); then, when all three are
        found, the tips, each in its window (:meth:`_track_tips`); last the state moves on
        (:meth:`_advance`).
        """
        d = self.detector
        pred, radius = self._predicted(prediction)
        found = _FoundCues.none()
        self._track_palm(image_bgr, pred[:3], radius, found)
        full_frame, candidates = False, None
        shared = None  # HSV of a region converted once for several windows
        if self._palm_lost(found):
            # Palm lost: search the whole frame, label by geometry (and previous positions).
            full_frame = True
            shared = (cv2.cvtColor(image_bgr, cv2.COLOR_BGR2HSV), (0, 0, d.width, d.height))
            candidates = self._acquire_palm(image_bgr, shared, found)
        if all_finite(found.uv[:3]):
            # Without the three dots the frame has no palm pose (it is lost) and its tips serve nothing.
            self._track_tips(image_bgr, pred, radius, full_frame, shared, found)
        seen = self._advance(found)
        return CueSet(found.uv, seen, np.where(seen, found.confidence, 0.0), found.radius, full_frame,
                      *(candidates if candidates is not None else (None, None, None)),
                      edge_radius_px=np.where(seen, found.edge_radius, np.nan))

    def _predicted(self, prediction: CuePrediction | None) -> tuple[np.ndarray, np.ndarray]:
        """Predicted positions (8, 2) and radii (8,): the caller's where it gives them, else the
        constant-velocity extrapolation and the last radii."""
        pred = self.last + self.velocity
        radius = self.radius.copy()
        if prediction is not None:
            p = np.asarray(prediction.uv_px, float)
            good = np.all(np.isfinite(p), axis=1)
            pred = np.where(good[:, None], p, pred)
            r = np.asarray(prediction.radius_px, float)
            radius = np.where(np.isfinite(r), r, radius)
        return pred, radius

    def _own_track(self, pred: np.ndarray) -> np.ndarray:
        """(8, 2): for each tip seen in the last frame whose prediction ``pred`` lies farther from the
        cue's own constant-velocity extrapolation than its window reaches, that extrapolation (NaN
        elsewhere). The posture then did not follow the cue (out of reach): where the prediction's
        window finds nothing, the tip is looked for on the image's own track (:meth:`_track_tips`;
        `sample_large_wander`: a ring tip otherwise lost for good once its posture's prediction
        stayed 85 px from where it came back)."""
        own = self.last + self.velocity
        half = np.array([self._half(i) for i in range(8)])
        off = np.linalg.norm(np.nan_to_num(pred - own, nan=np.inf), axis=1)
        use = (self.lost == 0) & np.all(np.isfinite(own), axis=1) & (off > half)
        use[:3] = False  # the palm dots are tracked jointly, by their assignment
        return np.where(use[:, None], own, np.nan)

    # ---------------- palm dots
    def _track_palm(self, image_bgr: np.ndarray, palm_pred: np.ndarray, radius: np.ndarray,
                    found: _FoundCues) -> None:
        """The palm dots in one window around all predicted dots (when the palm is not lost), the
        blobs assigned to the predictions jointly; a third dot re-predicted from two found ones."""
        have_pred = np.all(np.isfinite(palm_pred), axis=1)
        if not (np.any(have_pred) and np.all(self.lost[:3] < 8)):
            return
        r_palm = _nanmean_if_finite(radius[:3].tolist())
        half = max(self._half(i) for i in range(3) if have_pred[i])
        blobs = self.detector.find_whites(image_bgr, palm_pred[have_pred], r_palm, half, max_blobs=5)
        for i, b in self._assign(palm_pred, have_pred, blobs, half):
            found.take(i, b)
        got = np.isfinite(found.uv[:3, 0])
        if got.sum() == 2 and have_pred.all():
            self._third_dot(image_bgr, palm_pred, radius, half, got, found)

    def _third_dot(self, image_bgr: np.ndarray, palm_pred: np.ndarray, radius: np.ndarray, half: float,
                   got: np.ndarray, found: _FoundCues) -> None:
        """Two dots found: the image similarity taking their predictions onto them re-predicts the
        third (fast turns move the dots farther than the window), searched for there."""
        uv = found.uv
        (i, j), k = np.nonzero(got)[0], int(np.nonzero(~got)[0][0])
        zi, zj = complex(*palm_pred[i]), complex(*palm_pred[j])
        wi, wj = complex(*uv[i]), complex(*uv[j])
        if not abs(zj - zi) > 1e-6:
            return
        zk = wi + (wj - wi) / (zj - zi) * (complex(*palm_pred[k]) - zi)
        guess = np.array([zk.real, zk.imag])
        # Pinned down by the two found dots: a dot with background around it will do.
        blobs = self.detector.find_whites(image_bgr, guess, radius[k], half, max_blobs=3, weak=True)
        again = [b for b in blobs if min(np.linalg.norm(b.uv - uv[i]), np.linalg.norm(b.uv - uv[j])) > 1.0]
        if again:
            b = min(again, key=lambda b: np.linalg.norm(b.uv - guess))
            if np.linalg.norm(b.uv - guess) < half:
                found.take(k, b)

    def _palm_lost(self, found: _FoundCues) -> bool:
        """Whether the whole frame is searched for the palm: fewer than three dots found, and fewer
        than two or the palm lost for 8 frames."""
        n_found = int(np.sum(np.isfinite(found.uv[:3, 0])))
        return n_found < 3 and (n_found < 2 or not np.all(self.lost[:3] < 8))

    def _acquire_palm(self, image_bgr: np.ndarray, shared: tuple, found: _FoundCues
                      ) -> _PalmCandidates | None:
        """The palm dots from a whole-frame search (HSV ``shared``): the likeliest triple of the dot
        blobs, labelled by geometry (and the previous positions if recent); every blob found is a
        candidate (None with fewer than three)."""
        d = self.detector
        # The dots' size is not known either (a stale size would select specks of its size).
        blobs = d.find_whites(image_bgr, None, math.nan, None, max_blobs=6, shared=shared)
        found.uv[:3], found.confidence[:3], found.radius[:3] = np.nan, 0.0, np.nan
        if len(blobs) < 3:
            return None
        candidates = _PalmCandidates(np.array([b.uv for b in blobs]),
                                     np.sqrt(np.array([b.area for b in blobs]) / np.pi),
                                     np.array([b.weak for b in blobs]))
        triple = self._best_triple(blobs)
        pts = np.array([b.uv for b in triple])
        prev = self.last[:3] if np.all(self.lost[:3] < 3) else None
        labelled = d.label_palm(pts, prev)
        for i in range(3):
            j = int(np.argmin(np.linalg.norm(pts - labelled[i], axis=1)))
            found.uv[i], found.confidence[i] = labelled[i], triple[j].score
            found.radius[i] = np.sqrt(triple[j].area / np.pi)
        return candidates

    # ---------------- tips
    def _track_tips(self, image_bgr: np.ndarray, pred: np.ndarray, radius: np.ndarray, full_frame: bool,
                    shared: tuple | None, found: _FoundCues) -> None:
        """Each tip searched in its window (:meth:`_tip_searches`), the windows' HSV converted once
        when that is cheaper (:meth:`_tips_hsv`); a tip not found there is looked for on its own
        track when the posture did not follow it (:meth:`_own_track`)."""
        searches = self._tip_searches(pred, found.uv[:3], full_frame)
        if shared is None and len(searches) > 1:
            shared = self._tips_hsv(image_bgr, searches)
        own = self._own_track(pred)
        for k in range(5):
            i = 3 + k
            blob = None
            if k in searches:
                p, h = searches[k]
                blob = self.detector.find_tip(image_bgr, k, p, radius[i], h, shared=shared)
            if blob is None and all_finite(own[i]):
                blob = self.detector.find_tip(image_bgr, k, own[i], self.radius[i], self._half(i))
            if blob is not None:
                found.take(i, blob)

    def _tip_searches(self, pred: np.ndarray, palm_uv_px: np.ndarray, full_frame: bool
                      ) -> dict[int, _TipSearch]:
        """Where each tip ``k`` (0..4) is searched: around its prediction; without one, after a
        whole-frame search or when long lost, in the hand's window (:meth:`_hand_window`)."""
        searches = {}
        hand = _TipSearch(*self._hand_window(palm_uv_px)) if full_frame else _TipSearch(None, None)
        for k in range(5):
            i = 3 + k
            if all_finite(pred[i]):
                searches[k] = _TipSearch(pred[i], self._half(i))
            elif full_frame or self.lost[i] >= 1000:
                searches[k] = hand
        return searches

    def _tips_hsv(self, image_bgr: np.ndarray, searches: dict[int, _TipSearch]) -> tuple | None:
        """``(hsv, rect)`` of the union of the tip windows when it is no bigger than their sum (one
        conversion for all), else None."""
        rects = [self.detector.tip_rect(p, h) for p, h in searches.values()]
        union = (min(r[0] for r in rects), min(r[1] for r in rects),
                 max(r[2] for r in rects), max(r[3] for r in rects))
        w, h = union[2] - union[0], union[3] - union[1]
        area = w * h
        if w > 0 and h > 0 and area <= sum((r[2] - r[0]) * (r[3] - r[1]) for r in rects):
            u0, v0, u1, v1 = union
            return cv2.cvtColor(image_bgr[v0:v1, u0:u1], cv2.COLOR_BGR2HSV), union
        return None

    # ---------------- state
    def _advance(self, found: _FoundCues) -> np.ndarray:
        """Move the state on to this frame's cues; returns which were seen (8,)."""
        uv, rad = found.uv, found.radius
        seen = np.all(np.isfinite(uv), axis=1)
        new_vel = np.where((seen & (self.lost == 0))[:, None], uv - self.last, 0.0)
        self.velocity = np.where(seen[:, None], new_vel, self.velocity * 0.5)
        self.last = np.where(seen[:, None], uv, self.last)
        self.radius = np.where(seen, rad, self.radius)
        self.lost = np.where(seen, 0, np.minimum(self.lost + 1, 1000))
        return seen

    def _hand_window(self, palm_uv_px: np.ndarray) -> tuple[np.ndarray | None, float | None]:
        """``(centre, half-size)`` of the square that holds every fingertip the palm dots allow: the
        dots' centroid, and 1.5 times the hand's reach in units of the dots' largest image spacing
        (the least foreshortened); ``(None, None)`` (the whole frame) without three dots."""
        if not all_finite(palm_uv_px):
            return None, None
        p = np.asarray(palm_uv_px, float)
        spacing = max(float(np.hypot(*(p[a] - p[b]))) for a, b in ((0, 1), (1, 2), (0, 2)))
        return p.mean(axis=0), 1.5 * self._reach_ratio * spacing

    @staticmethod
    def _assign(predicted: np.ndarray, have: np.ndarray, blobs: list[Blob], gate: float
                ) -> list[tuple[int, Blob]]:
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
    def _best_triple(blobs: list[Blob]) -> list[Blob]:
        """Three blobs of similar size, close together, with the best scores.

        The distances between two blobs ``i < j`` are measured once, not in every triple holding
        them (the same differences ``uv_i - uv_j``)."""
        best, best_cost = blobs[:3], np.inf
        dist = {(i, j): np.linalg.norm(np.asarray(blobs[i].uv, float) - np.asarray(blobs[j].uv, float))
                for i, j in itertools.combinations(range(len(blobs)), 2)}
        for idx in itertools.combinations(range(len(blobs)), 3):
            tri = [blobs[i] for i in idx]
            areas = np.array([b.area for b in tri])
            r = np.sqrt(areas.mean() / np.pi)
            span = max(dist[idx[a], idx[b]] for a, b in ((0, 1), (1, 2), (0, 2)))
            size_spread = np.std(np.log(areas))
            cost = -sum(b.score for b in tri) + 2.0 * size_spread + (0.0 if span < 25 * r else 5.0)
            if cost < best_cost:
                best, best_cost = tri, cost
        return best
