"""The grasp a tracked hand shows: grasp point, closing axis, approach and aperture.

For each tracked frame, in the glove camera frame, with thumb tip ``m_T`` and index tip ``m_I``:

* grasp point (the TCP origin): ``p = (m_T + m_I) / 2``;
* closing axis (TCP y, the direction the fingers move along): ``y = (m_I - m_T) / |m_I - m_T|``;
  once the tips come closer than the setup's ``axis_min_gap_m`` the whole grasp pose is held as it
  was when the pinch began to close, and only the aperture follows (a closing pinch has no axis,
  :func:`hold_closing_axis`);
* approach axis (TCP z): the palm normal ``Y_hand`` (the wrist rotation's second column, pointing out
  of the palm) made orthogonal to ``y``; ``x = y × z``;
* aperture: the gap between the two tip spheres, ``|m_I - m_T| - 2 r_tip`` plus a margin, scaled by
  the mapping and clamped to the gripper's range.

The thumb-index geometry is smoothed in the hand frame (:func:`smooth_hand_grasps`); positions go to
the robot world by the setup's similarity (:mod:`servo.teleop.mapping`), orientations by its rotation
(:func:`grasp_sample_from_hand`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from handposture.model import HandModel
from handposture.track import TrackFrame

from .mapping import ServoSetup


@dataclass(frozen=True)
class GraspSample:
    """The desired gripper state made from one tracked frame (robot world frame).

    Attributes
    ----------
    position_m:
        TCP origin (3,).
    rotation:
        TCP axes as columns (3, 3): x, y (closing), z (approach).
    aperture_m:
        Commanded gripper aperture (clamped to the gripper's range).
    """

    position_m: np.ndarray
    rotation: np.ndarray
    aperture_m: float


def grasp_frame(thumb_tip_m: np.ndarray, index_tip_m: np.ndarray,
                palm_normal: np.ndarray) -> tuple[np.ndarray, np.ndarray, float] | None:
    """Grasp point, TCP axes and tip distance from the thumb and index tips and the palm normal.

    All in one frame (the glove camera's, or the hand's). Returns ``(point (3,), rotation (3, 3)
    with columns x, y = closing axis, z = approach, distance_m)``, or None when the tips coincide or
    the palm normal is parallel to the closing axis.
    """
    gap = np.asarray(index_tip_m, dtype=float) - np.asarray(thumb_tip_m, dtype=float)
    dist = float(np.linalg.norm(gap))
    if not np.isfinite(dist) or dist < 1e-6:
        return None
    y = gap / dist
    z = palm_normal - np.dot(palm_normal, y) * y
    if np.linalg.norm(z) < 1e-6:
        return None
    z = z / np.linalg.norm(z)
    point = (np.asarray(thumb_tip_m) + np.asarray(index_tip_m)) / 2
    return point, np.column_stack([np.cross(y, z), y, z]), dist


@dataclass(frozen=True)
class HandGrasp:
    """The grasp geometry of one tracked frame, in the hand frame, with the wrist pose.

    Attributes
    ----------
    rotation, translation_m:
        Wrist pose in the glove camera (``p_cam = R p_hand + t``).
    point_hand_m:
        Midpoint of the thumb and index tips, hand frame (3,).
    gap_hand_m:
        Vector from the thumb tip to the index tip, hand frame (3,).
    weight:
        1 when both tips were seen, lower when one was inferred (occluded).
    """

    rotation: np.ndarray
    translation_m: np.ndarray
    point_hand_m: np.ndarray
    gap_hand_m: np.ndarray
    weight: float


#: Weight of a frame whose thumb or index tip was inferred rather than seen.
OCCLUDED_WEIGHT = 0.1


def hand_grasp(frame: TrackFrame) -> HandGrasp | None:
    """The :class:`HandGrasp` of a frame, or None when it has no usable posture."""
    if not frame.ok or frame.points_camera_m is None or frame.posture is None:
        return None
    R, t = frame.posture.wrist.rotation, frame.posture.wrist.translation_m
    thumb, index = frame.points_camera_m[0, 3], frame.points_camera_m[1, 3]
    if not np.all(np.isfinite(index - thumb)):
        return None
    weight = OCCLUDED_WEIGHT if ("thumb" in frame.occluded or "index" in frame.occluded) else 1.0
    return HandGrasp(R, t, R.T @ ((thumb + index) / 2 - t), R.T @ (index - thumb), weight)


def smooth_hand_grasps(times_s: np.ndarray, grasps: Sequence[HandGrasp | None],
                       sigma_s: float, axis_sigma_s: float | None = None) -> list[HandGrasp | None]:
    """Smooth the hand-frame grasp geometry over time (the wrist pose is kept as tracked).

    The tracker's wrist pose is accurate, but each fingertip comes from one image cue whose depth
    along the line of sight is ambiguous, so the thumb-index geometry is the noisy part. In the hand
    frame it changes only as the fingers move, so it is replaced by a Gaussian-weighted mean over the
    neighbouring tracked frames (standard deviation ``sigma_s``, cut at 4 sigma; frames with an
    inferred tip count :data:`OCCLUDED_WEIGHT`):
    ``x_i = sum_j w_j g(t_i - t_j) x_j / sum_j w_j g(t_i - t_j)``.
    With ``axis_sigma_s`` the direction of the thumb-index gap (the closing axis) is averaged over
    that longer window instead, the gap keeping the length of the ``sigma_s`` average: the fingers
    hold a pinch's direction while the wrist moves, and each new viewpoint errs along another line
    of sight, so a longer average cancels more of the depth error, while the aperture still follows
    the pinch closely. ``sigma_s = 0`` returns the input.
    """
    if sigma_s <= 0:
        return list(grasps)
    idx = [i for i, g in enumerate(grasps) if g is not None]
    if not idx:
        return list(grasps)
    t = np.asarray(times_s, dtype=float)[idx]
    w0 = np.array([grasps[i].weight for i in idx])
    raw_gaps = np.array([grasps[i].gap_hand_m for i in idx])
    # Points and gaps share the short window's kernel: one pass over both.
    pts, gaps = _windowed_means(t, w0, (np.array([grasps[i].point_hand_m for i in idx]), raw_gaps), sigma_s)
    if axis_sigma_s is not None and axis_sigma_s > sigma_s:
        (axes,) = _windowed_means(t, w0, (raw_gaps,), axis_sigma_s)
        norm = np.linalg.norm(axes, axis=1, keepdims=True)
        gaps = np.where(norm > 1e-9, axes / np.maximum(norm, 1e-12), 0.0) * np.linalg.norm(gaps, axis=1,
                                                                                          keepdims=True)
    out = list(grasps)
    for k, i in enumerate(idx):
        g = grasps[i]
        out[i] = HandGrasp(g.rotation, g.translation_m, pts[k], gaps[k], g.weight)
    return out


def _windowed_means(t: np.ndarray, w0: np.ndarray, arrays: tuple[np.ndarray, ...],
                    sigma_s: float) -> list[np.ndarray]:
    """Gaussian-weighted means of each of ``arrays`` (each (N, d)) at times ``t`` with weights ``w0``,
    the kernel computed once for all of them.

    The kernel is cut at 4 sigma (weights below e^-8 of the centre's), so a long track costs
    O(N w) for a window of w frames, not an N x N matrix.
    """
    lo = np.searchsorted(t, t - 4 * sigma_s, side="left")
    hi = np.searchsorted(t, t + 4 * sigma_s, side="right")
    outs = [np.empty_like(a) for a in arrays]
    for k in range(len(t)):
        w = w0[lo[k]:hi[k]] * np.exp(-0.5 * ((t[lo[k]:hi[k]] - t[k]) / sigma_s) ** 2)
        w /= w.sum()
        for a, out in zip(arrays, outs, strict=True):
            out[k] = w @ a[lo[k]:hi[k]]
    return outs


#: A held pinch (tips closer than ``axis_min_gap_m``) is let go only once the tips have been that far
#: apart again for this long, seconds: a closed pinch's tracked gap spikes above the threshold for a
#: frame or three (a tip cue misplaced in depth), and each spike used to become the new grasp pose
#: (trial 78: the desired orientation turned at up to 290 deg/s after the grasp had closed).
HOLD_RELEASE_S = 0.2

#: How far before the last wide frame of a closing pinch its onset is looked for, seconds: the
#: closing from an open pinch to ``axis_min_gap_m`` (87 -> 40 mm in about 0.2 s in the grasp
#: demonstrations) and a little of the pause before it.
ONSET_WINDOW_S = 0.4


class PinchHold:
    """The closing-axis hold's state: whether each frame's tips count as apart, with the release time.

    A frame is *apart* when its tip gap is at least ``min_gap_m``, except while a pinch is held: a
    narrow frame holds it (when there is a wider frame to hold, ``can_hold``), and a held pinch is
    let go only once the tips have stayed apart for ``release_s``. One state machine for the offline
    :func:`hold_closing_axis` and the live :class:`servo.live.causal_desired.CausalDesiredGrasp`.
    """

    def __init__(self, min_gap_m: float, release_s: float = HOLD_RELEASE_S):
        self.min_gap_m, self.release_s = float(min_gap_m), float(release_s)
        self.held = False
        self._reopened: float | None = None

    def apart(self, gap_m: float, t_s: float, can_hold: bool = True) -> bool:
        """Whether the frame at ``t_s`` with tip gap ``gap_m`` defines the grasp (else it is held)."""
        if gap_m >= self.min_gap_m:
            self._reopened = t_s if self._reopened is None else self._reopened
            if not self.held or t_s - self._reopened >= self.release_s:
                self.held = False
                return True
            return False
        self.held, self._reopened = can_hold, None
        return False


def hold_closing_axis(grasps: Sequence[HandGrasp | None], min_gap_m: float,
                      times_s: Sequence[float] | None = None,
                      release_s: float = HOLD_RELEASE_S,
                      onset_window_s: float = ONSET_WINDOW_S,
                      average_s: float = 0.0) -> list[HandGrasp | None]:
    """Hold the grasp pose of the frame where the pinch began to close.

    As a pinch closes, the thumb and index tips meet and the direction between them stops being a
    grasp axis (with a tracker's centimetre of depth error it can swing by any angle; the fingers
    curl, so even the true direction turns), and the hand turns little. When a frame's tips come
    closer than ``min_gap_m``, the closing began at its *onset*: the frame where the pinch was widest
    in the ``onset_window_s`` before the last frame that counted as apart (:func:`closing_onset`).
    From the onset until the pinch is let go, every frame keeps the onset's wrist pose and its grasp
    point and axis direction as the apart frames up to the onset give them (:func:`settled_grasp`,
    over ``average_s``), with its own gap length: the gripper closes where the pinch began to close,
    and no closing frame enters the grasp it closes on (the desired trajectory's smoothing, applied
    after the hold, would otherwise carry the closing's swing back to the onset: trial 29 was judged
    22.9 deg off where the onset's axis was 2.2 deg off). Narrow frames before the first wide one
    hold that wide one. Once held, the pinch is let go only when the tips have stayed ``min_gap_m``
    apart for ``release_s`` (frame times ``times_s``; 30 fps without them): the frames before that
    are held too (:class:`PinchHold`).
    """
    out = list(grasps)
    wide = [i for i, g in enumerate(grasps) if g is not None and np.linalg.norm(g.gap_hand_m) >= min_gap_m]
    if not wide or min_gap_m <= 0:
        return out
    t = np.arange(len(grasps)) / 30.0 if times_s is None else np.asarray(times_s, dtype=float)
    hold = PinchHold(min_gap_m, release_s)
    ref, holding = grasps[wide[0]], False  # before the first wide frame: the next one
    apart: list[int] = []  # the frames that counted as apart, in order
    for i, g in enumerate(grasps):
        if g is None:
            continue
        if hold.apart(float(np.linalg.norm(g.gap_hand_m)), float(t[i])):
            apart.append(i)
            holding = False
            continue
        if not holding and apart and apart[-1] < i:  # a pinch closes: held from its onset on
            span = onset_history_s(onset_window_s, average_s)
            recent = [j for j in apart if t[j] >= t[apart[-1]] - span]
            onset, ref = onset_grasp([grasps[j] for j in recent], t[recent], onset_window_s, average_s)
            for j in range(recent[onset] + 1, i):
                out[j] = _held(ref, grasps[j])
        holding = True
        out[i] = _held(ref, g)
    return out


def onset_history_s(onset_window_s: float, average_s: float) -> float:
    """How far before the last apart frame :func:`onset_grasp` reads, seconds: the onset's window
    and the 4 sigma of the average before it."""
    return onset_window_s + 4 * average_s


def onset_grasp(grasps: Sequence[HandGrasp], times_s: np.ndarray, onset_window_s: float,
                average_s: float) -> tuple[int, HandGrasp]:
    """Where a pinch began to close (:func:`closing_onset`, an index into ``grasps``, the frames it
    counted as apart) and the grasp held from there (:func:`settled_grasp`): offline and live alike."""
    onset = closing_onset(grasps, times_s, onset_window_s)
    return onset, settled_grasp(grasps, times_s, onset, average_s)


def settled_grasp(grasps: Sequence[HandGrasp], times_s: np.ndarray, onset: int,
                  average_s: float) -> HandGrasp:
    """The grasp of ``grasps[onset]`` (the frames a pinch counted as apart, in order, at
    ``times_s``) with its grasp point and axis direction averaged over the frames up to it: Gaussian
    weights of standard deviation ``average_s`` on the time before the onset, cut at 4 sigma, times
    each frame's weight; the pinch held still before it closed, and none of the frames after the
    onset enter. Frames without a gap direction are left out; the onset's own grasp when nothing
    is left (or ``average_s <= 0``)."""
    g0 = grasps[onset]
    if average_s <= 0:
        return g0
    idx = [j for j in range(onset + 1) if times_s[j] >= times_s[onset] - 4 * average_s
           and float(np.linalg.norm(grasps[j].gap_hand_m)) > 1e-9]
    w = np.array([grasps[j].weight for j in idx]) * np.exp(
        -0.5 * ((np.asarray(times_s)[idx] - times_s[onset]) / average_s) ** 2)
    if not idx or not w.sum() > 0:
        return g0
    point = w @ np.array([grasps[j].point_hand_m for j in idx]) / w.sum()
    axis = w @ np.array([grasps[j].gap_hand_m / np.linalg.norm(grasps[j].gap_hand_m) for j in idx])
    norm = float(np.linalg.norm(axis))
    if not norm > 1e-9:
        return g0
    return HandGrasp(g0.rotation, g0.translation_m, point, axis / norm * np.linalg.norm(g0.gap_hand_m),
                     g0.weight)


def _held(ref: HandGrasp, g: HandGrasp | None) -> HandGrasp | None:
    """``g`` with the wrist pose, grasp point and axis direction of ``ref`` (its own gap length)."""
    if g is None:
        return None
    direction = ref.gap_hand_m / np.linalg.norm(ref.gap_hand_m)
    return HandGrasp(ref.rotation, ref.translation_m, ref.point_hand_m,
                     direction * np.linalg.norm(g.gap_hand_m), g.weight)


def closing_onset(grasps: Sequence[HandGrasp], times_s: np.ndarray, window_s: float) -> int:
    """Where a pinch began to close, an index into ``grasps`` (the frames it counted as apart, in
    order, at ``times_s``; the last one the last apart frame): of those within ``window_s`` of the
    last, the latest at the widest gap. Widest by the median of each frame's gap length and its two
    neighbours' (mirrored at the window's ends), so that a tip misplaced in one frame is no
    widening; of the frames at that widest median and their neighbours, the latest whose own length
    reaches it (not a dip the median passed over)."""
    n = len(grasps)
    first = next(j for j in range(n) if times_s[j] >= times_s[n - 1] - window_s)
    lengths = np.array([float(np.linalg.norm(g.gap_hand_m)) for g in grasps[first:]])
    if len(lengths) < 3:
        return first + int(len(lengths) - 1 - np.argmax(lengths[::-1]))
    padded = np.concatenate([lengths[1:2], lengths, lengths[-2:-1]])
    median3 = np.median(np.stack([padded[:-2], padded[1:-1], padded[2:]]), axis=0)
    widest = float(median3.max())
    best = len(lengths) - 1 - int(np.argmax(median3[::-1]))
    for j in (best + 1, best, best - 1):
        if 0 <= j < len(lengths) and lengths[j] >= widest:
            return first + j
    return first + best


def grasp_sample_from_hand(grasp: HandGrasp, model: HandModel, setup: ServoSetup,
                           transform_handcam_to_robot: tuple[np.ndarray, np.ndarray],
                           aperture_range_m: tuple[float, float]) -> GraspSample | None:
    """The desired gripper state of a :class:`HandGrasp` (module docstring), or None if degenerate."""
    M, R_map = transform_handcam_to_robot
    R, t = grasp.rotation, grasp.translation_m
    point_cam = R @ grasp.point_hand_m + t
    half = 0.5 * (R @ grasp.gap_hand_m)
    found = grasp_frame(point_cam - half, point_cam + half, R[:, 1])
    if found is None:
        return None
    _, R_cam, dist = found
    position = M[:3, :3] @ point_cam + M[:3, 3]
    aperture = setup.scale * (dist - 2 * model.tip_radius_m + setup.aperture_margin_m)
    aperture = float(np.clip(aperture, aperture_range_m[0], aperture_range_m[1]))
    return GraspSample(position, R_map @ R_cam, aperture)


def grasp_sample(frame: TrackFrame, model: HandModel, setup: ServoSetup,
                 transform_handcam_to_robot: tuple[np.ndarray, np.ndarray],
                 aperture_range_m: tuple[float, float]) -> GraspSample | None:
    """The desired gripper state of one frame (no smoothing), or None when it has no usable posture."""
    grasp = hand_grasp(frame)
    if grasp is None:
        return None
    return grasp_sample_from_hand(grasp, model, setup, transform_handcam_to_robot, aperture_range_m)
