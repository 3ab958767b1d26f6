"""Inverse kinematics: round trips with forward kinematics (hypothesis), unreachable targets."""

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from handposture.errors import KinematicsError
from handposture.ik import finger_ik, planar_finger_ik, thumb_ik, thumb_ik_solutions
from handposture.kinematics import finger_points_hand, finger_points_in_finger_frame
from handposture.model import FINGER_NAMES, load_hand_model

MODEL = load_hand_model()
unit3 = arrays(np.float64, (3,), elements=st.floats(0.0, 1.0))


def _within(finger, u):
    return finger.lower_rad + u * (finger.upper_rad - finger.lower_rad)


def _angle_tol(q):
    """At q2 = 0 every finger is singular (a straight planar finger's two flexions move the tip
    alike; the thumb's q0 and q2 axes do), so the angles are determined only to about the square
    root of the rounding error there. Elsewhere they are recovered to 1e-7 rad."""
    return 1e-5 if q[2] < 1e-3 else 1e-7


@pytest.mark.parametrize("name", FINGER_NAMES)
@settings(max_examples=300, deadline=None)
@given(u=unit3)
@example(u=np.array([0.0, 0.0, 5.96046448e-08]))  # straight finger at its q1 bound: rounding past it
def test_ik_of_fk_gives_back_the_angles(name, u):
    finger = MODEL.finger(name)
    q = _within(finger, u)
    tip = finger_points_hand(finger, q)[3]
    result = finger_ik(finger, tip)
    assert bool(result.reachable)
    np.testing.assert_allclose(finger_points_hand(finger, result.q_rad)[3], tip, atol=1e-7)
    np.testing.assert_allclose(result.q_rad, q, atol=_angle_tol(q))


@pytest.mark.parametrize("name", FINGER_NAMES[1:])
@settings(max_examples=200, deadline=None)
@given(u=unit3)
def test_planar_ik_round_trip(name, u):
    finger = MODEL.finger(name)
    q = _within(finger, u)
    local = finger_points_in_finger_frame(finger, q)[3, :2]
    result = planar_finger_ik(finger, local, q[0])
    np.testing.assert_allclose(result.q_rad, q, atol=_angle_tol(q))


@pytest.mark.parametrize("name", FINGER_NAMES)
@settings(max_examples=200, deadline=None)
@given(u=unit3, noise=arrays(np.float64, (3,), elements=st.floats(-1.0, 1.0)))
def test_fk_of_ik_lands_on_reachable_points(name, u, noise):
    """Perturbed targets: reachable ones are hit exactly, others are reported with their distance."""
    finger = MODEL.finger(name)
    tip = finger_points_hand(finger, _within(finger, u))[3] + 0.01 * noise
    result = finger_ik(finger, tip)
    reached = finger_points_hand(finger, result.q_rad)[3]
    assert np.all(np.isfinite(result.q_rad))
    assert np.all(result.q_rad >= finger.lower_rad - 1e-12)
    assert np.all(result.q_rad <= finger.upper_rad + 1e-12)
    if result.reachable:
        np.testing.assert_allclose(reached, tip, atol=1e-7)
        assert result.distance_m == 0.0
    else:
        assert result.distance_m == pytest.approx(np.linalg.norm(reached - tip), abs=1e-12)
        assert result.distance_m > 0


def test_unreachable_far_target_reports_distance():
    for finger in MODEL.fingers:
        total = finger.lengths_m.sum()
        result = finger_ik(finger, np.array([2 * total, 0.0, 0.0]))
        assert not result.reachable
        assert result.distance_m > 0.5 * total
        assert np.all(np.isfinite(result.q_rad))


def test_limit_excess_reported():
    index = MODEL.finger("index")
    q = np.array([-0.2, 0.0, 0.3])
    q_bad = q.copy()
    q_bad[1] = index.flexion_rad[0, 1] + 0.2  # flexed beyond q1 max
    tip = finger_points_hand(index, q_bad)[3]
    result = finger_ik(index, tip)
    assert not result.reachable
    assert result.limit_excess_rad[1] == pytest.approx(0.2, abs=1e-6)


def test_vectorised_ik_matches_scalar():
    rng = np.random.default_rng(3)
    for finger in MODEL.fingers:
        q = rng.uniform(finger.lower_rad, finger.upper_rad, size=(40, 3))
        tips = finger_points_hand(finger, q)[:, 3]
        batch = finger_ik(finger, tips)
        for k in range(0, 40, 7):
            single = finger_ik(finger, tips[k])
            np.testing.assert_allclose(single.q_rad, batch.q_rad[k], atol=1e-10)


def test_thumb_closed_form_solutions_all_reproduce_the_tip():
    thumb = MODEL.finger("thumb")
    rng = np.random.default_rng(4)
    q = rng.uniform(thumb.lower_rad, thumb.upper_rad, size=(100, 3))
    tips = finger_points_hand(thumb, q)[:, 3]
    sols, valid = thumb_ik_solutions(thumb, tips)
    reached = finger_points_hand(thumb, sols)[..., 3, :]
    err = np.linalg.norm(reached - tips[:, None, :], axis=-1)
    assert np.all(valid.any(axis=1))
    # Every valid real root is a true solution of the unconstrained IK.
    assert np.all(err[valid] < 1e-6)
    assert thumb_ik(thumb, tips).reachable.all()


def test_wrong_shapes_and_fingers_are_errors():
    with pytest.raises(KinematicsError, match=r"\(\.\.\., 3\)"):
        finger_ik(MODEL.finger("index"), np.zeros(2))
    with pytest.raises(KinematicsError, match="thumb"):
        planar_finger_ik(MODEL.finger("thumb"), np.zeros(2))


def test_thumb_ik_without_projection_keeps_the_reachable_rows():
    """``project_unreachable=False`` skips only the descent of the unreachable rows: the reachable
    rows are the same, and the unreachable ones stay unreachable with a positive distance."""
    thumb = MODEL.fingers[0]
    rng = np.random.default_rng(3)
    q = _within(thumb, rng.uniform(size=(40, 3)))
    tips = finger_points_hand(thumb, q)[:, 3, :]
    tips[::2] += rng.normal(0, 0.03, (20, 3))  # half of them pushed off the reachable set
    full = thumb_ik(thumb, tips)
    fast = thumb_ik(thumb, tips, project_unreachable=False)
    assert np.any(~full.reachable) and np.any(full.reachable)
    np.testing.assert_array_equal(fast.reachable, full.reachable)
    np.testing.assert_array_equal(fast.q_rad[full.reachable], full.q_rad[full.reachable])
    assert np.all(fast.distance_m[~fast.reachable] >= full.distance_m[~full.reachable] - 1e-12)
    assert np.all(fast.distance_m[~fast.reachable] > 0)
