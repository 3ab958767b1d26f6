"""The per-frame hand posture pipeline (section 3 of the paper), with its state between frames.

For each frame: predict the posture (One Euro filter state) and from it where every cue should be;
find the cues in small windows there (:mod:`cues`); the wrist pose from the three palm dots
(:mod:`palm_pose`; with no history, the dot labelling and the mirror solution are chosen by how well
the fingertip cues fit the fingers); index..little by the abduction search (:mod:`fingers`); the
thumb by its plane of motion (:mod:`thumb`); unseen tips by the occlusion model (:mod:`occlusion`);
then smoothing (:mod:`smoothing`). A frame whose palm dots are not all seen is ``ok: false`` with the
reason; after a few such frames the history is dropped and the next frame searches the whole image,
so the hand is picked up again when it comes back.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from .camera import PinholeCamera
from .color_model import ColorAdapter, cue_colors
from .cues import CuePrediction, CueSet, CueTracker
from .errors import TrackingError
from .finger_direction import candidate_direction_loglik, family_direction_scores, observed_directions
from .finger_filter import FamilyFilter
from .fingers import FingerFit, FingerSolver
from .glove_evidence import GloveView
from .hand_points_fk import HandPointsFK
from .kinematics import finger_points_hand
from .model import FINGER_NAMES, HandModel
from .occlusion import OcclusionModel
from .palm_pose import choose_solution, palm_pose_solutions
from .palm_search import SWITCH_MARGIN, PalmHypothesis, PalmSearch
from .posture import HandPosture, WristPose, rotation_angle_deg
from .smoothing import PostureSmoother
from .thumb import ThumbSolver, weighted_moments
from .tip_size import TipSizeTerm
from .tip_uncertainty import cue_misses, tip_sigmas
from .track import TrackFrame
from .wrist_prior import WristPrior, steadied_wrist

#: Frames without the palm after which the history is dropped.
LOST_RESET_FRAMES = 3

#: A tracked palm pose with a smaller fraction of its interior on dark glove is dropped
#: (:mod:`handposture.glove_evidence`; true poses give 1, a pose a few millimetres off edge-on 0.6).
TRACK_MIN_GLOVE = 0.4

#: Least fraction of the palm's interior on dark glove for a frame to adapt the colour model.
CONFIDENT_GLOVE = 0.9

#: Frames after an acquisition during which every labelling and mirror solution is re-checked.
CONFIRM_FRAMES = 5

#: Consecutive frames with seen tips out of reach after which the other hypotheses are re-checked.
REACQUIRE_FRAMES = 3

#: A hypothesis within this of the tracked wrist rotation (degrees) is the same pose: switching to
#: it keeps the history (a reset there let a fast-turning face-on palm slide onto its mirror pose:
#: `sample_dim_wave`, 65 degrees off within 9 frames).
SAME_POSE_DEG = 5.0


class HandTracker:
    """Hand posture tracker over a sequence of BGR frames.

    Parameters
    ----------
    model, camera:
        The hand model and the calibrated glove camera (frames must be ``camera.image_size``).
    smoothing:
        Write the One Euro filtered posture (True) or the raw per-frame fit (False). The filter
        always serves the prediction.
    finger_filter:
        Choose index..little's abduction by the filter over their families in time
        (:mod:`handposture.finger_filter`) instead of the paper's rule with the prediction term.
        Off by default: on the bench it made the visible tips worse (see the tracking section's
        ``filt mm`` column).
    tip_size:
        Weigh each family by the apparent size of its tip seen whole (:mod:`handposture.tip_size`,
        its scale calibrated online on the sequence).
    """

    def __init__(self, model: HandModel, camera: PinholeCamera, smoothing: bool = True,
                 finger_filter: bool = False, finger_directions: bool = True, tip_size: bool = True):
        self.model = model
        self.camera = camera
        self.colors = ColorAdapter(cue_colors(model))
        self.cues = CueTracker(model, camera.image_size, self.colors.colors)
        self.fingers = FingerSolver(model, rest_weight=1.0)
        self.thumb = ThumbSolver(model)
        self.occlusion = OcclusionModel(model)
        self.smoother = PostureSmoother()
        self.search = PalmSearch(model, camera, self.fingers)
        self.wrist_prior = WristPrior()
        self.smoothing = bool(smoothing)
        self.lower_rad, self.upper_rad = model.lower_rad, model.upper_rad
        self.rest_rad = model.rest_rad
        self.fk = HandPointsFK(model)
        #: Sphere radius of each cue, markers then tips (m).
        self._cue_radius_m = np.concatenate([np.full(3, model.marker_radius_m),
                                             np.full(5, model.tip_radius_m)])
        self.directions = bool(finger_directions)
        self.family = (FamilyFilter(self.fingers.q0_grid, self.fingers.rest_q0[:, 0])
                       if finger_filter else None)
        self._pending_colors: tuple | None = None  # a confident frame's colour update, deferred
        self.tip_size = bool(tip_size)
        #: The tips' apparent size and its scale, kept across losses of the hand.
        self.size = TipSizeTerm(camera, model.tip_radius_m)
        self.reset()

    @property
    def size_scale(self):
        """The online scale of the tips' apparent size (:class:`handposture.tip_size.SizeScale`)."""
        return self.size.scale

    def reset(self) -> None:
        self.settle()
        self.cues.reset()
        self.smoother.reset()
        if self.family is not None:
            self.family.reset()
        self.previous: HandPosture | None = None
        self.lost_frames = 0
        self.since_acquired = 0
        self.unreachable_frames = 0
        self.search.reset()

    # -------------------------------------------------------------- helpers
    def _prediction(self, t_s: float) -> tuple[HandPosture | None, CuePrediction | None]:
        pred = self.smoother.predict(t_s) if self.previous is not None else None
        if pred is None:
            return None, None
        fingers, markers = self.fk(pred.wrist.rotation, pred.wrist.translation_m,
                                   np.minimum(np.maximum(pred.angles_rad, self.lower_rad), self.upper_rad))
        pts = np.concatenate([markers, fingers[:, 3]])
        if np.any(pts[:, 2] <= 0.01):
            return pred, None
        uv = self.camera.project(pts)
        return pred, CuePrediction(uv, self.camera.fx * self._cue_radius_m / pts[:, 2])

    def _adopt(self, cues: CueSet, hyp: PalmHypothesis) -> CueSet:
        """The cues with the hypothesis' palm dots (and the cue tracker's palm state moved to them)."""
        if np.array_equal(hyp.palm_uv_px, cues.palm_uv_px):
            return cues
        uv, rad = cues.uv_px.copy(), cues.radius_px.copy()
        uv[:3], rad[:3] = hyp.palm_uv_px, hyp.palm_radius_px
        self.cues.last[:3], self.cues.radius[:3] = uv[:3], rad[:3]
        self.cues.velocity[:3], self.cues.lost[:3] = 0.0, 0
        return CueSet(uv, cues.seen, cues.confidence, rad, cues.full_frame,
                      edge_radius_px=cues.edge_radius_px)

    # -------------------------------------------------------------- wrist
    def _wrist(self, cues: CueSet, pred: HandPosture | None) -> tuple[WristPose, CueSet, np.ndarray | None]:
        """The wrist pose of this frame, the cues (palm dots as labelled) and the predicted angles
        (None after an acquisition or a switch of hypothesis).

        With no prediction, an acquisition (:meth:`PalmSearch.acquire`). Otherwise the P3P solution continuous
        with the prediction; for a few frames after an acquisition, and whenever the tips stay out of
        reach, every other labelling and solution is re-checked (:meth:`PalmSearch.hypotheses`), and on every
        frame the other P3P branch is weighed (:meth:`PalmSearch.other_branch`). The tracked solution
        kept is fused with the prediction where the dots leave its tilt ill-conditioned (near a
        frontal view: :func:`~handposture.wrist_prior.steadied_wrist`); the tests of the glove and of
        the other hypotheses are made on the dots' exact pose.
        """
        if pred is None:
            hyp = self.search.acquire(cues)
            self.since_acquired = self.unreachable_frames = 0
            self.search.reset()
            return hyp.pose, self._adopt(cues, hyp), None
        sols = palm_pose_solutions(self.camera, self.model.markers_hand_m, cues.palm_uv_px,
                                   previous=pred.wrist)
        wrist = sols[choose_solution(sols, previous_rotation=pred.wrist.rotation)].pose
        q_pred = np.minimum(np.maximum(pred.angles_rad, self.lower_rad), self.upper_rad)
        self.since_acquired += 1
        switched = None
        on_glove = self.search.glove_fraction(wrist)
        if on_glove < TRACK_MIN_GLOVE:
            # The tracked dots are not on the glove (white spots of the background followed since a
            # wrong acquisition): the history goes, and the next frame searches the whole image.
            # The colours learnt meanwhile may be those of the background: back to the prior.
            self.previous = None
            self.smoother.reset()
            self.colors.reset()
            self.cues.detector.colors = self.colors.colors
            raise TrackingError(f"the tracked palm pose is off the glove ({100 * on_glove:.0f} % of "
                                f"its points dark); searching again")
        if self.since_acquired < CONFIRM_FRAMES or self.unreachable_frames >= REACQUIRE_FRAMES:
            # Scores are >= 0: a tracked pose scoring under the margin cannot be beaten.
            current = self.search.pose_score(wrist, cues)
            hyps = self.search.hypotheses(cues) if current > SWITCH_MARGIN else []
            if hyps and hyps[0].score < current - SWITCH_MARGIN:
                switched = hyps[0]
            self.unreachable_frames = 0
        if switched is None:
            other = self.search.other_branch(wrist, cues, self.since_acquired)
            if other is not None:
                switched = PalmHypothesis(0.0, other, cues.palm_uv_px, cues.radius_px[:3])
        if switched is None:
            return steadied_wrist(self.camera, self.model.markers_hand_m, cues.palm_uv_px, wrist, pred.wrist,
                                  self.wrist_prior), cues, q_pred
        if rotation_angle_deg(switched.pose.rotation, wrist.rotation) < SAME_POSE_DEG:
            # The same pose, refined apart: a correction, not a new hypothesis; the history (and
            # with it the prediction that picks the P3P branch on the next frames) is kept.
            return switched.pose, self._adopt(cues, switched), q_pred
        self.smoother.reset()
        self.since_acquired = 0
        self.search.reset()
        return switched.pose, self._adopt(cues, switched), None

    # -------------------------------------------------------------- fingers
    def _fit_fingers(self, R: np.ndarray, t: np.ndarray, rays: np.ndarray, seen: np.ndarray,
                     q_pred: np.ndarray | None, directions: np.ndarray | None = None,
                     sizes: tuple[np.ndarray, np.ndarray] | None = None
                     ) -> tuple[FingerFit, np.ndarray, np.ndarray]:
        """index..little, and the mean and standard deviation (4,) of each seen tip's distance along
        its line of sight.

        Over the abductions of :meth:`FingerSolver.family_grid` (the even grid, the prediction and
        abductions spread in depth along each line of sight), by the paper's rule with the
        prediction term (:meth:`FingerSolver.rule_score`), plus, for the
        fingers whose attachment direction was seen (``directions`` (4,), NaN where not), the
        agreement of each candidate's image direction from tip to distal joint with it
        (:mod:`handposture.finger_direction`), and for the tips seen whole (``sizes``: measured
        radius and line-of-sight gain (4,) each, :meth:`TipSizeTerm.inputs`) the agreement of each
        candidate's distance with the tip's apparent size (:mod:`handposture.tip_size`, once its
        scale is calibrated; each such tip adds a calibration sample at the candidate the score
        without the size chooses); or by the filter over the families in time
        (:mod:`handposture.finger_filter`), restarted after an acquisition or a switch. The spread is
        over the reachable candidates of the family, weighted by the direction's likelihood where it
        was seen (the rule is a choice, not a likelihood: it does not narrow it).
        """
        observed = directions is not None and bool(np.any(np.isfinite(directions) & seen))
        origin = -(R.T @ t)
        dirs = np.where(seen[:, None], rays, np.array([0.0, 0.0, 1.0])) @ R
        if self.family is not None:  # the filter's states are the fixed grid
            grid = self.fingers.q0_grid
        else:
            grid = self.fingers.family_grid(origin, dirs, None if q_pred is None else q_pred[:, 0])
        cand, margin, lam = self.fingers.evaluate(origin, dirs, grid)
        loglik = (family_direction_scores(self.model, self.camera, R, t, cand, directions, seen) if observed
                  else np.zeros(lam.shape))
        if self.family is not None:  # its states are the fixed grid, fit_scored's default
            if q_pred is None:
                self.family.reset()
            score, fit_grid = self.family.update(cand, margin, seen), None
        else:
            score, fit_grid = self.fingers.rule_score(grid, cand, margin, q_pred), grid
        size_ll = self.size.family_scores(lam, sizes, seen, score + loglik, margin)
        if size_ll is not None:
            loglik = loglik + size_ll
        mean, sigma = np.array([weighted_moments(lam[i], seen[i] & (margin[i] >= 0), loglik[i])
                                for i in range(4)]).T
        return self.fingers.fit_scored(R, t, rays, seen, score + loglik, q_pred, fit_grid), mean, sigma

    def _thumb_score(self, R: np.ndarray, t: np.ndarray, direction: float, measured: float, gain: float):
        """The thumb's candidate score ``q (S, 3) -> log L (S,)``: its attachment direction's and its
        apparent size's terms where each is known; None when neither is."""
        size = self.size.point_loglik(measured, gain) if self.tip_size else None
        if not math.isfinite(direction) and size is None:
            return None
        thumb = self.model.fingers[0]

        def score(q: np.ndarray) -> np.ndarray:
            out = (candidate_direction_loglik(thumb, self.camera, q, R, t, direction)
                   if math.isfinite(direction) else 0.0)
            if size is not None:
                out = out + size(np.linalg.norm(finger_points_hand(thumb, q)[:, 3] @ R.T + t, axis=1))
            return np.asarray(out, float) * np.ones(len(q))
        return score

    def _fit_thumb(self, image_bgr, cues: CueSet, cue_pred, R, t, ray, q_pred, size=(math.nan, math.nan)):
        """The thumb (:class:`ThumbSolver`): along its line of sight by the attachment direction when
        it is seen and by its apparent size (``size``: measured radius and gain) when it is measured
        (as the fingers, :meth:`_fit_fingers`), else where the predicted plane meets it."""
        direction = self._attachment_directions(image_bgr, cues, cue_pred, fingers=(0,))[0] \
            if self.directions else math.nan
        score = self._thumb_score(R, t, direction, *size)
        if score is None:
            fit = self.thumb.fit(R, t, ray, q_pred)
            mean, sigma = self.thumb.depth_moments(R, t, ray, q_pred)
            return replace(fit, depth_sigma_m=sigma, depth_mean_m=mean)
        return self.thumb.fit_scored(R, t, ray, score, q_pred)

    def _attachment_directions(self, image_bgr: np.ndarray, cues: CueSet,
                               cue_pred: CuePrediction | None, fingers=(1, 2, 3, 4)) -> np.ndarray:
        """Observed attachment directions of ``fingers`` (NaN where not measurable)."""
        pred_radius = None if cue_pred is None else cue_pred.radius_px
        return observed_directions(image_bgr, cues.uv_px, cues.radius_px, cues.seen, pred_radius,
                                   self.model.phalanx_radius_m / self.model.tip_radius_m,
                                   self.cues.detector.colors.dark_value, fingers)

    # -------------------------------------------------------------- main
    def lost(self, frame: int, time_s: float, reason: str, cues: CueSet | None = None) -> TrackFrame:
        """An ``ok: false`` frame; drops the history after :data:`LOST_RESET_FRAMES` such frames."""
        self.lost_frames += 1
        if self.lost_frames >= LOST_RESET_FRAMES:
            self.previous = None
            self.smoother.reset()
        kw = {}
        if cues is not None:
            kw = {"palm_cues_px": cues.palm_uv_px, "tip_cues_px": cues.tip_uv_px}
        return TrackFrame(frame=frame, time_s=time_s, ok=False, reason=reason, **kw)

    def settle(self) -> None:
        """Do the work a ``track(..., defer=True)`` left: the colour model's re-estimation on that
        confident frame (needed from the next frame on; :meth:`track` and :meth:`reset` call it first,
        so the states the frames see are the same either way)."""
        if self._pending_colors is not None:
            args, self._pending_colors = self._pending_colors, None
            self.cues.detector.colors = self.colors.update(*args)

    def track(self, image_bgr: np.ndarray, frame: int, time_s: float, defer: bool = False) -> TrackFrame:
        """Track one frame (BGR uint8, the camera's size) and return its :class:`TrackFrame`.

        With ``defer`` the colour model's update on a confident frame waits for :meth:`settle` (a
        real-time caller uses the record first; ``image_bgr`` must then stay unchanged until then)."""
        self.settle()
        if image_bgr.shape[:2] != (self.camera.height_px, self.camera.width_px):
            raise TrackingError(f"frame {frame} is {image_bgr.shape[1]}x{image_bgr.shape[0]} but the "
                                f"calibration is {self.camera.width_px}x{self.camera.height_px}")
        pred, cue_pred = self._prediction(time_s)
        if pred is None:
            self.cues.lost[:] = np.maximum(self.cues.lost, 1000) if self.previous is None else self.cues.lost
        cues = self.cues.update(image_bgr, cue_pred)
        n_palm = int(cues.palm_seen.sum())
        if n_palm < 3:
            return self.lost(frame, time_s, f"palm dots not found ({n_palm} of 3 seen)", cues)
        warnings: list[str] = []
        self.search.observe(GloveView(image_bgr, self.cues.detector.colors.dark_value))
        try:
            wrist, cues, q_pred = self._wrist(cues, pred)
        except TrackingError as exc:
            return self.lost(frame, time_s, str(exc), cues)
        self.lost_frames = 0
        R, t = wrist.rotation, wrist.translation_m
        seen = cues.tip_seen
        q, along, mean_m, unreachable = self._fit_seen_tips(image_bgr, cues, cue_pred, R, t, q_pred, warnings)
        fitted_cam, _ = self.fk(R, t, q)  # the fit's points: its tips' misses, the occlusion's start
        fitted_tips = fitted_cam[:, 3].copy()
        occluded = self._infer_hidden(q, R, t, seen, warnings, fitted_cam) if not np.all(seen) else []
        if (not unreachable.size and self.since_acquired >= CONFIRM_FRAMES
                and self.search.glove_fraction(wrist) >= CONFIDENT_GLOVE):
            # A confident frame (every seen tip in reach, the palm hypothesis confirmed, the palm on
            # the glove): the scene's exposure and the cue colours are re-estimated on it.
            self._pending_colors = (image_bgr, cues.uv_px, cues.radius_px, cues.seen)
            if not defer:
                self.settle()
        raw = HandPosture(WristPose(R, t), q)
        smoothed = self.smoother.update(raw, time_s)
        out = smoothed if self.smoothing else raw
        self.previous = raw
        fingers_cam, markers_cam = self.fk(out.wrist.rotation, out.wrist.translation_m, out.angles_rad)
        return TrackFrame(frame=frame, time_s=time_s, ok=True, posture=out, points_camera_m=fingers_cam,
                          markers_camera_m=markers_cam, palm_cues_px=cues.palm_uv_px,
                          tip_cues_px=cues.tip_uv_px, occluded=tuple(occluded), warnings=tuple(warnings),
                          tip_sigma_m=tip_sigmas(fingers_cam[:, 3], along, seen,
                                                 cue_misses(fitted_tips, self.search.tip_rays(cues)),
                                                 self.camera.fx),
                          tip_mean_camera_m=(mean_m - t) @ R @ out.wrist.rotation.T + out.wrist.translation_m)

    def _fit_seen_tips(self, image_bgr, cues: CueSet, cue_pred, R, t, q_pred, warnings: list[str]):
        """Angles (5, 3) of the fingers (paper 3.3) and the thumb (3.4) from their seen tip cues (the
        prediction, or rest, elsewhere), each tip's spread along its line of sight (5,), and the
        fingers index..little whose cue was out of reach (indices 0..3); warnings appended."""
        q = self.rest_rad.copy() if q_pred is None else q_pred.copy()
        seen = cues.tip_seen
        rays = self.search.tip_rays(cues)
        directions = self._attachment_directions(image_bgr, cues, cue_pred) if self.directions else None
        sizes = self.size.inputs(cues, rays, float(np.linalg.norm(t))) if self.tip_size else None
        fit, mean, along = self._fit_fingers(R, t, rays[1:], seen[1:], None if q_pred is None else q_pred[1:],
                                             directions,
                                             None if sizes is None else (sizes[0][1:], sizes[1][1:]))
        q[1:] = np.where(seen[1:, None], fit.angles_rad, q[1:])
        unreachable = np.nonzero(seen[1:] & ~fit.reachable)[0]
        for i in unreachable:
            warnings.append(f"{FINGER_NAMES[i + 1]} tip cue out of reach; nearest posture kept")
        self.unreachable_frames = self.unreachable_frames + 1 if unreachable.size else 0
        along, mean = np.concatenate([[math.nan], along]), np.concatenate([[math.nan], mean])
        if seen[0]:
            th = self._fit_thumb(image_bgr, cues, cue_pred, R, t, rays[0], q[0],
                                 (math.nan, math.nan) if sizes is None else (sizes[0][0], sizes[1][0]))
            q[0], along[0], mean[0] = th.q_rad, th.depth_sigma_m, th.depth_mean_m
            if not th.reachable:
                warnings.append(f"thumb tip cue out of reach by {1000 * th.distance_m:.1f} mm")
        mean_camera_m = np.where(seen[:, None] & np.isfinite(mean)[:, None], rays * mean[:, None], np.nan)
        return q, along, mean_camera_m, unreachable

    def _infer_hidden(self, q: np.ndarray, R, t, seen: np.ndarray, warnings: list[str],
                      fingers_cam: np.ndarray) -> list[str]:
        """Paper 3.5: the unseen fingers, nearest first, flexed until the hand model hides their tips
        (``q`` and the points ``fingers_cam`` (5, 4, 3) of its wrist pose updated in place); their
        names, warnings appended where the model does not hide them."""
        occluded = []
        for k in self.occlusion.visibility_order(fingers_cam[:, 3], seen):
            if seen[k]:
                continue
            res = self.occlusion.infer(k, q[k], R, t, fingers_cam)
            if res.flexion_step > 0:  # else the prediction is kept: its points are known
                q[k] = res.q_rad
                fingers_cam[k] = finger_points_hand(self.model.fingers[k], q[k]) @ R.T + t
            occluded.append(FINGER_NAMES[k])
            if not res.hidden:
                warnings.append(f"{FINGER_NAMES[k]} tip not seen but not hidden by the hand model")
        return occluded
