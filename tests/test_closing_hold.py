"""The closing-axis hold (servo.teleop.grasp.hold_closing_axis offline, CausalDesiredGrasp._hold_axis
live): a closed pinch is held through short spikes of its tracked gap and let go when it reopens."""

import numpy as np

from handposture.model import load_hand_model
from servo.live.causal_desired import CausalDesiredGrasp
from servo.teleop.grasp import HOLD_RELEASE_S, HandGrasp, hold_closing_axis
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
    held = [est._hold_axis(g * setup.axis_min_gap_m / MIN_GAP, k / 30.0) for k, g in enumerate(gaps)]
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
