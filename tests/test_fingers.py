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


def test_plain_float_tail_matches_the_array_version(model):
    """fit's plain-float tail (seen fingers one by one) against the all-finger array version."""
    from handposture.kinematics import hand_points_camera
    from handposture.sequences import rotation_from_vector

    rng = np.random.default_rng(5)
    solver = FingerSolver(model, rest_weight=1.0)
    lo, hi = model.lower_rad, model.upper_rad
    n_reach = 0
    for trial in range(40):
        R = rotation_from_vector(rng.normal(0.0, 0.8, 3))
        t = np.array([rng.uniform(-0.05, 0.05), rng.uniform(-0.05, 0.05), rng.uniform(0.3, 0.6)])
        q = lo + rng.uniform(size=lo.shape) * (hi - lo)
        pts, _ = hand_points_camera(model, R, t, q)
        tips = pts[1:, 3] + rng.normal(0.0, 0.004, (4, 3)) * (trial % 2)  # odd trials: off the reach
        rays = tips / np.linalg.norm(tips, axis=1, keepdims=True)
        seen = rng.uniform(size=4) < 0.8
        pred = None if trial % 3 == 0 else np.clip(q[1:] + rng.normal(0.0, 0.1, (4, 3)), lo[1:], hi[1:])
        fast = solver.fit(R, t, rays, seen, pred)
        origin, dirs = -(R.T @ t), np.where(seen[:, None], rays, [0.0, 0.0, 1.0]) @ R
        q0 = solver.q0_grid if pred is None else np.concatenate(
            [solver.q0_grid, np.clip(pred[:, :1], solver.lower[:, :1], solver.upper[:, :1])], axis=1)
        assert solver._tail_plain(origin, dirs, q0, *_grid_score(solver, origin, dirs, q0, pred), seen,
                                  pred) is not None
        ref = solver._tail_arrays(origin, dirs, q0, *_grid_score(solver, origin, dirs, q0, pred), seen, pred)
        assert np.allclose(fast.angles_rad, ref.angles_rad, rtol=0.0, atol=1e-12)
        assert np.array_equal(fast.reachable, ref.reachable) and np.array_equal(fast.fitted, ref.fitted)
        assert np.allclose(fast.margin, ref.margin, rtol=0.0, atol=1e-12, equal_nan=True)
        assert np.allclose(fast.depth_m, ref.depth_m, rtol=0.0, atol=1e-12, equal_nan=True)
        n_reach += int(ref.reachable.sum())
    assert 20 < n_reach < 40 * 4


def _grid_score(solver, origin, dirs, q0, pred):
    q, margin, _ = solver.evaluate(origin, dirs, q0)
    score = margin - solver.rest_weight * ((q0 - solver.rest_q0) / solver.span[:, :1]) ** 2
    if pred is not None:
        dq = (q - pred[:, None, :]) / solver.span[:, None, :]
        score = score - solver.prediction_weight * np.sum(dq * dq, axis=-1)
    return score, np.argmax(score, axis=1)


def _edge_on_view(model, solver, q_index, distance_m=0.4):
    """A camera whose line of sight to the index tip lies in the index finger's plane (seen edge-on),
    looking at the tip from the back of the hand; returns ``(R, t, ray (4, 3), tip_hand (3,))``."""
    from handposture.kinematics import finger_points_hand

    tip = finger_points_hand(model.fingers[1], q_index[None])[0, 3]
    q0 = float(q_index[0])
    e = np.array([np.cos(q0), 0.0, -np.sin(q0)])
    u = -0.8 * np.array([0.0, 1.0, 0.0]) + 0.6 * e  # in the plane spanned by Y and e(q0)
    centre = tip + distance_m * u / np.linalg.norm(u)
    z = (tip - centre) / np.linalg.norm(tip - centre)
    x = np.cross([0.0, 0.0, 1.0], z)
    x /= np.linalg.norm(x)
    R = np.array([x, np.cross(z, x), z])  # rows: camera axes in the hand frame
    t = -R @ centre
    rays = np.tile([0.0, 0.0, 1.0], (4, 1))
    rays[0] = R @ (tip - centre) / np.linalg.norm(tip - centre)
    return R, t, rays, tip


def test_an_edge_on_finger_is_reached_on_the_depth_spread_grid(model):
    """With the finger plane containing the line of sight, its reachable stretch lies within a sliver
    of abduction between two grid samples: the uniform grid calls the tip unreachable, the grid with
    abductions spread in depth (family_grid) reaches it, and the fit lies on the line of sight."""
    solver = FingerSolver(model)
    lo, hi = solver.lower[0], solver.upper[0]
    step = (hi[0] - lo[0]) / (solver.candidates - 1)
    q_index = np.array([lo[0] + 12.4 * step, lo[1] + 0.4 * (hi[1] - lo[1]), lo[2] + 0.4 * (hi[2] - lo[2])])
    R, t, rays, tip = _edge_on_view(model, solver, q_index)
    seen = np.array([True, False, False, False])
    origin, dirs = -(R.T @ t), rays @ R
    _, margin_uniform, _ = solver.evaluate(origin, dirs, solver.q0_grid)
    grid = solver.family_grid(origin, dirs)
    assert grid.shape == (4, solver.candidates + 16) and np.all(np.diff(grid, axis=1) >= 0)
    _, margin_depth, _ = solver.evaluate(origin, dirs, grid)
    assert margin_uniform[0].max() < 0 < margin_depth[0].max()
    cand, margin, _ = solver.evaluate(origin, dirs, grid)
    fit = solver.fit_scored(R, t, rays, seen, solver.rule_score(grid, cand, margin, None), None, grid)
    assert fit.reachable[0]
    q = np.zeros((5, 3))
    q[1] = fit.angles_rad[0]
    pts, _ = hand_points_camera(model, R, t, q)
    p = pts[1, 3]
    assert np.linalg.norm(p - (p @ rays[0]) * rays[0]) < 1e-4  # on the line of sight


def test_the_uneven_parabola_vertex_is_the_least_squares_one():
    from handposture.fingers import _parabola_vertex

    rng = np.random.default_rng(3)
    for _ in range(50):
        x = np.sort(rng.uniform(-1, 1, 3))
        a, b, c = -rng.uniform(0.5, 2), rng.normal(), rng.normal()
        vertex = -b / (2 * a)
        f = a * x ** 2 + b * x + c
        got = _parabola_vertex(x[:1], x[1:2], x[2:], f[:1], f[1:2], f[2:], np.array([True]))[0]
        lo, hi = (x[0] + x[1]) / 2, (x[1] + x[2]) / 2
        assert abs(got - np.clip(vertex, lo, hi)) < 1e-9
