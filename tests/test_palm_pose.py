"""Palm pose from three points: orthoperspective (DeMenthon & Davis) + exact refinement vs cv2.solveP3P."""

import cv2
import numpy as np
import pytest

from handposture.camera import PinholeCamera
from handposture.errors import TrackingError
from handposture.palm_pose import (
    ReachSamples,
    choose_solution,
    orthoperspective_poses,
    palm_pose_solutions,
    tip_consistency,
)
from handposture.posture import WristPose, rotation_angle_deg

BASE = np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


def _random_pose(rng, depth=(0.3, 0.8), tilt_deg=50):
    w = rng.normal(size=3)
    w *= np.radians(rng.uniform(0, tilt_deg)) / np.linalg.norm(w)
    R = cv2.Rodrigues(w)[0] @ BASE
    t = np.array([rng.uniform(-0.08, 0.08), rng.uniform(-0.06, 0.06), rng.uniform(*depth)])
    return R, t


@pytest.fixture(scope="module")
def camera():
    return PinholeCamera(np.array([[800.0, 0, 320], [0, 800.0, 240], [0, 0, 1]]), np.zeros(5), 640, 480)


def test_refined_solutions_are_solveP3P_solutions(model, camera):
    rng = np.random.default_rng(0)
    M = model.markers_hand_m
    found = continuous = 0
    for _ in range(60):
        R, t = _random_pose(rng)
        uv = camera.project(M @ R.T + t)
        n, rvecs, tvecs = cv2.solveP3P(M.astype(np.float64), uv.astype(np.float64), camera.camera_matrix,
                                       camera.distortion, flags=cv2.SOLVEPNP_P3P)
        cv_poses = [(cv2.Rodrigues(r)[0], tv.ravel()) for r, tv in zip(rvecs, tvecs, strict=True)]
        sols = palm_pose_solutions(camera, M, uv)
        assert 1 <= len(sols) <= 2
        for s in sols:
            assert s.residual_px < 1e-6
            # Each refined pose is one of OpenCV's P3P solutions.
            match = min(rotation_angle_deg(s.pose.rotation, Rc)
                        + 1e3 * np.linalg.norm(s.pose.translation_m - tc) for Rc, tc in cv_poses)
            assert match < 1e-4
        # ... and, but near degenerate views where P3P solutions crowd, one of them is the truth.
        err = [rotation_angle_deg(s.pose.rotation, R) for s in sols]
        found += min(err) < 1e-5
        # While tracking (previous pose = truth perturbed by a degree and a few millimetres), the
        # chosen solution is the P3P solution nearest the previous pose; that is the truth unless
        # another exact solution lies even closer (near-degenerate views).
        prev = WristPose(cv2.Rodrigues(np.radians([0.6, -0.4, 0.5]))[0] @ R, t + [0.002, -0.001, 0.002])
        tracked = palm_pose_solutions(camera, M, uv, previous=prev)
        k = choose_solution(tracked, previous_rotation=prev.rotation)
        nearest = min(cv_poses, key=lambda p: rotation_angle_deg(p[0], prev.rotation))
        continuous += (rotation_angle_deg(tracked[k].pose.rotation, nearest[0]) < 1e-4
                       and np.linalg.norm(tracked[k].pose.translation_m - nearest[1]) < 1e-7)
    assert found >= 0.93 * 60
    assert continuous >= 0.95 * 60


def test_orthoperspective_is_close_at_range_and_gives_mirror_pair(model, camera):
    rng = np.random.default_rng(1)
    M = model.markers_hand_m
    for _ in range(20):
        R, t = _random_pose(rng, depth=(0.6, 0.9))
        xy = camera.pixel_to_normalized(camera.project(M @ R.T + t))
        poses = orthoperspective_poses(M, xy)
        assert len(poses) == 2
        best = min(rotation_angle_deg(p.rotation, R) for p in poses)
        assert best < 6.0
        best_t = min(np.linalg.norm(p.translation_m - t) for p in poses)
        assert best_t < 0.03
        # Both are proper rotations.
        for p in poses:
            assert np.allclose(p.rotation @ p.rotation.T, np.eye(3), atol=1e-9)
            assert np.linalg.det(p.rotation) > 0


def test_exact_refinement_matters_at_short_range(model, camera):
    M = model.markers_hand_m
    R = cv2.Rodrigues(np.radians([35.0, 20.0, 0.0]))[0] @ BASE
    t = np.array([0.05, 0.02, 0.18])
    uv = camera.project(M @ R.T + t)
    sols = palm_pose_solutions(camera, M, uv)
    approx_err = min(rotation_angle_deg(s.approximate.rotation, R) for s in sols)
    exact_err = min(rotation_angle_deg(s.pose.rotation, R) for s in sols)
    assert exact_err < 1e-5 < 0.5 < approx_err


def test_tip_cues_disambiguate_without_history(model, camera):
    """The mirror pose puts the fingertips' lines of sight far from where the fingers can reach."""
    from handposture.kinematics import hand_points_camera

    rng = np.random.default_rng(5)
    samples = ReachSamples(model)
    right = 0
    trials = 0
    for _ in range(30):
        R, t = _random_pose(rng, tilt_deg=35)
        q = model.rest_rad + rng.uniform(0, 0.6, (5, 3)) * (model.upper_rad - model.rest_rad)
        fingers, markers = hand_points_camera(model, R, t, q)
        sols = palm_pose_solutions(camera, model.markers_hand_m, camera.project(markers))
        if len(sols) < 2:
            continue
        tips_uv = camera.project(fingers[:, 3])
        scores = [tip_consistency(samples, camera, s.pose, tips_uv, np.ones(5, bool)) for s in sols]
        k = choose_solution(sols, tip_scores=scores)
        trials += 1
        right += rotation_angle_deg(sols[k].pose.rotation, R) < 1e-4
    assert trials >= 20 and right / trials >= 0.7


def test_bad_input(model, camera):
    with pytest.raises(TrackingError):
        palm_pose_solutions(camera, model.markers_hand_m, np.full((3, 2), np.nan))
    with pytest.raises(TrackingError):
        orthoperspective_poses(np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0]], float), np.zeros((3, 2)) + 0.1)
    assert isinstance(WristPose.identity(), WristPose)


def test_tip_consistency_matches_the_point_to_line_distance(model, camera):
    """The expanded |p|^2 - (p.d)^2 form equals the explicit distance of each sampled tip to the
    line of sight (plus 1 m behind the camera), minimised per finger and summed."""
    rng = np.random.default_rng(11)
    samples = ReachSamples(model, n=4)
    for _ in range(5):
        R, t = _random_pose(rng, tilt_deg=35)
        pose = WristPose(R, t)
        uv = camera.project(rng.uniform([-0.05, -0.05, 0.3], [0.05, 0.05, 0.5], (5, 3)))
        seen = rng.uniform(size=5) < 0.7
        seen[0] = True
        expected = 0.0
        o = R.T @ (-t)
        for k in np.nonzero(seen)[0]:
            d = R.T @ camera.lines_of_sight(uv[k:k + 1])[0]
            best = np.inf
            for s in samples.points[k]:
                p = s - o
                a = float(p @ d)
                best = min(best, float(np.linalg.norm(p - a * d)) + (0.0 if a > 0 else 1.0))
            expected += best
        assert tip_consistency(samples, camera, pose, uv, seen) == pytest.approx(expected, abs=1e-9)
