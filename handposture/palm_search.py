"""The palm's wrist pose without history, as a search, and the other P3P branch while tracking.

An acquisition scores every candidate triple of white blobs (a highlight or a white spot of the
background may be among them), every labelling of its dots and both P3P solutions of each
(:func:`handposture.palm_pose.palm_pose_solutions`) on the seen fingertips
(:meth:`PalmSearch.pose_score`) and on the dot sizes the pose demands (:meth:`PalmSearch.size_mismatch`),
and keeps the best (:class:`PalmHypothesis`) unless no hypothesis explains the image. While tracking,
the other P3P solution of the tracked dots is weighed on the seen tips and its evidence accumulated
(:meth:`PalmSearch.other_branch`), so that a branch the tips turn against is left.
"""

from __future__ import annotations

import itertools
import math
from typing import NamedTuple

import numpy as np

from .camera import PinholeCamera
from .cues import CueSet
from .errors import TrackingError
from .fingers import FingerSolver
from .glove_evidence import GloveView, glove_fraction, glove_penalty, palm_interior_points
from .model import HandModel
from .palm_pose import ReachSamples, palm_pose_solutions, tip_consistency
from .posture import WristPose, rotation_angle_deg

#: Score (see :meth:`PalmSearch.pose_score`) by which another hypothesis must beat the tracked one.
SWITCH_MARGIN = 1.0

#: Evidence for the other P3P branch (see :meth:`PalmSearch.other_branch`): weighed every so many
#: frames, decay per weighing, clip of one weighing's score difference, level at which the tracker
#: switches, least angle between branches.
BRANCH_EVERY = 2
BRANCH_DECAY = 0.5
BRANCH_CLIP = 4.0
BRANCH_SWITCH = 6.0
BRANCH_MIN_ANGLE_DEG = 10.0

#: How far past edge-on the back of the hand still counts as turned to the camera, degrees.
FACING_MARGIN_DEG = 10.0

#: Dot-size term of an acquisition's hypotheses (see :meth:`PalmSearch.size_mismatch`).
SIZE_WEIGHT = 3.0
SIZE_TOLERANCE = 0.35
SIZE_RANGE = (math.log(0.3), math.log(1.3))

#: Worst score an acquisition accepts: above it no triple, labelling and solution explains the white
#: blobs and the seen tips (the back of the hand turned away, white spots of the background).
ACCEPT_SCORE = 15.0

#: Score handicap of a hypothesis per weak palm-dot blob in its triple (see PalmSearch.triples).
WEAK_DOT_HANDICAP = 4.0

#: Most palm-dot candidates whose triples are tried at an acquisition (6: 20 triples).
MAX_CANDIDATES = 6


class PalmHypothesis(NamedTuple):
    """A wrist pose for a labelled triple of palm-dot blobs, with its score (lower is better)."""

    score: float
    pose: WristPose
    palm_uv_px: np.ndarray
    palm_radius_px: np.ndarray


class PalmSearch:
    """The wrist-pose hypotheses of a hand model seen by a camera (see the module docstring).

    Attributes
    ----------
    evidence:
        The accumulated evidence for the other P3P branch (:meth:`other_branch`); :meth:`reset`
        clears it after an acquisition or a switch.
    """

    def __init__(self, model: HandModel, camera: PinholeCamera, fingers: FingerSolver):
        self.model = model
        self.camera = camera
        self.fingers = fingers
        self.samples = ReachSamples(model)
        self.interior_hand_m = palm_interior_points(model)
        self._dots_centre = np.asarray(model.markers_hand_m, float).mean(axis=0)
        self._facing_sin = math.sin(math.radians(FACING_MARGIN_DEG))
        self.view: GloveView | None = None
        self._glove: dict[int, tuple[WristPose, float]] = {}  # glove_fraction's, for the observed frame
        self.evidence = 0.0
        self._rays: tuple[CueSet, np.ndarray] | None = None  # tip_rays' cache: the last cues, their rays
        self._scores: dict[tuple[int, bool], tuple[WristPose, float]] = {}  # pose_score's, for those cues

    def reset(self) -> None:
        self.evidence = 0.0

    def observe(self, view: GloveView | None) -> None:
        """The frame the next poses are scored on for the glove's evidence
        (:mod:`handposture.glove_evidence`); None: no such evidence."""
        self.view = view
        self._scores = {}
        self._glove = {}  # glove_fraction's, for this frame

    def facing(self, pose: WristPose) -> bool:
        """Whether the back of the hand (the dots' side, ``-Y``) is turned to the camera: the angle
        between its normal and the direction from the dots' centroid to the camera is below
        ``90 + FACING_MARGIN_DEG`` degrees (the dots stand out of the back of the hand, so they are
        still seen a little past edge-on)."""
        n = pose.rotation @ np.array([0.0, -1.0, 0.0])
        c = pose.rotation @ self._dots_centre + pose.translation_m
        return float(n @ -c) > -self._facing_sin * float(np.linalg.norm(c))

    def glove_fraction(self, pose: WristPose) -> float:
        """Fraction of the palm's interior points that a pose puts on dark glove in the observed frame
        (:func:`~handposture.glove_evidence.glove_fraction`; NaN without a frame or evidence)."""
        if self.view is None:
            return math.nan
        memo = self._glove.get(id(pose))
        if memo is not None and memo[0] is pose:
            return memo[1]
        f = glove_fraction(self.camera, self.model, self.interior_hand_m, pose.rotation,
                           pose.translation_m, self.view)
        self._glove[id(pose)] = (pose, f)
        return f

    def tip_rays(self, cues: CueSet) -> np.ndarray:
        """Lines of sight (5, 3) of the cues' tips (unseen ones: of pixel (0, 0)), computed once per
        :class:`CueSet` (the tracker and every :meth:`pose_score` of a frame share them)."""
        if self._rays is None or self._rays[0] is not cues:
            rays = self.camera.lines_of_sight(np.nan_to_num(cues.tip_uv_px))
            rays.setflags(write=False)  # shared: nobody may change them
            self._rays = (cues, rays)
            self._scores = {}
        return self._rays[1]

    def pose_score(self, pose: WristPose, cues: CueSet, full: bool = True) -> float:
        """How badly the seen tips and the glove fit a wrist pose (lower is better).

        ``10 sum_k min(u_k, 1) + c + P + 100 [back of the hand turned away]``, where ``u_k`` is how
        far (in margin units, see :mod:`fingers`) finger ``k``'s best abduction candidate is from
        reaching its tip's line of sight, ``c`` the distance of the lines of sight to the fingers'
        reach (:func:`tip_consistency`) and ``P`` (0 to 30) the penalty of a palm put off the dark
        glove of the observed frame (:func:`~handposture.glove_evidence.glove_penalty`, see
        :meth:`observe`). Each finger's term is capped and, with three or more fingers seen, the
        worst one is dropped, so that one wrong tip cue (a highlight taken for another colour)
        cannot outvote the others. The other terms stay below 100, so a pose turned away never
        beats one facing the camera: with ``full`` False it is not scored further (``inf``). A pose
        scored again on the same cues and frame (the tracked one, by the tracker and by
        :meth:`other_branch`) is not computed twice.
        """
        rays = self.tip_rays(cues)
        memo = self._scores.get((id(pose), full))
        if memo is not None and memo[0] is pose:
            return memo[1]
        score = self._pose_score(pose, cues, rays, full)
        self._scores[(id(pose), full)] = (pose, score)
        return score

    def _pose_score(self, pose: WristPose, cues: CueSet, rays: np.ndarray, full: bool) -> float:
        R, t = pose.rotation, pose.translation_m
        # The back of the hand (markers' side, -Y) must face the camera (or be just past edge-on).
        facing = self.facing(pose)
        if not facing and not full:
            return math.inf
        seen = cues.tip_seen
        origin, dirs = -(R.T @ t), rays[1:] @ R
        _, margin, _ = self.fingers.evaluate(origin, dirs, self.fingers.q0_grid)
        unreach = np.sort(np.minimum(np.maximum(0.0, -margin.max(axis=1))[seen[1:]], 1.0))
        if unreach.size >= 3:
            unreach = unreach[:-1]
        score = 10.0 * float(unreach.sum()) + tip_consistency(self.samples, self.camera, pose,
                                                               cues.tip_uv_px, seen, rays)
        score += glove_penalty(self.glove_fraction(pose))
        return score + (0.0 if facing else 100.0)

    def triples(self, cues: CueSet) -> list[tuple[np.ndarray, np.ndarray, float]]:
        """Candidate palm-dot triples ``(uv (3, 2), radius (3,), handicap)``: the cues' own, and after
        a whole-frame search every triple of the best :data:`MAX_CANDIDATES` blobs whose sizes agree
        within a factor 2 and with at most one weak blob (background around it: a dot on the hand's
        silhouette, or a white spot of the background), which costs :data:`WEAK_DOT_HANDICAP`."""
        if cues.palm_candidates_px is None or len(cues.palm_candidates_px) < 3:
            return [(cues.palm_uv_px, cues.radius_px[:3], 0.0)]
        n = min(len(cues.palm_candidates_px), MAX_CANDIDATES)
        uv, rad = cues.palm_candidates_px[:n], cues.palm_candidate_radius_px[:n]
        weak = cues.palm_candidate_weak[:n]
        out = []
        for tri in itertools.combinations(range(n), 3):
            r, n_weak = rad[list(tri)], int(np.count_nonzero(weak[list(tri)]))
            if np.max(r) <= 2.0 * np.min(r) and n_weak <= 1:
                out.append((uv[list(tri)], r, WEAK_DOT_HANDICAP * n_weak))
        return out

    def hypotheses(self, cues: CueSet) -> list[PalmHypothesis]:
        """Wrist poses with no history, best first: every candidate triple of dots (:meth:`triples`;
        a highlight or a white spot of the background may have been taken for a dot), every
        labelling of its dots and both P3P solutions of each, scored on the seen tips.

        All six labellings are tried (not only those with the model's winding): near edge-on views
        the image triangle's winding is not reliable.
        """
        return self.score_triples(cues, self.triples(cues))

    def score_triples(self, cues: CueSet, triples: list) -> list[PalmHypothesis]:
        """:class:`PalmHypothesis` of every labelling and P3P solution of ``triples``, best first,
        scored by :meth:`pose_score` plus :meth:`size_mismatch`."""
        out, turned = [], []
        for uv, rad, handicap in triples:
            for perm in itertools.permutations(range(3)):
                order = list(perm)
                try:
                    sols = palm_pose_solutions(self.camera, self.model.markers_hand_m, uv[order])
                except TrackingError:
                    continue
                for sol in sols:
                    score = self.pose_score(sol.pose, cues, full=False)
                    score += self.size_mismatch(sol.pose, rad[order]) + handicap
                    h = PalmHypothesis(score, sol.pose, uv[order], rad[order])
                    (out if math.isfinite(score) else turned).append(h)
        if not out:
            # Every pose turned away: rank them by the tips after all.
            out = [h._replace(score=self.pose_score(h.pose, cues)) for h in turned]
        out.sort(key=lambda h: h.score)
        return out

    def size_mismatch(self, pose: WristPose, radius_px: np.ndarray) -> float:
        """How far the dots' image radii are outside what the pose allows, ``f r_m / Z_i`` times
        ``[0.3, 1.3]`` (a blob's core is smaller than the shaded sphere's disk, but no dot looks
        larger than its disk): ``3 sum_i min((e_i / 0.35)^2, 3)`` with ``e_i`` the distance of
        ``ln(r_i Z_i / (f r_m))`` to that interval (unknown radii: 0). A triple of white spots of
        the background rarely has the sizes its pose demands.
        """
        z = (self.model.markers_hand_m @ pose.rotation.T + pose.translation_m)[:, 2]
        expected = self.camera.fx * self.model.marker_radius_m / np.maximum(z, 1e-6)
        r = np.asarray(radius_px, float)
        ok = np.isfinite(r) & (r > 0)
        if not np.any(ok):
            return 0.0
        ratio = np.log(r[ok] / expected[ok])
        excess = np.maximum(ratio - SIZE_RANGE[1], 0.0) + np.maximum(SIZE_RANGE[0] - ratio, 0.0)
        return SIZE_WEIGHT * float(np.sum(np.minimum((excess / SIZE_TOLERANCE) ** 2, 3.0)))

    def acquire(self, cues: CueSet) -> PalmHypothesis:
        """The best of :meth:`hypotheses`: wrist pose with no history, and the labelled dots."""
        hyps = self.hypotheses(cues)
        if not hyps:
            raise TrackingError("no wrist pose fits the palm dots")
        if hyps[0].score > ACCEPT_SCORE:
            raise TrackingError(f"no wrist pose fits the palm dots and the seen tips (best score "
                                f"{hyps[0].score:.1f} > {ACCEPT_SCORE:g})")
        return hyps[0]

    def other_branch(self, wrist: WristPose, cues: CueSet,
                     frames_since_acquired: int) -> WristPose | None:
        """The other P3P solution of the tracked dots, when the seen tips have favoured it long enough.

        Every second frame adds ``clip(s_tracked - s_other, -4, 4)`` to an evidence halved at each
        weighing (``s`` the :meth:`pose_score`, lower is better) and the tracker switches above 6:
        a branch the tips turn against by 4 points is left on the fourth frame, while one frame's
        wrong tip cue is not enough. Branches closer than 10 degrees (near an edge-on view, where
        they meet) are not told apart.
        """
        if frames_since_acquired % BRANCH_EVERY:
            return None
        if not np.any(cues.tip_seen):
            self.evidence *= BRANCH_DECAY
            return None
        try:
            sols = palm_pose_solutions(self.camera, self.model.markers_hand_m, cues.palm_uv_px)
        except TrackingError:
            return None
        others = [s.pose for s in sols
                  if rotation_angle_deg(s.pose.rotation, wrist.rotation) > BRANCH_MIN_ANGLE_DEG]
        if not others:
            self.evidence *= BRANCH_DECAY
            return None
        scored = [(self.pose_score(p, cues), p) for p in others]
        s_other, other = min(scored, key=lambda sp: sp[0])
        gain = min(max(self.pose_score(wrist, cues) - s_other, -BRANCH_CLIP), BRANCH_CLIP)
        self.evidence = BRANCH_DECAY * self.evidence + gain
        return other if self.evidence > BRANCH_SWITCH else None
