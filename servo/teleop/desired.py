"""From a posture track to the desired gripper trajectory and the desired image features s*(t).

The grasp of each frame is that of :mod:`servo.teleop.grasp`: for each tracked frame, in the glove
camera frame, with thumb tip ``m_T`` and index tip ``m_I``:

* grasp point (the TCP origin): ``p = (m_T + m_I) / 2``;
* closing axis (TCP y, the direction the fingers move along): ``y = (m_I - m_T) / |m_I - m_T|``,
  with the direction of the tips fused over the past frames in the hand frame by their uncertainty
  (:mod:`servo.teleop.tip_fusion`, time constant ``axis_smoothing_s``) rather than each frame's own;
  once the tips come closer than the setup's ``axis_min_gap_m`` the whole grasp pose is held as it
  was when the pinch began to close, and only the aperture follows (a closing pinch has no axis);
* approach axis (TCP z): the palm normal ``Y_hand`` (the wrist rotation's second column, pointing out
  of the palm) made orthogonal to ``y``; ``x = y × z``;
* aperture: the gap between the two tip spheres, ``|m_I - m_T| - 2 r_tip`` plus a margin, scaled by
  the mapping and clamped to the gripper's range, with ``|m_I - m_T|`` the fused tips' distance plus
  the frame's own change from its slow average (the complementary filter of
  :mod:`servo.teleop.tip_fusion`).

Positions go to the robot world by the setup's similarity (glove camera pose, then the master-slave
mapping, :mod:`servo.teleop.mapping`), orientations by its rotation. Frames that are not ok, isolated
outliers and jumps (steps faster than the setup's speed limits) are *bridged*: replaced by a
minimum-jerk blend ``sigma(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5`` between the good samples on either
side (positions linearly in sigma, rotations by slerp in sigma), stretched over the time the step
needs at the speed limit, so the controller is never fed a step. Between frames the trajectory is a
cubic Hermite spline (Catmull-Rom tangents) in position and aperture and a slerp in rotation.

The desired features of a gripper point set (:class:`robots.feature_points.FeaturePointSet`) are the
pixels of its points placed at the desired TCP pose, ``s* = (u_0, v_0, u_1, v_1, ...)``, and their rate
``ds*/dt`` by central differences of the continuous trajectory.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from handposture import so3
from handposture.camera import PinholeCamera
from handposture.model import HandModel
from handposture.posture import rotation_angle_deg
from handposture.so3 import slerp
from handposture.track import TrackFrame
from handposture.values import frozen_array

from ..errors import DesiredTrajectoryError
from .grasp import GraspSample, grasp_sample_from_hand, hand_grasp, hold_closing_axis, smooth_hand_grasps
from .mapping import ServoSetup
from .tip_fusion import fused_tips_and_gaps, with_fused_tips

#: Labels of where each desired sample came from.
SOURCES = ("tracked", "bridged", "held")

#: Longest track (last time minus first) made into a trajectory unless told otherwise, seconds.
MAX_TRACK_DURATION_S = 3600.0

#: Largest median interval between frames, seconds: a slower track is most likely in milliseconds.
MAX_MEDIAN_FRAME_INTERVAL_S = 1.0

#: Shortest stretch of consecutive frames with a usable hand posture that a track must hold,
#: seconds: a hand seen only in glimpses (the back of the hand edge-on to the glove camera, where
#: three dots no longer fix the palm) gives a trajectory bridged across guesses. On grasp trials
#: 0-99 every success held the hand for 2 s at a stretch or more; the tracks refused (longest
#: stretch 0.07-0.33 s) all failed anyway, one of them leading a point out of the field of view.
MIN_TRACKED_RUN_S = 0.5

#: Times sampled at once by :meth:`DesiredTrajectory.sample` (bounds its temporaries).
SAMPLE_CHUNK = 4096

#: What to tell the user when a track's timing is refused.
_TIMING_HINT = "check its 'time' fields (seconds), or pass --allow-long-track if the track is right"


def check_track_timing(times_s: np.ndarray, max_duration_s: float | None = MAX_TRACK_DURATION_S,
                       max_median_interval_s: float | None = MAX_MEDIAN_FRAME_INTERVAL_S,
                       frame_numbers: Sequence[int] | None = None) -> None:
    """Refuse a track whose frame times span more than ``max_duration_s`` or whose median frame
    interval exceeds ``max_median_interval_s`` (``None`` skips a check). ``frame_numbers`` name the
    frames in the message (default: their indices).

    Raises
    ------
    DesiredTrajectoryError
        Naming the duration (and the largest jump between frames) or the median interval.
    """
    times = np.asarray(times_s, dtype=float)
    if times.size < 2:
        return
    steps = np.diff(times)
    duration = float(times[-1] - times[0])
    if max_duration_s is not None and duration > max_duration_s:
        k = int(np.argmax(steps))
        a, b = (k, k + 1) if frame_numbers is None else (frame_numbers[k], frame_numbers[k + 1])
        raise DesiredTrajectoryError(
            f"the track spans {duration:.6g} s, more than the {max_duration_s:g} s limit (the largest "
            f"step is {steps[k]:.6g} s, between frames {a} and {b}); {_TIMING_HINT}")
    median = float(np.median(steps))
    if max_median_interval_s is not None and median > max_median_interval_s:
        raise DesiredTrajectoryError(
            f"the track's median frame interval is {median:.6g} s (under {1 / median:.3g} frames per "
            f"second): its times look like milliseconds, not seconds; {_TIMING_HINT}")


def min_jerk(tau: np.ndarray) -> np.ndarray:
    """``sigma(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5`` on [0, 1]; zero speed and acceleration at the ends."""
    tau = np.clip(np.asarray(tau, dtype=float), 0.0, 1.0)
    return tau**3 * (10 + tau * (-15 + 6 * tau))


@dataclass(frozen=True)
class DesiredTrajectory:
    """Desired TCP poses and apertures at the frame times of a track, with their provenance.

    Attributes
    ----------
    times_s:
        Shape (N,), increasing.
    positions_m:
        TCP origins in the robot world, (N, 3).
    rotations:
        TCP axes in the robot world, (N, 3, 3).
    apertures_m:
        Gripper apertures, (N,).
    sources:
        Per sample, one of :data:`SOURCES`.
    """

    times_s: np.ndarray
    positions_m: np.ndarray
    rotations: np.ndarray
    apertures_m: np.ndarray
    sources: tuple[str, ...]

    def __post_init__(self):
        n = np.shape(self.times_s)[0] if np.ndim(self.times_s) == 1 else -1
        shapes = {"times_s": (n,), "positions_m": (n, 3), "rotations": (n, 3, 3), "apertures_m": (n,)}
        for name, shape in shapes.items():
            value = frozen_array(getattr(self, name))
            if value.shape != shape or n < 1:
                raise DesiredTrajectoryError(f"{name} must have shape {shape}, got {value.shape}")
            object.__setattr__(self, name, value)
        if len(self.sources) != n or any(s not in SOURCES for s in self.sources):
            raise DesiredTrajectoryError(f"sources must be {n} labels among {SOURCES}")
        if n > 1 and np.any(np.diff(self.times_s) <= 0):
            raise DesiredTrajectoryError("times_s must increase strictly")

    @property
    def duration_s(self) -> float:
        return float(self.times_s[-1] - self.times_s[0])

    def sample(self, times_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """TCP poses (M, 4, 4) and apertures (M,) at times (M,), clamped to the trajectory's span.

        Cubic Hermite with Catmull-Rom tangents in position and aperture, slerp in rotation.
        """
        t = np.clip(np.atleast_1d(np.asarray(times_s, dtype=float)), self.times_s[0], self.times_s[-1])
        T = np.empty((t.size, 4, 4))
        T[:] = np.eye(4)
        apertures = np.empty(t.size)
        if self.times_s.size == 1:
            T[:, :3, :3] = self.rotations[0]
            T[:, :3, 3] = self.positions_m[0]
            apertures[:] = self.apertures_m[0]
            return T, apertures
        values = np.column_stack([self.positions_m, self.apertures_m])  # (N, 4)
        # Catmull-Rom tangents (one-sided at the ends), per unit time.
        tangents = np.gradient(values, self.times_s, axis=0)
        steps = so3.log(np.swapaxes(self.rotations[:-1], -1, -2) @ self.rotations[1:])  # (N - 1, 3)
        for start in range(0, t.size, SAMPLE_CHUNK):
            part = slice(start, start + SAMPLE_CHUNK)
            T[part, :3, :3], T[part, :3, 3], apertures[part] = self._sample_chunk(t[part], values, tangents,
                                                                                  steps)
        return T, apertures

    def _sample_chunk(self, t: np.ndarray, values: np.ndarray, tangents: np.ndarray,
                      steps: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Rotations (M, 3, 3), positions (M, 3) and apertures (M,) at clamped times ``t`` (M,).

        ``steps`` (N - 1, 3) are the knot intervals' rotation vectors ``log(R_k^T R_{k+1})``.
        """
        n = self.times_s.size
        k = np.clip(np.searchsorted(self.times_s, t, side="right") - 1, 0, n - 2)
        t0, t1 = self.times_s[k], self.times_s[k + 1]
        h = t1 - t0
        tau = (t - t0) / h
        h00 = 2 * tau**3 - 3 * tau**2 + 1
        h10 = tau**3 - 2 * tau**2 + tau
        h01 = -2 * tau**3 + 3 * tau**2
        h11 = tau**3 - tau**2
        out = (h00[:, None] * values[k] + (h10 * h)[:, None] * tangents[k]
               + h01[:, None] * values[k + 1] + (h11 * h)[:, None] * tangents[k + 1])
        # slerp between knots k and k + 1, R_k exp(tau log(R_k^T R_{k+1})), one log per knot interval.
        rotations = self.rotations[k] @ so3.exp(tau[:, None] * steps[k])
        # The cubic may overshoot between knots: the aperture stays within the knots' range.
        return rotations, out[:, :3], np.clip(out[:, 3], self.apertures_m.min(), self.apertures_m.max())


def _step_too_fast(a: GraspSample, b: GraspSample, dt: float, setup: ServoSetup) -> bool:
    dp = float(np.linalg.norm(b.position_m - a.position_m))
    dth = float(np.radians(rotation_angle_deg(a.rotation, b.rotation)))
    return dp > setup.max_speed_m_s * dt + 1e-9 or dth > setup.max_angular_speed_rad_s * dt + 1e-9


def _blend_time(a: GraspSample, b: GraspSample, setup: ServoSetup) -> float:
    """Time a minimum-jerk blend from a to b needs at the speed limits (its peak speed is 15/8 the mean)."""
    dp = float(np.linalg.norm(b.position_m - a.position_m))
    dth = float(np.radians(rotation_angle_deg(a.rotation, b.rotation)))
    return 1.875 * max(dp / setup.max_speed_m_s, dth / setup.max_angular_speed_rad_s)


def desired_from_track(frames: Sequence[TrackFrame], model: HandModel, setup: ServoSetup,
                       aperture_range_m: tuple[float, float],
                       hand_camera: PinholeCamera | None = None, confirm: int = 3,
                       check_timing: bool = True) -> DesiredTrajectory:
    """The desired gripper trajectory of a posture track (see the module docstring).

    Parameters
    ----------
    frames:
        The track, in frame order.
    aperture_range_m:
        The gripper's ``(min, max)`` aperture.
    hand_camera:
        The glove camera; its ``camera_pose`` (if any) places it in the operator's world, otherwise
        the setup's default pose is used.
    confirm:
        A fast step is a jump to a new place when the next ``confirm`` tracked samples stay there;
        otherwise the fast samples are outliers, dropped and bridged.
    check_timing:
        Refuse a track longer than :data:`MAX_TRACK_DURATION_S` or with a median frame interval above
        :data:`MAX_MEDIAN_FRAME_INTERVAL_S` (:func:`check_track_timing`).

    Raises
    ------
    DesiredTrajectoryError
        If the track has no frame with a usable posture, or its timing is refused.
    """
    times = _frame_times(frames, check_timing)
    mapping = setup.transform_handcam_to_robot(hand_camera)
    grasps = [hand_grasp(f) for f in frames]
    if setup.axis_smoothing_s > 0:
        grasps = with_fused_tips(grasps, *fused_tips_and_gaps(frames, times, setup.axis_smoothing_s,
                                                              setup.max_angular_speed_rad_s))
    grasps = hold_closing_axis(grasps, setup.axis_min_gap_m, times, average_s=setup.hand_smoothing_s)
    grasps = smooth_hand_grasps(times, grasps, setup.hand_smoothing_s)
    samples = [None if g is None else grasp_sample_from_hand(g, model, setup, mapping, aperture_range_m)
               for g in grasps]
    good = [i for i, s in enumerate(samples) if s is not None]
    if not good:
        reasons = sorted({f.reason or "no thumb/index tips" for f in frames})
        raise DesiredTrajectoryError(
            f"no frame of the track has a usable hand posture ({len(frames)} frames; reasons: "
            f"{'; '.join(reasons[:3])}); check the video, calibration and hand model")
    check_tracked_run(times, [s is not None for s in samples])
    accepted, bridge_until = _accept_samples(samples, good, times, setup, confirm)
    return _fill_frames(samples, accepted, bridge_until, times, setup)


def check_tracked_run(times_s: np.ndarray, usable: Sequence[bool],
                      min_run_s: float = MIN_TRACKED_RUN_S) -> None:
    """Refuse a track whose longest stretch of consecutive usable frames is shorter than ``min_run_s``
    (its duration ``t_last - t_first``, plus one median frame interval for the frames' own span).

    Raises
    ------
    DesiredTrajectoryError
        Naming the longest stretch, the usable frames and what to check.
    """
    t = np.asarray(times_s, dtype=float)
    frame_s = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    best, start = 0.0, None
    for i, ok in enumerate(usable):
        if ok:
            start = i if start is None else start
            best = max(best, float(t[i] - t[start]) + frame_s)
        else:
            start = None
    if best + 1e-9 < min_run_s:
        raise DesiredTrajectoryError(
            f"the hand is tracked for at most {best:.2f} s at a stretch ({sum(map(bool, usable))} of "
            f"{len(usable)} frames usable), under the {min_run_s:g} s a grasp needs; check that the "
            f"glove camera sees the back of the hand (the three dots), and the lighting")


def _frame_times(frames: Sequence[TrackFrame], check_timing: bool) -> np.ndarray:
    """The frames' times (a frame without one at 30 fps), checked to increase (and, with
    ``check_timing``, by :func:`check_track_timing`)."""
    if not frames:
        raise DesiredTrajectoryError("the track is empty; track a glove video first (handservo track)")
    times = np.array([f.time_s if np.isfinite(f.time_s) else f.frame / 30.0 for f in frames])
    if np.any(np.diff(times) <= 0):
        raise DesiredTrajectoryError("frame times of the track do not increase; check its 'time' fields")
    if check_timing:
        check_track_timing(times, frame_numbers=[f.frame for f in frames])
    return times


def _accept_samples(samples: list[GraspSample | None], good: list[int], times: np.ndarray,
                    setup: ServoSetup, confirm: int) -> tuple[list[int], dict[int, int]]:
    """Step 1: outliers and jumps, by the speed limits against the last accepted sample.

    Between two consecutive frames the step's mean speed is checked; across a gap, the minimum-jerk
    blend that will bridge it (its peak speed is 15/8 its mean) must keep under the limits. A fast step
    is a jump when the next ``confirm`` good samples stay there, else the fast samples are outliers.

    Returns
    -------
    accepted, bridge_until:
        The indices of the accepted samples, in order, and for each accepted sample reached by a jump,
        the sample its blend starts from.
    """
    def too_fast(a: int, b: int) -> bool:
        if b == a + 1:
            return _step_too_fast(samples[a], samples[b], times[b] - times[a], setup)
        return _blend_time(samples[a], samples[b], setup) > times[b] - times[a] + 1e-12

    accepted = [good[0]]
    bridge_until = {}  # accepted sample after a jump -> the sample the blend starts from
    k = 1
    while k < len(good):
        i, last = good[k], accepted[-1]
        if not too_fast(last, i):
            accepted.append(i)
            k += 1
            continue
        # Fast step: outliers if the following samples come back, a jump if they stay.
        back = [j for j in good[k + 1:k + 1 + confirm] if not too_fast(last, j)]
        if back:
            k = good.index(back[0])  # drop the outliers before the return
            continue
        # A jump: blend from `last` to the first sample far enough in time for the blend to keep
        # under the limits (at the end of the track, the last sample).
        later = [j for j in good[k:]
                 if times[j] - times[last] >= _blend_time(samples[last], samples[j], setup)]
        target = later[0] if later else good[-1]
        bridge_until[target] = last
        accepted.append(target)
        k = good.index(target) + 1
    return accepted, bridge_until


def _fill_frames(samples: list[GraspSample | None], accepted: list[int], bridge_until: dict[int, int],
                 times: np.ndarray, setup: ServoSetup) -> DesiredTrajectory:
    """Step 2: every frame filled: accepted samples as tracked, gaps bridged by a minimum-jerk blend (or
    held, at the ends and before the blend of a long gap)."""
    n = len(samples)
    pos = np.zeros((n, 3))
    rot = np.zeros((n, 3, 3))
    ap = np.zeros(n)
    src = ["held"] * n
    for i in accepted:
        sample = samples[i]
        pos[i], rot[i], ap[i], src[i] = sample.position_m, sample.rotation, sample.aperture_m, "tracked"
    first, last = accepted[0], accepted[-1]
    pos[:first], rot[:first], ap[:first] = pos[first], rot[first], ap[first]
    pos[last + 1:], rot[last + 1:], ap[last + 1:] = pos[last], rot[last], ap[last]
    for a, b in zip(accepted[:-1], accepted[1:], strict=True):
        if b == a + 1:
            continue
        inner = np.arange(a + 1, b)
        tau, label = _gap_blend(samples[a], samples[b], times, a, b, inner, bridge_until.get(b) == a, setup)
        sigma = min_jerk(tau)
        pos[inner] = pos[a] + sigma[:, None] * (pos[b] - pos[a])
        rot[inner] = slerp(rot[a], rot[b], sigma)
        ap[inner] = ap[a] + sigma * (ap[b] - ap[a])
        for j, lab in zip(inner, label, strict=True):
            src[j] = str(lab)
    return DesiredTrajectory(times, pos, rot, ap, tuple(src))


def _gap_blend(sample_a: GraspSample, sample_b: GraspSample, times: np.ndarray, a: int, b: int,
               inner: np.ndarray, is_jump: bool, setup: ServoSetup) -> tuple[np.ndarray, np.ndarray]:
    """Blend parameters ``tau`` in [0, 1] and source labels of the frames ``inner`` between accepted
    samples ``a`` and ``b``: across the whole gap, or, for a gap longer than ``max_gap_s`` that is not a
    jump, held and then blended over the last ``max_gap_s`` (or the longer time the blend needs to keep
    under the speed limits)."""
    gap = times[b] - times[a]
    if gap > setup.max_gap_s and not is_jump:
        duration = min(gap, max(setup.max_gap_s, _blend_time(sample_a, sample_b, setup)))
        start = times[b] - duration
        tau = np.clip((times[inner] - start) / max(duration, 1e-9), 0, 1)
        return tau, np.where(times[inner] < start, "held", "bridged")
    return (times[inner] - times[a]) / gap, np.full(inner.size, "bridged")
