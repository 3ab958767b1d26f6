"""Occlusion tests on constructed configurations (camera at the origin, looking along +z)."""

import numpy as np

from handposture.occlusion import (
    OcclusionModel,
    behind_plate,
    self_occluded,
    sphere_in_cone,
    sphere_in_dihedron,
)


def test_sphere_in_cone():
    near = np.array([0.0, 0.0, 0.4])
    assert sphere_in_cone(np.array([0.0, 0.0, 0.5]), 0.007, near, 0.007)          # straight behind
    assert not sphere_in_cone(np.array([0.0, 0.0, 0.3]), 0.007, near, 0.007)      # in front
    assert not sphere_in_cone(np.array([0.012, 0.0, 0.5]), 0.007, near, 0.007)    # beside
    # Bigger far sphere sticks out of the cone.
    assert not sphere_in_cone(np.array([0.0, 0.0, 0.5]), 0.012, near, 0.007)


def test_sphere_in_dihedron_of_a_phalanx():
    a, b = np.array([-0.03, 0.0, 0.4]), np.array([0.03, 0.0, 0.4])  # horizontal phalanx at 40 cm
    assert sphere_in_dihedron(np.array([0.0, 0.0, 0.45]), 0.007, a, b, 0.009)
    assert not sphere_in_dihedron(np.array([0.0, 0.0, 0.35]), 0.007, a, b, 0.009)   # in front
    assert not sphere_in_dihedron(np.array([0.0, 0.02, 0.45]), 0.007, a, b, 0.009)  # above it
    assert not sphere_in_dihedron(np.array([0.06, 0.0, 0.45]), 0.007, a, b, 0.009)  # past its end
    assert not sphere_in_dihedron(np.array([0.0, 0.0, 0.45]), 0.011, a, b, 0.009)   # wider than it


def test_self_occlusion_angle():
    # Phalanx pointing away from the camera: seen end-on from behind, the tip hides.
    tip = np.array([0.0, 0.0, 0.5])
    assert self_occluded(tip, np.array([0.0, 0.0, 0.48]), 0.007, 0.009)
    assert self_occluded(tip, tip - 0.02 * np.array([np.sin(0.5), 0.0, np.cos(0.5)]), 0.007, 0.009)
    # Beyond arccos(7/9) = 38.9 degrees it shows.
    assert not self_occluded(tip, tip - 0.02 * np.array([np.sin(0.8), 0.0, np.cos(0.8)]), 0.007, 0.009)
    # Pointing to the camera: visible.
    assert not self_occluded(tip, np.array([0.0, 0.0, 0.52]), 0.007, 0.009)
    # Tip wider than the phalanx: never self-hidden.
    assert not self_occluded(tip, np.array([0.0, 0.0, 0.48]), 0.01, 0.009)


def test_behind_plate():
    plate = np.array([[-0.04, -0.04, 0.4], [0.04, -0.04, 0.4], [0.04, 0.04, 0.4], [-0.04, 0.04, 0.4]])
    assert behind_plate(np.array([0.0, 0.0, 0.45]), 0.007, plate)
    assert not behind_plate(np.array([0.0, 0.0, 0.35]), 0.007, plate)
    assert not behind_plate(np.array([0.1, 0.0, 0.45]), 0.007, plate)


def test_infer_flexes_until_hidden_behind_the_palm(model):
    """Back of the hand to the camera: flexing the index curls its tip behind the palm."""
    from handposture.kinematics import hand_points_camera

    R = np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    t = np.array([0.0, 0.05, 0.45])
    q = model.rest_rad.copy()
    pts, _ = hand_points_camera(model, R, t, q)
    occ = OcclusionModel(model)
    res = occ.infer(1, q[1], R, t, pts)
    assert res.hidden and res.flexion_step > 0
    assert np.all(res.q_rad[1:] > q[1, 1:])
    order = occ.visibility_order(pts[:, 3], np.array([True, False, True, True, False]))
    assert order[:3] == sorted([0, 2, 3], key=lambda k: np.linalg.norm(pts[k, 3]))


def test_plain_float_prediction_test_agrees_with_the_vectorised_tests(model):
    """clearly_hidden (plain floats, early exit) against hidden() on random hands facing the camera."""
    from handposture.kinematics import finger_points_hand, hand_points_camera
    from handposture.sequences import rotation_from_vector

    rng = np.random.default_rng(3)
    occ = OcclusionModel(model)
    lo, hi = model.lower_rad, model.upper_rad
    agree = hidden_count = 0
    for _ in range(150):
        R = rotation_from_vector(rng.normal(0.0, 1.2, 3))
        t = np.array([rng.uniform(-0.05, 0.05), rng.uniform(-0.05, 0.05), rng.uniform(0.3, 0.6)])
        q = lo + rng.uniform(size=lo.shape) * (hi - lo)
        pts, _ = hand_points_camera(model, R, t, q)
        plate = occ.palm_plate(pts, R, t)
        for k in range(5):
            joints = finger_points_hand(model.fingers[k], q[k][None]) @ R.T + t
            ref = bool(occ.hidden(k, joints, pts, plate)[0])
            fast = occ.clearly_hidden(k, q[k], R, t, pts)
            assert not (fast and not ref)
            agree += fast == ref
            hidden_count += ref
    assert hidden_count > 50
    assert agree == 150 * 5


def test_candidate_tests_equal_the_public_visibility_tests(model):
    """hidden() (coordinate arrays) gives what the module's public tests give, candidate by candidate."""
    from handposture.kinematics import finger_points_hand, hand_points_camera
    from handposture.sequences import rotation_from_vector

    rng = np.random.default_rng(8)
    occ = OcclusionModel(model)
    r, rc = occ.tip_r, occ.cyl_r
    n_hidden = 0
    for _ in range(60):
        R = rotation_from_vector(rng.normal(0.0, 1.2, 3))
        t = np.array([0.0, 0.0, 0.45]) + rng.normal(0.0, 0.03, 3)
        q = model.lower_rad + rng.uniform(size=(5, 3)) * (model.upper_rad - model.lower_rad)
        pts, _ = hand_points_camera(model, R, t, q)
        k = int(rng.integers(5))
        cand = q[k] + rng.uniform(-0.3, 0.3, (25, 3))
        joints = finger_points_hand(model.fingers[k], cand) @ R.T + t
        plate = occ.palm_plate(pts, R, t)
        others = [j for j in range(5) if j != k]
        M = joints[:, 3]
        ref = self_occluded(M, joints[:, 2], r, rc) | behind_plate(M, r, plate)
        ref |= np.any(sphere_in_cone(M[:, None], r, pts[others, 3], r), axis=1)
        for j in others:
            for i in range(3):
                ref |= sphere_in_dihedron(M, r, pts[j, i], pts[j, i + 1], rc)
        for i in range(2):
            ref |= sphere_in_dihedron(M, r, joints[:, i], joints[:, i + 1], rc)
        got = occ.hidden(k, joints, pts, plate)
        assert np.array_equal(got, ref)
        n_hidden += int(ref.sum())
    assert 100 < n_hidden < 60 * 25 - 100
