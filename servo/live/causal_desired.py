"""A causal desired-grasp estimator: the live counterpart of :func:`servo.teleop.desired.desired_from_track`.

It gives the same outputs as the offline smoother — the desired TCP pose, the gripper aperture and
their rates — but from the frames seen so far only, updated frame by frame. Per tracked frame ``k``
at time ``t_k``:

1. **Hand-frame grasp geometry** (:func:`servo.teleop.grasp.hand_grasp`): the thumb-index midpoint
   ``g_k`` and gap vector ``d_k`` in the hand frame, where they change only as the fingers move.
   They are replaced by their exponentially weighted mean over the frames seen so far, the causal
   counterpart of the offline Gaussian-weighted mean (time constant ``tau = hand_smoothing_s`` of the
   setup, a frame with an inferred tip weighing :data:`servo.teleop.grasp.OCCLUDED_WEIGHT`):
   ``x_k = sum_{j<=k} w_j e^{-(t_k - t_j) / tau} z_j / sum_{j<=k} w_j e^{-(t_k - t_j) / tau}``.
   Normalised by the weights seen, the first frames do not stand for a long history: the second
   frame already weighs as much as the first (a filter started on its first sample kept a wrong
   first closing axis for seconds).
   Before smoothing, the **closing axis is held** while the tips are closer than ``axis_min_gap_m``
   (the direction the pinch had where it began to close, averaged over the frames before that, with
   the frame's own gap length); offline, :func:`servo.teleop.grasp.hold_closing_axis` holds that
   grasp point and wrist pose too.
2. **Grasp point and closing axis from the fused tips**: as offline
   (:func:`servo.teleop.tip_fusion.fused_grasp`), the grasp point is the midpoint and the gap's
   direction that of the thumb and index tips fused in the hand frame over the frames seen so far,
   weighted by their uncertainty along and across their lines of sight
   (:class:`servo.teleop.tip_fusion.TipFusion`, time constant ``axis_smoothing_s``), the gap's
   length the fused tips' distance plus the frame's change from its slow average (the complementary
   filter of :mod:`servo.teleop.tip_fusion`), then the short average. A pinch is held while the wrist
   moves, and the frames' lines of sight triangulate the tips (without it, the live closing axis swung
   by tens of degrees a second and its image rate drove the arm off the three points' pose).
3. **Grasp pose in the robot world** by the setup's mapping
   (:func:`servo.teleop.grasp.grasp_sample_from_hand`): ``z_k = (p_k, R_k, a_k)``.
4. **Alpha-beta filter** on position, rotation and aperture, with rate states ``(v, ω, ȧ)``:
   prediction ``p̂ = p + v Δt``, ``R̂ = exp([ω Δt]) R``, ``â = a + ȧ Δt``; innovation
   ``r_p = z_p - p̂``, ``r_R = log(z_R R̂^T)``, ``r_a = z_a - â``, each clipped to what the setup's
   speed limits allow in ``Δt`` (a jump is then followed at the limit, an outlier barely moves the
   estimate, as the offline bridging does); update ``p = p̂ + α r_p``, ``v = v + (β / Δt) r_p`` (the
   same for ``R`` with ``exp([α r_R]) R̂`` and for ``a``), rates clipped to the speed limits.
   ``α = 0.5`` and ``β = 2 (2 - α) - 4 sqrt(1 - α)`` (Kalata's relation for a critically tuned
   alpha-beta tracker).

A frame without a usable posture holds the last estimate with zero rate: the arm waits where it is.
Between frames the loop extrapolates the estimate with its rates (:meth:`DesiredState.at`).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from handposture.camera import PinholeCamera
from handposture.model import HandModel
from handposture.track import TrackFrame

from ..teleop.clutch import clutch_pose
from ..teleop.grasp import (
    ONSET_WINDOW_S,
    GraspSample,
    HandGrasp,
    PinchHold,
    grasp_sample_from_hand,
    hand_grasp,
    onset_grasp,
    onset_history_s,
)
from ..teleop.mapping import ServoSetup
from ..teleop.tip_fusion import TipFusion, fused_grasp

#: Alpha of the alpha-beta filter (share of the innovation taken by the value).
ALPHA = 0.5

#: Beta (share of the innovation taken by the rate), Kalata's relation for :data:`ALPHA`.
BETA = 2 * (2 - ALPHA) - 4 * math.sqrt(1 - ALPHA)

#: Aperture rate limit, metres per second (the gripper itself is slower).
MAX_APERTURE_RATE_M_S = 0.5


def _decayed_sum(acc: tuple[np.ndarray, float] | None, elapsed_s: float, tau_s: float, weight: float,
                 value: np.ndarray) -> tuple[np.ndarray, float]:
    """``(S, W)`` of an exponentially weighted mean ``S / W`` after one more sample:
    ``S <- e^{-elapsed / tau} S + w z`` and ``W <- e^{-elapsed / tau} W + w``."""
    if acc is None:
        return weight * value, weight
    decay = math.exp(-elapsed_s / tau_s)
    return decay * acc[0] + weight * value, decay * acc[1] + weight


def _clip_norm(x: np.ndarray, limit: float) -> np.ndarray:
    n = float(np.linalg.norm(x))
    return x if n <= limit or n == 0.0 else x * (limit / n)


@dataclass(frozen=True)
class DesiredState:
    """The desired gripper state at ``time_s`` and its rates (robot world frame).

    Attributes
    ----------
    time_s:
        The clock time the state is of (the capture time of its frame).
    frame:
        The frame index it was updated on.
    transform_tcp_to_world:
        Desired TCP pose (4, 4).
    aperture_m:
        Desired gripper aperture.
    velocity_m_s, angular_velocity_rad_s, aperture_rate_m_s:
        ``ṗ`` (3,), ``ω`` (3,) (world axes, ``Ṙ = [ω]× R``) and ``ȧ``.
    source:
        ``"tracked"`` (updated on this frame) or ``"held"`` (the frame had no usable posture).
    """

    time_s: float
    frame: int
    transform_tcp_to_world: np.ndarray
    aperture_m: float
    velocity_m_s: np.ndarray
    angular_velocity_rad_s: np.ndarray
    aperture_rate_m_s: float
    source: str

    def at(self, t_s: float, horizon_s: float) -> tuple[np.ndarray, float, np.ndarray, np.ndarray, float]:
        """Extrapolated ``(T (4, 4), aperture, v, ω, ȧ)`` at ``t_s``.

        ``τ = clip(t_s - time_s, 0, horizon_s)``; ``p + v τ``, ``exp([ω τ]) R``, ``a + ȧ τ``. Past the
        horizon the state is held with zero rates (a source that stopped does not carry the arm away).
        """
        tau = min(max(t_s - self.time_s, 0.0), horizon_s)
        T = self.transform_tcp_to_world.copy()
        T[:3, 3] += self.velocity_m_s * tau
        T[:3, :3] = pin.exp3(self.angular_velocity_rad_s * tau) @ T[:3, :3]
        aperture = self.aperture_m + self.aperture_rate_m_s * tau
        if t_s - self.time_s >= horizon_s:
            return T, aperture, np.zeros(3), np.zeros(3), 0.0
        return T, aperture, self.velocity_m_s, self.angular_velocity_rad_s, self.aperture_rate_m_s


class CausalDesiredGrasp:
    """The causal estimator of the module docstring.

    Parameters
    ----------
    model, setup:
        Hand model and master-slave setup (mapping, speed limits, smoothing, axis hold).
    aperture_range_m:
        The gripper's ``(min, max)`` aperture.
    hand_camera:
        The glove camera; its ``camera_pose`` (if any) places it, else the setup's default pose.
    anchor:
        With a TCP pose (4, 4), the relative (clutched) mapping of :mod:`servo.teleop.clutch`: the
        first usable frame's grasp is tied to it and only the hand's motion since is applied
        (:func:`servo.teleop.clutch.clutch_pose` on each sample); None: the setup's absolute mapping.
    """

    def __init__(self, model: HandModel, setup: ServoSetup, aperture_range_m: tuple[float, float],
                 hand_camera: PinholeCamera | None = None, anchor: np.ndarray | None = None):
        self.model = model
        self.setup = setup
        self.aperture_range_m = (float(aperture_range_m[0]), float(aperture_range_m[1]))
        self.mapping = setup.transform_handcam_to_robot(hand_camera)
        self.anchor = None if anchor is None else np.array(anchor, dtype=float)
        self._engaged: tuple[np.ndarray, np.ndarray] | None = None  # the clutch's (p_k, R_k)
        self.state: DesiredState | None = None
        self._short: tuple[np.ndarray, float] | None = None  # weighted sums of (point, gap), weights
        self._fusion = (TipFusion(setup.axis_smoothing_s, setup.max_angular_speed_rad_s)
                        if setup.axis_smoothing_s > 0 else None)
        self._wide_direction: np.ndarray | None = None
        self._recent: deque[tuple[float, HandGrasp]] = deque()  # the wide frames of the onset window
        self._hold = PinchHold(setup.axis_min_gap_m)  # the closing-axis hold (see _hold_axis)
        self._t_hand: float | None = None
        self.tracked = 0
        self.held = 0

    def _hold_axis(self, g: HandGrasp, t_s: float) -> np.ndarray:
        """The closing-axis hold on a frame's own gap, before smoothing: below ``axis_min_gap_m`` the
        direction the pinch had when it began to close, with this gap's length, until the tips have
        been that far apart again for :data:`servo.teleop.grasp.HOLD_RELEASE_S` (the same
        :class:`servo.teleop.grasp.PinchHold` as offline). The closing's onset is found among the
        wide frames of the last :data:`servo.teleop.grasp.ONSET_WINDOW_S` and its direction averaged
        over the frames before it as offline (:func:`servo.teleop.grasp.onset_grasp`), where
        :func:`servo.teleop.grasp.hold_closing_axis` also keeps that grasp point and wrist pose (and
        holds the frames between the onset and the first narrow one); live, only the direction is
        held, from the first narrow frame."""
        gap = g.gap_hand_m
        length = float(np.linalg.norm(gap))
        if self.setup.axis_min_gap_m <= 0:
            return gap
        was_held = self._hold.held
        if self._hold.apart(length, t_s, can_hold=bool(self._recent)):
            self._wide_direction = gap / max(length, 1e-12)
            if self._recent and t_s < self._recent[-1][0]:
                self._recent.clear()  # a clock that went back: a new session
            self._recent.append((t_s, g))
            keep = onset_history_s(ONSET_WINDOW_S, self.setup.hand_smoothing_s)
            while self._recent and self._recent[0][0] < t_s - keep:
                self._recent.popleft()
            return gap
        if self._hold.held and not was_held and self._recent:
            times = np.array([t for t, _ in self._recent])
            grasps = [r for _, r in self._recent]
            _, ref = onset_grasp(grasps, times, ONSET_WINDOW_S, self.setup.hand_smoothing_s)
            self._wide_direction = ref.gap_hand_m / np.linalg.norm(ref.gap_hand_m)
        return gap if self._wide_direction is None else self._wide_direction * length

    def _smooth_hand(self, g: HandGrasp, t_s: float, tips: np.ndarray | None = None) -> HandGrasp:
        """Steps 1 and 2: the grasp point and gap of the fused ``tips`` (2, 3)
        (:func:`servo.teleop.tip_fusion.fused_grasp`, as offline), the closing axis held, then the
        exponentially weighted means of the module docstring in the hand frame, the gap's direction
        kept."""
        turned = tips is not None and float(np.linalg.norm(tips[1] - tips[0])) > 1e-9
        g = fused_grasp(g, tips, None if self._fusion is None else self._fusion.slow_gap_m)
        raw_gap = self._hold_axis(g, t_s)
        tau = self.setup.hand_smoothing_s
        if tau <= 0:
            return HandGrasp(g.rotation, g.translation_m, g.point_hand_m.copy(), raw_gap, g.weight)
        elapsed = 0.0 if self._t_hand is None else max(t_s - self._t_hand, 0.0)
        self._t_hand = t_s
        stacked = np.concatenate([g.point_hand_m, raw_gap])
        self._short = _decayed_sum(self._short, elapsed, tau, g.weight, stacked)
        point, gap = np.split(self._short[0] / self._short[1], 2)
        if turned:
            norm = float(np.linalg.norm(raw_gap))
            if norm > 1e-9:
                gap = raw_gap / norm * float(np.linalg.norm(gap))
        return HandGrasp(g.rotation, g.translation_m, point, gap, g.weight)

    def sample(self, frame: TrackFrame, t_s: float) -> GraspSample | None:
        """Steps 1-3 for one frame: its desired gripper state before the alpha-beta filter, or None."""
        tips = None if self._fusion is None else self._fusion.update(frame, t_s)
        g = hand_grasp(frame)
        if g is None:
            return None
        g = self._smooth_hand(g, t_s, tips)
        return self.clutched(grasp_sample_from_hand(g, self.model, self.setup, self.mapping,
                                                    self.aperture_range_m))

    def clutched(self, z: GraspSample | None) -> GraspSample | None:
        """``z`` through the relative mapping when there is an anchor (the clutch engages on the first
        sample it is given), else ``z`` itself."""
        if z is None or self.anchor is None:
            return z
        if self._engaged is None:
            self._engaged = (z.position_m.copy(), z.rotation.copy())
        p, R = clutch_pose(z.position_m, z.rotation, *self._engaged, self.anchor)
        return GraspSample(p, R, z.aperture_m)

    def update(self, frame: TrackFrame, t_s: float) -> DesiredState | None:
        """Take one tracked frame of capture time ``t_s``; returns the new state (None before the first
        usable frame)."""
        z = self.sample(frame, t_s)
        if z is None:
            if self.state is not None:
                self.held += 1
                T, a, _, _, _ = self.state.at(t_s, 0.0)
                self.state = DesiredState(t_s, frame.frame, T, a, np.zeros(3), np.zeros(3), 0.0, "held")
            return self.state
        self.tracked += 1
        if self.state is None:
            T = np.eye(4)
            T[:3, :3], T[:3, 3] = z.rotation, z.position_m
            self.state = DesiredState(t_s, frame.frame, T, z.aperture_m, np.zeros(3), np.zeros(3), 0.0,
                                      "tracked")
            return self.state
        self.state = self._filter(self.state, z, t_s, frame.frame)
        return self.state

    def _filter(self, s: DesiredState, z: GraspSample, t_s: float, index: int) -> DesiredState:
        """Step 4: one alpha-beta update of ``s`` on the sample ``z`` at ``t_s``."""
        dt = max(t_s - s.time_s, 1e-3)
        vmax, wmax = self.setup.max_speed_m_s, self.setup.max_angular_speed_rad_s
        R, p = s.transform_tcp_to_world[:3, :3], s.transform_tcp_to_world[:3, 3]
        p_hat = p + s.velocity_m_s * dt
        R_hat = pin.exp3(s.angular_velocity_rad_s * dt) @ R
        a_hat = s.aperture_m + s.aperture_rate_m_s * dt
        r_p = _clip_norm(z.position_m - p_hat, vmax * dt)
        r_R = _clip_norm(pin.log3(z.rotation @ R_hat.T), wmax * dt)
        r_a = float(np.clip(z.aperture_m - a_hat, -MAX_APERTURE_RATE_M_S * dt, MAX_APERTURE_RATE_M_S * dt))
        T = np.eye(4)
        T[:3, 3] = p_hat + ALPHA * r_p
        T[:3, :3] = pin.exp3(ALPHA * r_R) @ R_hat
        v = _clip_norm(s.velocity_m_s + (BETA / dt) * r_p, vmax)
        w = _clip_norm(s.angular_velocity_rad_s + (BETA / dt) * r_R, wmax)
        a_rate = float(np.clip(s.aperture_rate_m_s + (BETA / dt) * r_a, -MAX_APERTURE_RATE_M_S,
                               MAX_APERTURE_RATE_M_S))
        aperture = float(np.clip(a_hat + ALPHA * r_a, *self.aperture_range_m))
        return DesiredState(t_s, index, T, aperture, v, w, a_rate, "tracked")
