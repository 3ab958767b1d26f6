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
