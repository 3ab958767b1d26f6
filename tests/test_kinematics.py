"""Forward kinematics against the spec's test vectors and against an explicit chain of transforms."""

import json

import numpy as np
import pytest

from handposture.kinematics import finger_points_hand, full_angles, hand_points_camera
from handposture.model import FINGER_NAMES


def test_fk_matches_every_spec_vector(model, spec_dir):
    cases = json.loads((spec_dir / "fk_vectors.json").read_text())["cases"]
    assert len(cases) >= 1
    for case in cases:
        angles = np.radians([case["angles_deg"][n][:3] for n in FINGER_NAMES])
        fingers, markers = hand_points_camera(model, np.array(case["R"]), np.array(case["t"]), angles)
        for i, name in enumerate(FINGER_NAMES):
            np.testing.assert_allclose(fingers[i], np.array(case["points"][name]), atol=1e-9, rtol=0)
        np.testing.assert_allclose(markers, np.array(case["palm_markers"]), atol=1e-9, rtol=0)


def _rot(axis, theta):
    c, s = np.cos(theta), np.sin(theta)
    if axis == "x":
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    if axis == "y":
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def _chain(finger, q):
    """Left-to-right product of R[Y,q0] T[x,d0] R[a,q1] T[x,d1] ... as written in hand-model.md."""
    d = finger.lengths_m
    q3 = finger.coupling * q[2]
    axes = ("z", "y", "y") if finger.is_thumb else ("z", "z", "z")
    T = np.eye(4)
    T[:3, :3] = _rot("y", q[0])
    points = []
    for k, (axis, angle) in enumerate(zip((None,) + axes, (None, q[1], q[2], q3), strict=True)):
        if axis is not None:
            R = np.eye(4)
            R[:3, :3] = _rot(axis, angle)
            T = T @ R
        tr = np.eye(4)
        tr[0, 3] = d[k]
        T = T @ tr
        points.append(T[:3, 3].copy())
    return np.array(points)


def test_closed_form_equals_chain_of_transforms(model):
    rng = np.random.default_rng(1)
    for finger in model.fingers:
        q = rng.uniform(finger.lower_rad - 0.3, finger.upper_rad + 0.3, size=(50, 3))
        fast = finger_points_hand(finger, q)
        for k in range(len(q)):
            np.testing.assert_allclose(fast[k], _chain(finger, q[k]), atol=1e-12)


def test_vectorised_over_postures_equals_one_at_a_time(model):
    rng = np.random.default_rng(2)
    angles = rng.uniform(model.lower_rad, model.upper_rad, size=(7, 5, 3))
    R = np.stack([np.linalg.qr(rng.normal(size=(3, 3)))[0] for _ in range(7)])
    R *= np.sign(np.linalg.det(R))[:, None, None]
    t = rng.normal(size=(7, 3))
    fingers, markers = hand_points_camera(model, R, t, angles)
    assert fingers.shape == (7, 5, 4, 3) and markers.shape == (7, 3, 3)
    for k in range(7):
        f1, m1 = hand_points_camera(model, R[k], t[k], angles[k])
        np.testing.assert_allclose(fingers[k], f1, atol=1e-14)
        np.testing.assert_allclose(markers[k], m1, atol=1e-14)


def test_flexion_moves_towards_palm_and_abduction_towards_little(model):
    index = model.finger("index")
    tip = finger_points_hand(index, np.array([0.0, 0.5, 0.5]))[3]
    assert tip[1] > 0  # +Y is the palm side
    tip = finger_points_hand(index, np.array([0.3, 0.0, 0.0]))[3]
    assert tip[2] < 0  # positive q0 towards -Z, the little finger


def test_full_angles_coupling(model):
    q = np.tile(np.array([0.0, 0.1, 0.6]), (5, 1))
    full = full_angles(model, q)
    assert full[0, 3] == pytest.approx(0.6)
    assert full[1:, 3] == pytest.approx([0.4] * 4)
