"""Thumb fit: plane of motion + closed-form IK puts the tip on its line of sight."""

import numpy as np

from handposture.camera import PinholeCamera
from handposture.kinematics import finger_points_hand
from handposture.thumb import ThumbSolver

BASE = np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
CAM = PinholeCamera(np.array([[800.0, 0, 320], [0, 800.0, 240], [0, 0, 1]]), np.zeros(5), 640, 480)


def test_plane_contains_the_thumb_chain(model):
    solver = ThumbSolver(model)
    rng = np.random.default_rng(0)
    f = model.fingers[0]
    for _ in range(20):
        q = f.lower_rad + rng.uniform(0, 1, 3) * (f.upper_rad - f.lower_rad)
        O, n = solver.plane(q)
        pts = finger_points_hand(f, q)
        assert np.allclose((pts - O) @ n, 0.0, atol=1e-12)


def test_fit_reprojects_and_recovers_from_prediction(model):
    solver = ThumbSolver(model)
    rng = np.random.default_rng(1)
    f = model.fingers[0]
    t = np.array([0.0, 0.05, 0.45])
    for _ in range(20):
        q = f.lower_rad + rng.uniform(0.1, 0.9, 3) * (f.upper_rad - f.lower_rad)
        tip = BASE @ finger_points_hand(f, q)[3] + t
        uv = CAM.project(tip)
        pred = np.clip(q + rng.normal(size=3) * 0.03, f.lower_rad, f.upper_rad)
        fit = solver.fit(BASE, t, CAM.lines_of_sight(uv), pred)
        assert fit.reachable
        tip_fit = BASE @ finger_points_hand(f, fit.q_rad)[3] + t
        assert np.linalg.norm(CAM.project(tip_fit) - uv) < 1.0
        # Depth ambiguity is small for a close prediction.
        assert np.linalg.norm(tip_fit - tip) < 0.01


def test_scalar_ik_matches_vectorised_ik_and_forward_kinematics(model):
    """The per-frame float IK gives thumb_ik's solution (nearest the hint), and FK(q) = tip."""
    from handposture.ik import thumb_ik
    from handposture.thumb import thumb_ik_point

    f = model.fingers[0]
    rng = np.random.default_rng(7)
    for _ in range(60):
        q = f.lower_rad + rng.uniform(0, 1, 3) * (f.upper_rad - f.lower_rad)
        tip = finger_points_hand(f, q)[3]
        hint = np.clip(q + rng.normal(size=3) * 0.2, f.lower_rad, f.upper_rad)
        fast = thumb_ik_point(f, tip, hint)
        ref = thumb_ik(f, tip, q_hint_rad=hint)
        assert fast is not None and ref.reachable
        assert np.allclose(fast, ref.q_rad, atol=1e-6)
        assert np.linalg.norm(finger_points_hand(f, fast)[3] - tip) < 1e-7
    # Out of reach: None (the caller then searches along the line of sight).
    assert thumb_ik_point(f, np.array([0.5, 0.0, 0.0]), f.rest_rad) is None


