"""Finger fit: the kept candidate's tip lies on the cue's line of sight (reprojects within 1 px)."""

import numpy as np

from handposture.camera import PinholeCamera
from handposture.fingers import FingerSolver
from handposture.kinematics import hand_points_camera

BASE = np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
CAM = PinholeCamera(np.array([[800.0, 0, 320], [0, 800.0, 240], [0, 0, 1]]), np.zeros(5), 640, 480)


def _postures(model, rng, n):
    import cv2

    for _ in range(n):
        R = cv2.Rodrigues(rng.normal(size=3) * 0.25)[0] @ BASE
        t = np.array([0.0, 0.05, 0.45]) + rng.normal(size=3) * 0.02
        lo, hi = model.lower_rad, model.upper_rad
        q = lo + rng.uniform(0.1, 0.7, (5, 3)) * (hi - lo)
        yield R, t, q


def test_fit_reprojects_onto_cue_and_true_posture_is_in_family(model):
    rng = np.random.default_rng(2)
    solver = FingerSolver(model)
    worst = 0.0
    fitted = 0
    for R, t, q in _postures(model, rng, 30):
        pts, _ = hand_points_camera(model, R, t, q)
        uv = CAM.project(pts[1:, 3])
        rays = CAM.lines_of_sight(uv)
        fit = solver.fit(R, t, rays, np.ones(4, bool), q[1:])
        q_fit = q.copy()
        q_fit[1:] = fit.angles_rad
        pts_fit, _ = hand_points_camera(model, R, t, q_fit)
        err = np.linalg.norm(CAM.project(pts_fit[1:, 3]) - uv, axis=1)
        worst = max(worst, float(err[fit.reachable].max(initial=0.0)))
        fitted += int(fit.reachable.sum())
        assert np.all(fit.angles_rad >= solver.lower - 1e-9) and np.all(fit.angles_rad <= solver.upper + 1e-9)
        # IK consistency: at the true abduction the candidate is the true flexion.
        origin, dirs = -(R.T @ t), rays @ R
        qc, margin, _ = solver.evaluate(origin, dirs, q[1:, :1])
        assert np.allclose(qc[:, 0, 1:], q[1:, 1:], atol=2e-3)
        assert np.all(margin[:, 0] >= 0)
    assert fitted >= 0.9 * 120
    assert worst < 1.0


def test_prediction_keeps_the_true_candidate(model):
    """With the truth as prediction the fit returns (nearly) the truth: tips within 2 mm."""
    rng = np.random.default_rng(4)
    solver = FingerSolver(model, prediction_weight=50.0)
    for R, t, q in _postures(model, rng, 10):
        pts, _ = hand_points_camera(model, R, t, q)
        rays = CAM.lines_of_sight(CAM.project(pts[1:, 3]))
        fit = solver.fit(R, t, rays, np.ones(4, bool), q[1:])
        q_fit = q.copy()
        q_fit[1:] = fit.angles_rad
        pts_fit, _ = hand_points_camera(model, R, t, q_fit)
        assert np.max(np.linalg.norm(pts_fit[1:, 3] - pts[1:, 3], axis=1)) < 2e-3


def test_unseen_tips_keep_prediction(model):
    solver = FingerSolver(model)
    R, t = BASE, np.array([0.0, 0.05, 0.45])
    pred = model.rest_rad[1:] + 0.1
    fit = solver.fit(R, t, np.tile([0.0, 0.0, 1.0], (4, 1)), np.zeros(4, bool), pred)
    assert np.allclose(fit.angles_rad, pred) and not fit.fitted.any()
