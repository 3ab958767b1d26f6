"""The thumb and index tips fused over time in the hand frame, weighted by their uncertainty.

A tracked tip is well placed across its line of sight and poorly along it (one image cue: the
tracker's ``tip_sigma_m`` gives both standard deviations). Held still in the hand, as a pinch is while
the operator reaches, a tip is seen along another line of sight in each frame as the wrist turns, so
the frames together triangulate it. Per frame ``k`` and tip, with ``x_k`` the tracked tip in the hand
frame (``R_k^T (p_k - t_k)``, ``p_k`` the posture's tip or, for the tips of :data:`MEAN_TIPS`, the mean
of the tracker's distribution along its line of sight), ``d_k`` its line of sight in the hand frame
(``R_k^T p_k / |p_k|``) and ``(s_a, s_c)`` its standard deviations along and across it,

.. math::

    \\Lambda_k = \\frac{d_k d_k^T}{(\\gamma \\max(s_a, c_0))^2}
        + \\frac{I - d_k d_k^T}{\\max(s_c, c_0)^2}, \\qquad
    \\hat x = \\Big(\\sum_k w_k \\Lambda_k\\Big)^{-1} \\sum_k w_k \\Lambda_k x_k,

the information-weighted (least-squares) estimate of a fixed point. ``c_0`` (:data:`ACROSS_FLOOR_M`)
is the error the wrist pose adds across the line of sight in the hand frame, and ``gamma``
(:data:`ALONG_DECORRELATION`) deflates the along information for errors that stay correlated over
many frames. The weights forget the past causally, ``w_k = w_k^0 e^{-(t - t_k) / tau}``
(``w^0`` :data:`servo.teleop.grasp.OCCLUDED_WEIGHT` for a tip the tracker inferred rather than
saw), so the same recursion serves a recorded track and the live loop:
``A <- e^{-dt/tau} A + w^0 Lambda``, ``b <- e^{-dt/tau} b + w^0 Lambda x``, ``x_hat = A^{-1} b``.

The closing axis is the direction from the fused thumb to the fused index tip: the difference of two
depth-ambiguous points is never taken frame by frame. The gap's length (the aperture) is a
complementary filter: its slow part from the fused tips, its fast part (a pinch closing) from the
frames,

.. math::

    L_k = |\\hat x_I - \\hat x_T| + \\big(|g_k| - \\bar L_k\\big), \\qquad
    \\bar L_k = \\frac{\\sum_j w_j |g_j|}{\\sum_j w_j},

with ``g_k`` the frame's own thumb-to-index vector and ``bar L_k`` its average under the fusion's
forgetting weights (:attr:`TipFusion.slow_gap_m`): a held pinch keeps the fused distance, twice as
accurate as a frame's (3.0 against 6.2 mm median at the closing frame of 97 grasp demonstrations),
while a change of the pinch passes at once. The fusion is that of a still point: tips that move in the
hand (a pinch closing) while the wrist turns are "triangulated" anywhere along their lines of sight
(a closed pinch's fused tips 140 mm apart, its frames' 14 mm). So the correction
``|x_I - x_T| - bar L_k`` is bounded by :data:`MAX_GAP_CORRECTION_M` and faded out as the frame's gap
leaves its slow average (by :data:`MOVING_GAP_M`: the pinch is moving), :func:`fused_gap`.
"""

from __future__ import annotations

import math

import numpy as np

from handposture import so3
from handposture.track import TrackFrame

from .grasp import OCCLUDED_WEIGHT, HandGrasp, hand_grasp

#: Turn of the wrist beyond its speed limit's share of a frame interval that still counts as a
#: motion, radians (10 deg: a tracked wrist's own error; wrong P3P branches lie 20-130 deg off).
JUMP_MARGIN_RAD = math.radians(10.0)

#: Least standard deviation across a line of sight in the hand frame: the wrist's rotation error
#: (about half a degree) at the tips' 0.1 m from the wrist, metres.
ACROSS_FLOOR_M = 0.001

#: Factor on the standard deviation along a line of sight in the fusion. A tracked tip's error along
#: its line of sight persists from frame to frame (the same member of the finger's family is chosen
#: again) far longer than its error across it: fitting ``exp(-lag / T)`` to their lag correlations
#: on 97 grasp demonstrations gives ``T`` 0.8-0.9 s along against 0.3-0.4 s across. Counted frame
#: by frame as independent, the along measurements would be trusted 2.1-2.7 times too much (the
#: ratio of the ``T``); their information is divided by 1.5^2 = 2.25 (not applied to a track that
#: states no uncertainty, :data:`DEFAULT_SIGMA_M`). Measured on grasp trials 0-99 (3 points):
#: factors 1, 1.5 and 2 give 57, 61 and 60 % success, closing axes of 7.8, 6.4 and 5.0 deg median,
#: and 2, 3 and 7 trials with a wrong-pose event (a larger factor trusts the triangulation more,
#: whose estimate then swings from frame to frame, and the desired pose with it).
ALONG_DECORRELATION = 1.5

#: Standard deviations (along, across) of a tip whose track states none (a track from another
#: tracker, or the truth), metres.
DEFAULT_SIGMA_M = (0.02, 0.002)

_FINGERS = ("thumb", "index")

#: Largest correction of a frame's gap length by the fused tips, metres: at the closing frame of 97
#: grasp demonstrations ``|x_I - x_T| - bar L`` is within -11.7 and 15.3 mm (5 and 95 %).
MAX_GAP_CORRECTION_M = 0.02

#: A frame's gap this far from its slow average (metres) is a moving pinch: no correction.
MOVING_GAP_M = 0.02

#: The tips (0 thumb, 1 index) fused at their posterior mean along the line of sight (the track's
#: ``tip_mean_camera_m``) rather than at the posture's tip. The posture's thumb is where the predicted
#: plane of motion meets the line of sight (a continuity rule), the index the member of its family
#: the rule and the seen attachment direction pick. On the 60 grasp demonstrations of seeds 0-59 the
#: thumb's error along its line of sight is 8.1 mm median, 41 mm p90 at the posture's tip and 6.1 /
#: 25 mm at the mean, its frame-to-frame correlation 0.58 against 0.39; the index's is 5.7 mm
#: against 7.9 mm at the mean. Grasp trials, 3 points: 61 -> 64 % on seeds 0-99 and 55 -> 59 % on
#: seeds 100-199 (the index's mean as well: 63 % on 0-99).
MEAN_TIPS = (0,)


def tip_information(frame: TrackFrame, finger: int) -> tuple[np.ndarray, np.ndarray] | None:
    """``(x (3,), Lambda (3, 3))``: tip ``finger`` (0 thumb, 1 index) of ``frame`` in the hand frame and
    its information matrix (module docstring); None when the frame has no usable posture."""
    if not frame.ok or frame.points_camera_m is None or frame.posture is None:
        return None
    R, t = frame.posture.wrist.rotation, frame.posture.wrist.translation_m
    p = np.asarray(frame.points_camera_m[finger, 3], float)
    if finger in MEAN_TIPS and frame.tip_mean_camera_m is not None \
            and np.all(np.isfinite(frame.tip_mean_camera_m[finger])):
        p = np.asarray(frame.tip_mean_camera_m[finger], float)
    depth = float(np.linalg.norm(p))
    if not (np.all(np.isfinite(p)) and depth > 0):
        return None
    d = R.T @ (p / depth)
    stated = frame.tip_sigma_m is not None  # else the stand-in values, as they are
    along, across = frame.tip_sigma_m[finger] if stated else DEFAULT_SIGMA_M
    along, across = max(float(along), ACROSS_FLOOR_M), max(float(across), ACROSS_FLOOR_M)
    if stated:
        along *= ALONG_DECORRELATION
    dd = np.outer(d, d)
    return R.T @ (p - t), dd / along ** 2 + (np.eye(3) - dd) / across ** 2


class TipFusion:
    """The causal fusion of the module docstring, for the thumb and the index tip.

    A frame whose wrist turned from the last fused one faster than ``max_angular_speed_rad_s`` allows
    (plus :data:`JUMP_MARGIN_RAD`) is not fused: a wrist pose on the wrong P3P branch for a few
    frames puts both tips tens of millimetres off in the hand frame, with their across-sight
    deviations of a millimetre, and its lines of sight stayed in the fusion for a second (trial 40: a
    wrist 65 deg off for 13 frames of the reach, the closing axis 64 deg off at closing). When
    ``confirm`` frames in a row have turned so, the wrist has moved on: the fusion starts again from
    them.

    Parameters
    ----------
    tau_s:
        Time constant of the forgetting, seconds (> 0).
    max_angular_speed_rad_s:
        Fastest wrist turn taken as a motion (the setup's ``max_angular_speed_deg_s``); infinite:
        every frame is fused.
    confirm:
        Frames in a row beyond it after which the fusion starts again.
    """

    def __init__(self, tau_s: float, max_angular_speed_rad_s: float = math.inf, confirm: int = 3):
        if not (math.isfinite(tau_s) and tau_s > 0):
            raise ValueError(f"tip fusion: tau_s must be positive, got {tau_s}")
        if not max_angular_speed_rad_s > 0:
            raise ValueError(f"tip fusion: max_angular_speed_rad_s must be positive, got "
                             f"{max_angular_speed_rad_s}")
        self.tau_s = float(tau_s)
        self.max_angular_speed_rad_s = float(max_angular_speed_rad_s)
        self.confirm = max(int(confirm), 1)
        self.reset()

    def reset(self) -> None:
        self._A = np.zeros((2, 3, 3))
        self._b = np.zeros((2, 3))
        self._gap = np.zeros(2)  # decayed sums of the frames' own gap lengths and of their weights
        self._t: float | None = None
        self._wrist: tuple[np.ndarray, float] | None = None  # the last fused frame's rotation, time
        self._turned = 0  # frames in a row that turned too fast from it

    def _too_fast(self, frame: TrackFrame, t_s: float) -> bool:
        """Whether ``frame``'s wrist turned from the last fused one faster than the limit (the turn
        ``|log(R_last^T R)|`` over ``max_angular_speed_rad_s dt + JUMP_MARGIN_RAD``); after
        ``confirm`` such frames in a row the fusion starts again and the frame is taken."""
        if not (frame.ok and frame.posture is not None) or not math.isfinite(self.max_angular_speed_rad_s):
            return False
        R = frame.posture.wrist.rotation
        if self._wrist is not None:
            R_last, t_last = self._wrist
            turn = float(so3.angle(R_last, R))
            if turn > self.max_angular_speed_rad_s * max(t_s - t_last, 0.0) + JUMP_MARGIN_RAD:
                self._turned += 1
                if self._turned < self.confirm:
                    return True
                self._A[:], self._b[:], self._gap[:] = 0.0, 0.0, 0.0  # the wrist moved on
        self._turned = 0
        self._wrist = (R, float(t_s))
        return False

    def update(self, frame: TrackFrame, t_s: float) -> np.ndarray | None:
        """Add one frame; returns the fused tips (2, 3) in the hand frame (thumb, index), or None
        while a tip has no information yet. A frame without a usable posture only ages the past; a
        frame whose wrist turned too fast (class docstring) is not fused and gets None."""
        decay = 1.0 if self._t is None else math.exp(-max(t_s - self._t, 0.0) / self.tau_s)
        self._A *= decay
        self._b *= decay
        self._gap *= decay
        self._t = float(t_s)
        if self._too_fast(frame, t_s):
            return None  # the fusion is of another wrist pose than this frame's
        self._add_gap(frame)
        for k, name in enumerate(_FINGERS):
            info = tip_information(frame, k)
            if info is None:
                continue
            x, L = info
            w = OCCLUDED_WEIGHT if name in frame.occluded else 1.0
            self._A[k] += w * L
            self._b[k] += w * (L @ x)
        return self.estimate()

    def _add_gap(self, frame: TrackFrame) -> None:
        """The frame's own thumb-index distance (:func:`servo.teleop.grasp.hand_grasp`'s gap, with its
        weight) into the decayed average (:attr:`slow_gap_m`)."""
        grasp = hand_grasp(frame)
        if grasp is not None:  # the distance in the camera frame, as the posture's points give it
            length = float(np.linalg.norm(frame.points_camera_m[1, 3] - frame.points_camera_m[0, 3]))
            self._gap += grasp.weight * np.array([length, 1.0])

    @property
    def slow_gap_m(self) -> float | None:
        """``bar L``: the frames' own thumb-index distances averaged with the fusion's forgetting
        weights (module docstring), metres; None before a usable frame."""
        return float(self._gap[0] / self._gap[1]) if self._gap[1] > 0 else None

    def estimate(self) -> np.ndarray | None:
        """The fused tips (2, 3), or None while a tip has no information."""
        if not np.all(np.trace(self._A, axis1=1, axis2=2) > 0):
            return None
        return np.linalg.solve(self._A, self._b[..., None])[..., 0]


def fused_tips(frames, times_s: np.ndarray, tau_s: float,
               max_angular_speed_rad_s: float = math.inf) -> list[np.ndarray | None]:
    """The fused thumb and index tips (2, 3) in the hand frame at each frame (causal), None where no
    fusion exists yet or the frame has no usable posture."""
    return fused_tips_and_gaps(frames, times_s, tau_s, max_angular_speed_rad_s)[0]


def fused_tips_and_gaps(frames, times_s: np.ndarray, tau_s: float,
                        max_angular_speed_rad_s: float = math.inf
                        ) -> tuple[list[np.ndarray | None], list[float | None]]:
    """:func:`fused_tips`, and :attr:`TipFusion.slow_gap_m` at each of those frames (None where the
    tips are None); wrist turns beyond ``max_angular_speed_rad_s`` as :class:`TipFusion`."""
    fusion = TipFusion(tau_s, max_angular_speed_rad_s)
    tips_out: list[np.ndarray | None] = []
    gaps_out: list[float | None] = []
    for frame, t in zip(frames, times_s, strict=True):
        tips = fusion.update(frame, float(t))
        usable = frame.ok and frame.posture is not None and frame.points_camera_m is not None
        tips = None if tips is None or not usable else tips
        tips_out.append(tips)
        gaps_out.append(None if tips is None else fusion.slow_gap_m)
    return tips_out, gaps_out


def fused_gap(gap_hand_m: np.ndarray, fused: np.ndarray | None,
              slow_gap_m: float | None = None) -> np.ndarray:
    """The gap ``gap_hand_m`` (3,) turned to the direction of ``fused`` (the fused thumb-to-index
    vector); its length the complementary filter of the module docstring,
    ``max(|gap| + s c, 0)`` with the correction ``c = clip(|fused| - slow_gap_m, +-MAX_GAP_CORRECTION_M)``
    faded out as the pinch moves, ``s = max(1 - ||gap| - slow_gap_m| / MOVING_GAP_M, 0)``, or with no
    ``slow_gap_m`` the frame's own length; ``gap_hand_m`` itself without a fused direction."""
    n = 0.0 if fused is None else float(np.linalg.norm(fused))
    gap = np.asarray(gap_hand_m, float)
    if n < 1e-9:
        return gap
    length = float(np.linalg.norm(gap))
    if slow_gap_m is not None:
        moving = abs(length - float(slow_gap_m)) / MOVING_GAP_M
        correction = float(np.clip(n - float(slow_gap_m), -MAX_GAP_CORRECTION_M, MAX_GAP_CORRECTION_M))
        length = max(length + correction * max(1.0 - moving, 0.0), 0.0)
    return fused / n * length


def fused_grasp(grasp: HandGrasp, tips: np.ndarray | None, slow_gap_m: float | None = None) -> HandGrasp:
    """``grasp`` with its grasp point at the fused tips' midpoint and its gap turned to their
    direction, of the complementary length with ``slow_gap_m`` (:func:`fused_gap`); ``grasp`` itself
    without fused tips."""
    if tips is None:
        return grasp
    return HandGrasp(grasp.rotation, grasp.translation_m, 0.5 * (tips[0] + tips[1]),
                     fused_gap(grasp.gap_hand_m, tips[1] - tips[0], slow_gap_m), grasp.weight)


def with_fused_tips(grasps: list[HandGrasp | None], tips: list[np.ndarray | None],
                    slow_gaps_m: list[float | None] | None = None) -> list[HandGrasp | None]:
    """``grasps`` with the fused tips' point, direction and (with ``slow_gaps_m``) gap length
    (:func:`fused_tips_and_gaps`, :func:`fused_grasp`)."""
    slow = [None] * len(grasps) if slow_gaps_m is None else slow_gaps_m
    return [None if g is None else fused_grasp(g, f, s) for g, f, s in zip(grasps, tips, slow, strict=True)]
