"""The thumb and index tips fused in the hand frame: the recursion against the batch least squares,
triangulation of a still pinch, and the closing axis it gives the desired trajectory."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from handposture import so3
from handposture.posture import HandPosture, WristPose
from handposture.track import TrackFrame
from servo.teleop.demonstration import make_demonstration
from servo.teleop.desired import desired_from_track
from servo.teleop.mapping import load_setup
from servo.teleop.tip_fusion import ACROSS_FLOOR_M, ALONG_DECORRELATION, TipFusion, fused_tips
from tests.test_demonstration import CAM, _grasp


def _frame(k, R, t, tips_hand, sigma, occluded=(), shift_along_m=(0.0, 0.0)):
    """A frame whose thumb and index tips are ``tips_hand`` (2, 3), each moved along its camera line
    of sight by ``shift_along_m``."""
    pts = np.zeros((5, 4, 3))
    pts[:, :, 2] = 0.5
    for i in range(2):
        p = R @ tips_hand[i] + t
        pts[i, 3] = p + shift_along_m[i] * p / np.linalg.norm(p)
    sig = np.full((5, 2), 0.03)
    sig[:2] = sigma
    return TrackFrame(frame=k, time_s=k / 30, ok=True, posture=HandPosture(WristPose(R, t), np.zeros((5, 3))),
                      points_camera_m=pts, tip_sigma_m=sig, occluded=tuple(occluded))


def _information_camera(frame, i):
    """Lambda of tip ``i`` built in the camera frame, then turned into the hand frame (the along
    deviation scaled by the decorrelation factor)."""
    R = frame.posture.wrist.rotation
    p = frame.points_camera_m[i, 3]
    d = p / np.linalg.norm(p)
    a, c = (max(float(s), ACROSS_FLOOR_M) for s in frame.tip_sigma_m[i])
    a *= ALONG_DECORRELATION
    L_cam = np.outer(d, d) / a ** 2 + (np.eye(3) - np.outer(d, d)) / c ** 2
    return R.T @ L_cam @ R


def test_the_recursion_is_the_batch_information_weighted_least_squares():
    rng = np.random.default_rng(7)
    frames = []
    for k in range(20):
        R = so3.exp(rng.normal(0, 0.3, 3))
        t = np.array([0.0, 0.0, 0.6]) + rng.normal(0, 0.05, 3)
        tips = rng.normal(0, 0.05, (2, 3))
        sigma = rng.uniform([0.005, 0.0002], [0.03, 0.003], (2, 2))
        frames.append(_frame(k, R, t, tips, sigma, occluded=("index",) if k % 5 == 2 else ()))
    tau = 0.4
    fusion = TipFusion(tau)
    for k, f in enumerate(frames):
        got = fusion.update(f, f.time_s)
        for i, name in enumerate(("thumb", "index")):
            A, b = np.zeros((3, 3)), np.zeros(3)
            for g in frames[: k + 1]:
                w = math.exp(-(f.time_s - g.time_s) / tau) * (0.1 if name in g.occluded else 1.0)
                R, t = g.posture.wrist.rotation, g.posture.wrist.translation_m
                L = _information_camera(g, i)
                A += w * L
                b += w * L @ (R.T @ (g.points_camera_m[i, 3] - t))
            np.testing.assert_allclose(got[i], np.linalg.solve(A, b), rtol=1e-9, atol=1e-12)


def test_a_still_pinch_seen_from_turning_views_is_triangulated():
    """Each frame's tips are 25 mm too deep along their lines of sight (a biased depth, as a single
    cue gives); the wrist turns by +-15 degrees: fused, the tips land within a few millimetres, where
    their plain mean keeps the whole bias."""
    tips = np.array([[0.02, -0.03, 0.06], [0.09, -0.04, 0.0]])
    fusion, mean = TipFusion(10.0), []
    for k in range(40):
        angle = math.radians(15) * math.sin(2 * math.pi * k / 40)
        R = so3.exp(np.array([0.0, angle, 0.5 * angle])) @ so3.exp(np.array([-1.2, 0.0, 0.0]))
        f = _frame(k, R, np.array([0.0, 0.0, 0.6]), tips, [[0.02, 0.0005]] * 2, shift_along_m=(0.025, 0.025))
        fused = fusion.update(f, f.time_s)
        mean.append([R.T @ (f.points_camera_m[i, 3] - f.posture.wrist.translation_m) for i in range(2)])
    assert np.max(np.linalg.norm(fused - tips, axis=1)) < 0.004
    assert np.min(np.linalg.norm(np.mean(mean, axis=0) - tips, axis=1)) > 0.02


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_desired_closing_axis_and_point_come_from_the_fused_tips(model, seed):
    """A demonstration whose tracked index tip is 25 mm too deep along its line of sight in every
    frame: the desired closing axis before closing is much nearer the true one with the fusion than
    from each frame's own tips (about 19 degrees off), and so is the desired TCP position (the
    midpoint of the fused tips, against that of each frame's, 12 mm off)."""
    setup = load_setup()
    demo = make_demonstration(model, CAM, setup, _grasp(0.5, 0.0), 0.07, np.random.default_rng(seed))
    seq = demo.sequence
    fingers, markers = seq.points_camera(model)
    frames = []
    for i in range(len(seq)):
        pts = fingers[i].copy()
        pts[1, 3] += 0.025 * pts[1, 3] / np.linalg.norm(pts[1, 3])
        sig = np.tile([0.02, 0.0005], (5, 1))
        frames.append(TrackFrame(frame=i, time_s=seq.time_s(i), ok=True, posture=seq.posture(i),
                                 points_camera_m=pts, markers_camera_m=markers[i], tip_sigma_m=sig))
    k = int(np.searchsorted([f.time_s for f in frames], demo.closing_time_s)) - 1
    truth_axis = demo.transform_tcp_to_world[k, :3, 1]

    def errors(s):
        desired = desired_from_track(frames, model, s, (0.0, 0.08), CAM)
        axis = math.degrees(math.acos(min(1.0, abs(float(desired.rotations[k][:, 1] @ truth_axis)))))
        return axis, float(np.linalg.norm(desired.positions_m[k] - demo.transform_tcp_to_world[k, :3, 3]))

    (fused, fused_m), (single, single_m) = errors(setup), errors(replace(setup, axis_smoothing_s=0.0))
    assert single > 3.0
    assert fused < 0.6 * single
    assert single_m > 0.006
    assert fused_m < 0.6 * single_m
    tips = fused_tips(frames, np.array([f.time_s for f in frames]), setup.axis_smoothing_s)
    assert all(t is not None and t.shape == (2, 3) for t in tips)


def test_a_frame_without_posture_only_ages_the_past():
    fusion = TipFusion(0.5)
    assert fusion.update(TrackFrame(frame=0, time_s=0.0, ok=False, reason="lost"), 0.0) is None
    with pytest.raises(ValueError, match="tau_s"):
        TipFusion(0.0)


def test_the_thumb_is_fused_at_its_stated_mean_and_the_index_at_its_posture_tip():
    """A frame stating a posterior mean for both tips: the thumb's information is centred on the mean
    (:data:`MEAN_TIPS`), the index's on the posture's tip; without a mean both use the posture's tip."""
    from servo.teleop.tip_fusion import MEAN_TIPS, tip_information

    assert MEAN_TIPS == (0,)
    R, t = so3.exp(np.array([0.2, -0.4, 0.1])), np.array([0.02, -0.01, 0.55])
    tips = np.array([[0.03, -0.04, 0.08], [0.05, 0.02, 0.09]])
    frame = _frame(0, R, t, tips, np.array([[0.02, 0.0005], [0.02, 0.0005]]))
    mean = np.full((5, 3), np.nan)
    mean[:2] = frame.points_camera_m[:2, 3] * 1.05          # 5 % farther along each line of sight
    with_mean = replace(frame, tip_mean_camera_m=mean)
    x_thumb, _ = tip_information(with_mean, 0)
    x_index, _ = tip_information(with_mean, 1)
    assert np.allclose(x_thumb, R.T @ (mean[0] - t))
    assert np.allclose(x_index, tips[1])
    assert np.allclose(tip_information(frame, 0)[0], tips[0])


def test_the_gap_length_is_the_fused_distance_plus_the_frames_change_from_its_slow_average():
    """The complementary filter: ``slow_gap_m`` is the frames' own distances averaged with the
    fusion's forgetting weights (an occluded tip's frame weighing OCCLUDED_WEIGHT); a held pinch gets
    the fused distance, the correction is bounded and fades as the pinch moves, the length is never
    negative."""
    from servo.teleop.grasp import OCCLUDED_WEIGHT, HandGrasp
    from servo.teleop.tip_fusion import (
        MAX_GAP_CORRECTION_M,
        MOVING_GAP_M,
        fused_gap,
        fused_grasp,
        fused_tips_and_gaps,
    )

    rng = np.random.default_rng(3)
    tau, frames = 0.5, []
    lengths = rng.uniform(0.05, 0.09, 12)
    for k, length in enumerate(lengths):
        R, t = so3.exp(rng.normal(0, 0.3, 3)), np.array([0.0, 0.0, 0.6])
        tips = np.array([[0.0, 0.0, 0.08], [length, 0.0, 0.08]])
        frames.append(_frame(k, R, t, tips, np.array([[0.02, 0.0005], [0.02, 0.0005]]),
                             occluded=("thumb",) if k % 4 == 1 else ()))
    times = np.array([f.time_s for f in frames])
    tips, slow = fused_tips_and_gaps(frames, times, tau)
    w = np.where(np.arange(12) % 4 == 1, OCCLUDED_WEIGHT, 1.0) * np.exp(-(times[-1] - times) / tau)
    assert slow[-1] == pytest.approx(float(w @ lengths / w.sum()), rel=1e-12)
    y = np.array([0.0, 1.0, 0.0])

    def length(frame_m, fused_m, slow_m):
        return float(np.linalg.norm(fused_gap(np.array([frame_m, 0.0, 0.0]), fused_m * y, slow_m)))

    assert length(0.07, 0.08, 0.07) == pytest.approx(0.08)                     # held: the fused one
    far = 0.08 + MAX_GAP_CORRECTION_M + 0.05                                   # bounded correction
    assert length(0.07, far, 0.07) == pytest.approx(0.07 + MAX_GAP_CORRECTION_M)
    moving = 0.25 * MOVING_GAP_M                                                 # a slowly closing pinch
    assert length(0.07 - moving, 0.08, 0.07) == pytest.approx(0.07 - moving + 0.75 * 0.01)
    assert length(0.07 - MOVING_GAP_M, 0.08, 0.07) == pytest.approx(0.07 - MOVING_GAP_M)  # moving: own
    assert length(0.005, 0.001, 0.005 + moving) == 0.0                          # never negative
    assert length(0.05, 0.08, None) == pytest.approx(0.05)                      # no slow average
    assert np.allclose(fused_gap(np.array([0.05, 0.0, 0.0]), 0.08 * y, 0.05), 0.05 * y + 0.02 * y)
    g = HandGrasp(np.eye(3), np.zeros(3), np.zeros(3), np.array([0.07, 0.0, 0.0]), 1.0)
    out = fused_grasp(g, np.array([[0.0, 0.0, 0.0], [0.0, 0.08, 0.0]]), 0.07).gap_hand_m
    assert np.allclose(out, 0.08 * y)


def test_a_wrist_that_turned_too_fast_is_not_fused_until_it_stays():
    """Two frames on a wrist turned 60 deg (a wrong P3P branch: in the hand frame their tips are
    40 mm off) are not fused and get no tips, the fusion of the others is unchanged; three frames in
    a row there (``confirm``) start it again from them; with no speed limit every frame is fused."""
    rng = np.random.default_rng(3)
    tips = np.array([[0.02, -0.03, 0.09], [0.04, -0.01, 0.12]])
    sigma = np.array([[0.01, 0.001], [0.01, 0.001]])
    still = [_frame(k, so3.exp(rng.normal(0, 0.02, 3)), np.array([0.0, 0.0, 0.6]), tips, sigma)
             for k in range(12)]
    turned = so3.exp(np.array([0.0, math.radians(60.0), 0.0]))
    wrong = [_frame(k, turned, np.array([0.0, 0.0, 0.6]), tips + 0.04, sigma) for k in range(12, 14)]
    limit = math.radians(240.0)
    gated, plain, reference = TipFusion(1.0, limit), TipFusion(1.0), TipFusion(1.0, limit)
    for f in still:
        gated.update(f, f.time_s), plain.update(f, f.time_s), reference.update(f, f.time_s)
    for f in wrong:
        assert gated.update(f, f.time_s) is None
        assert plain.update(f, f.time_s) is not None
    after = replace(still[0], frame=14, time_s=14 / 30)
    reference.update(replace(still[0], frame=12, time_s=12 / 30, ok=False), 12 / 30)  # ages only
    np.testing.assert_allclose(gated.update(after, after.time_s), reference.update(after, after.time_s),
                               atol=1e-12)
    assert np.linalg.norm(plain.estimate() - tips) > 0.004  # the plain fusion took the wrong frames
    moved = [_frame(k, turned, np.array([0.0, 0.0, 0.6]), tips, sigma) for k in range(15, 18)]
    assert gated.update(moved[0], moved[0].time_s) is None
    assert gated.update(moved[1], moved[1].time_s) is None
    fresh = TipFusion(1.0, limit)
    last = moved[2]
    np.testing.assert_allclose(gated.update(last, last.time_s), fresh.update(last, last.time_s), atol=1e-12)
