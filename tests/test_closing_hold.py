"""The closing-axis hold (servo.teleop.grasp.hold_closing_axis offline, CausalDesiredGrasp._hold_axis
live): a closed pinch is held through short spikes of its tracked gap and let go when it reopens."""

import numpy as np

from handposture.model import load_hand_model
from servo.live.causal_desired import CausalDesiredGrasp
from servo.teleop.grasp import HOLD_RELEASE_S, HandGrasp, closing_onset, hold_closing_axis, settled_grasp
from servo.teleop.mapping import load_setup

MIN_GAP = 0.04
A, B, C = (np.array(v, float) for v in ([0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]))


def _gaps():
    """Frame gaps at 30 fps: wide along A (5), closed (10), a 2-frame spike along B, closed (5),
    reopened along C for 0.5 s (15)."""
    return ([0.08 * A] * 5 + [0.02 * A] * 10 + [0.09 * B] * 2 + [0.02 * A] * 5 + [0.08 * C] * 15)


def _grasp(gap, k):
    return HandGrasp(np.eye(3), np.array([0.0, 0.0, 0.5 + 0.001 * k]), np.array([0.0, 0.01 * k, 0.0]),
                     gap, 1.0)


def test_a_spike_of_the_closed_pinch_is_held_and_a_reopening_is_let_go():
    gaps = _gaps()
    times = np.arange(len(gaps)) / 30.0
    out = hold_closing_axis([_grasp(g, k) for k, g in enumerate(gaps)], MIN_GAP, times)
    directions = [o.gap_hand_m / np.linalg.norm(o.gap_hand_m) for o in out]
    # The spike (frames 15, 16) keeps the held pose of frame 4 (the last wide frame), with its length.
    for k in (15, 16):
        np.testing.assert_allclose(directions[k], A)
        np.testing.assert_allclose(out[k].translation_m, out[4].translation_m)
        assert np.isclose(np.linalg.norm(out[k].gap_hand_m), 0.09)
    # The reopening (from frame 22) is held until it has lasted HOLD_RELEASE_S, then followed.
    release = 22 + int(np.ceil(HOLD_RELEASE_S * 30.0 - 1e-9))
    for k in range(22, release):
        np.testing.assert_allclose(directions[k], A)
    for k in range(release, len(gaps)):
        np.testing.assert_allclose(directions[k], C)
        np.testing.assert_allclose(out[k].translation_m, [0.0, 0.0, 0.5 + 0.001 * k])
    # Without the release time a spike becomes the new pose (the old behaviour).
    old = hold_closing_axis([_grasp(g, k) for k, g in enumerate(gaps)], MIN_GAP, times, release_s=0.0)
    np.testing.assert_allclose(old[15].gap_hand_m / np.linalg.norm(old[15].gap_hand_m), B)


def test_the_live_hold_holds_the_same_frames():
    setup = load_setup(None)
    est = CausalDesiredGrasp(load_hand_model(), setup, (0.0, 0.08))
    gaps = _gaps()
    scale = setup.axis_min_gap_m / MIN_GAP
    held = [est._hold_axis(_grasp(g * scale, k), k / 30.0) for k, g in enumerate(gaps)]
    directions = [h / np.linalg.norm(h) for h in held]
    release = 22 + int(np.ceil(HOLD_RELEASE_S * 30.0 - 1e-9))
    for k in (15, 16, *range(22, release)):
        np.testing.assert_allclose(directions[k], A)
    for k in range(release, len(gaps)):
        np.testing.assert_allclose(directions[k], C)


def test_a_track_seen_only_in_glimpses_is_refused_with_its_longest_stretch():
    import pytest

    from servo.errors import DesiredTrajectoryError
    from servo.teleop.desired import MIN_TRACKED_RUN_S, check_tracked_run

    times = np.arange(90) / 30.0
    glimpses = [k % 3 == 0 or k % 7 == 0 for k in range(90)]  # runs of 1-2 frames
    with pytest.raises(DesiredTrajectoryError, match=r"at most 0\.0[37] s at a stretch \(\d+ of 90 frames"):
        check_tracked_run(times, glimpses)
    # A run just long enough passes: the frames' own span counts (15 frames at 30 fps = 0.5 s).
    run = [30 <= k < 30 + int(round(MIN_TRACKED_RUN_S * 30)) for k in range(90)]
    check_tracked_run(times, run)
    with pytest.raises(DesiredTrajectoryError):
        check_tracked_run(times, [30 <= k < 30 + int(round(MIN_TRACKED_RUN_S * 30)) - 1 for k in range(90)])


def _swinging_closing():
    """Frame gaps at 30 fps: an open pinch along A with noise in its length (12 frames), then a
    closing whose direction turns from A towards B as it narrows (8 frames, 0.08 -> 0.045 m, still
    wide), then closed (8 frames along B), the wrist moving throughout."""
    rng = np.random.default_rng(0)
    still = [(0.08 + 0.003 * rng.standard_normal()) * A for _ in range(12)]
    closing = []
    for k in range(1, 9):
        a = np.radians(4.0 * k)  # 4 deg a frame
        closing.append((0.08 - 0.0044 * k) * (np.cos(a) * A + np.sin(a) * B))
    return still + closing + [0.02 * B] * 8


def test_the_grasp_is_held_from_the_closing_onset_not_the_last_wide_frame():
    """The frames of a closing pinch that are still wide turn with the curling fingers; the hold takes
    the grasp where the closing began (the widest frame of the onset window, by the median of three)
    and keeps it through them, so no closing frame reaches the grasp it closes on."""
    gaps = _swinging_closing()
    times = np.arange(len(gaps)) / 30.0
    grasps = [_grasp(g, k) for k, g in enumerate(gaps)]
    onset = closing_onset(grasps[:20], times[:20], 0.4)  # frames 0-19 counted as apart
    assert 7 <= onset <= 11  # a still pinch's frame in the 0.4 s window, not 19 (the last wide one)
    out = hold_closing_axis(grasps, MIN_GAP, times)
    for k in range(onset, len(gaps)):
        d = out[k].gap_hand_m / np.linalg.norm(out[k].gap_hand_m)
        np.testing.assert_allclose(d, A, atol=1e-12)
        np.testing.assert_allclose(out[k].translation_m, grasps[onset].translation_m)
        assert np.isclose(np.linalg.norm(out[k].gap_hand_m), np.linalg.norm(gaps[k]))
    for k in range(onset):
        assert out[k] is grasps[k]
    # The live hold takes the same onset direction from the first narrow frame.
    setup = load_setup(None)
    est = CausalDesiredGrasp(load_hand_model(), setup, (0.0, 0.08))
    held = [est._hold_axis(_grasp(g * setup.axis_min_gap_m / MIN_GAP, k), t) for k, (g, t) in
            enumerate(zip(gaps, times, strict=True))]
    for k in range(20, len(gaps)):
        np.testing.assert_allclose(held[k] / np.linalg.norm(held[k]), A, atol=1e-12)


def test_the_settled_grasp_averages_only_the_frames_up_to_the_onset():
    """``settled_grasp``: the onset frame's wrist pose, and the grasp point and axis direction as the
    Gaussian-weighted means (sigma ``average_s``, frame weights) of the frames up to the onset; the
    frames after it do not enter."""
    rng = np.random.default_rng(1)
    times = np.arange(20) / 30.0
    grasps = [HandGrasp(np.eye(3), np.array([0.0, 0.0, 0.5 + 0.01 * k]), rng.normal(0, 0.01, 3),
                        0.08 * (A + rng.normal(0, 0.05, 3)), float(rng.uniform(0.3, 1.0))) for k in range(20)]
    onset, sigma = 12, 0.1
    ref = settled_grasp(grasps, times, onset, sigma)
    before = grasps[:onset + 1]
    lag = times[:onset + 1] - times[onset]
    w = np.array([g.weight for g in before]) * np.exp(-0.5 * (lag / sigma) ** 2)
    point = sum(wi * g.point_hand_m for wi, g in zip(w, before, strict=True)) / w.sum()
    axis = sum(wi * g.gap_hand_m / np.linalg.norm(g.gap_hand_m) for wi, g in zip(w, before, strict=True))
    np.testing.assert_allclose(ref.point_hand_m, point, atol=1e-15)
    np.testing.assert_allclose(ref.gap_hand_m / np.linalg.norm(ref.gap_hand_m), axis / np.linalg.norm(axis))
    assert np.isclose(np.linalg.norm(ref.gap_hand_m), np.linalg.norm(grasps[onset].gap_hand_m))
    np.testing.assert_allclose(ref.translation_m, grasps[onset].translation_m)
    changed = list(grasps)
    changed[onset + 1:] = [HandGrasp(np.eye(3), np.zeros(3), np.ones(3), B, 1.0)] * (19 - onset)
    np.testing.assert_allclose(settled_grasp(changed, times, onset, sigma).point_hand_m, ref.point_hand_m)
    assert settled_grasp(grasps, times, onset, 0.0) is grasps[onset]
    # A frame without a gap direction is left out (not a NaN axis); nothing left: the onset itself.
    empty = list(grasps)
    empty[onset - 1] = HandGrasp(np.eye(3), np.zeros(3), np.zeros(3), np.zeros(3), 1.0)
    assert np.all(np.isfinite(settled_grasp(empty, times, onset, sigma).gap_hand_m))
    weightless = [HandGrasp(g.rotation, g.translation_m, g.point_hand_m, g.gap_hand_m, 0.0) for g in grasps]
    assert settled_grasp(weightless, times, onset, sigma) is weightless[onset]


def test_the_onset_passes_over_a_dip_and_a_spike_at_the_window_end():
    """A frame whose tip was misplaced (its gap 30 mm short, along another direction) is neither the
    onset nor, at the window's start, a widening the median keeps (the window is mirrored at its
    ends, not padded with the end frame itself)."""
    times = np.arange(5) / 30.0
    dip = [_grasp(g, k) for k, g in enumerate([0.08 * A, 0.05 * B, 0.08 * A, 0.06 * A, 0.045 * A])]
    onset = closing_onset(dip, times, 0.4)
    assert onset in (0, 2) and np.allclose(dip[onset].gap_hand_m, 0.08 * A)
    spike = [_grasp(g, k) for k, g in enumerate([0.12 * B, 0.08 * A, 0.08 * A, 0.06 * A, 0.045 * A])]
    assert closing_onset(spike, times, 0.4) == 2


def test_offline_and_live_hold_average_only_the_frames_that_counted_as_apart():
    """Wide along A, a short pinch whose narrow gaps point along B, a reopening past the release
    time (and one empty frame, a closed pinch for a frame), then a closing: the last hold averages the
    apart frames only (as live does), so it is A exactly, offline and live."""
    setup = load_setup(None)
    scale = setup.axis_min_gap_m / MIN_GAP
    gaps = [0.08 * A] * 10 + [0.02 * B] * 6 + [0.08 * A] * 12 + [0.0 * A] + [0.08 * A] * 3 + [0.02 * B] * 5
    times = np.arange(len(gaps)) / 30.0
    grasps = [_grasp(g * scale, k) for k, g in enumerate(gaps)]
    out = hold_closing_axis(grasps, setup.axis_min_gap_m, times, average_s=setup.hand_smoothing_s)
    est = CausalDesiredGrasp(load_hand_model(), setup, (0.0, 0.08))
    live = [est._hold_axis(g, t) for g, t in zip(grasps, times, strict=True)]
    for k in range(len(gaps) - 5, len(gaps)):
        d = out[k].gap_hand_m / np.linalg.norm(out[k].gap_hand_m)
        np.testing.assert_allclose(d, A, atol=1e-12)
        np.testing.assert_allclose(live[k] / np.linalg.norm(live[k]), A, atol=1e-12)
