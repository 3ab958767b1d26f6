"""The wrist pose steadied by the prediction where the three dots leave its tilt ill-conditioned."""

import math

import cv2
import numpy as np
import pytest

from handposture.camera import PinholeCamera
from handposture.errors import TrackingError
from handposture.palm_pose import palm_pose_solutions
from handposture.posture import WristPose, rotation_angle_deg
from handposture.wrist_prior import (
    WristPrior,
    fused_pose,
    projection_jacobian,
    rotation_sigma_deg,
    steadied_wrist,
)

BASE = np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])  # back of the hand to the camera


@pytest.fixture(scope="module")
def camera():
    return PinholeCamera(np.array([[620.0, 0, 320], [0, 620.0, 240], [0, 0, 1]]), np.zeros(5), 640, 480)


def _pose(tilt_deg, axis=(1.0, 0.3, 0.0), depth=0.45):
    axis = np.asarray(axis) / np.linalg.norm(axis)
    R = cv2.Rodrigues(np.radians(tilt_deg) * axis)[0] @ BASE
    return WristPose(R, np.array([0.01, -0.02, depth]))


def test_projection_jacobian_matches_finite_differences(model):
    pose = _pose(25.0)
    M = model.markers_hand_m
    xy, J = projection_jacobian(M, pose.rotation, pose.translation_m)
    ref = (M @ pose.rotation.T + pose.translation_m)
    np.testing.assert_allclose(xy, ref[:, :2] / ref[:, 2:], atol=1e-15)
    h = 1e-7
    for k in range(6):
        d = np.zeros(6)
        d[k] = h
        R = cv2.Rodrigues(d[:3])[0] @ pose.rotation
        xp, _ = projection_jacobian(M, R, pose.translation_m + d[3:])
        d[k] = -h
        R = cv2.Rodrigues(d[:3])[0] @ pose.rotation
        xm, _ = projection_jacobian(M, R, pose.translation_m + d[3:])
        np.testing.assert_allclose(J[:, k], ((xp - xm) / (2 * h)).ravel(), rtol=1e-5, atol=1e-7)


def test_rotation_sigma_matches_monte_carlo_and_grows_towards_a_frontal_view(model, camera):
    """The linearised sigma against the spread of exact P3P poses of noisy dots (an oblique view,
    where the linearisation holds), and a frontal view worse conditioned than any oblique one."""
    M, sigma_px = model.markers_hand_m, 0.3
    pose = _pose(35.0)
    predicted = rotation_sigma_deg(M, pose, sigma_px / camera.fx)
    rng = np.random.default_rng(4)
    uv = camera.project(M @ pose.rotation.T + pose.translation_m)
    errors = []
    for _ in range(400):
        sol = palm_pose_solutions(camera, M, uv + rng.normal(0, sigma_px, uv.shape), previous=pose)[0]
        errors.append(cv2.Rodrigues(sol.pose.rotation @ pose.rotation.T)[0].ravel())
    worst = math.degrees(math.sqrt(np.linalg.eigvalsh(np.cov(np.array(errors).T))[-1]))
    assert worst == pytest.approx(predicted, rel=0.2)
    # Tilts about the camera's x axis of 5, 20 and 40 degrees put the back of the hand 4, 11 and
    # 33 degrees from facing the camera (BASE itself is 10 degrees off).
    sigmas = [rotation_sigma_deg(M, _pose(a, axis=(1.0, 0.0, 0.0)), sigma_px / camera.fx)
              for a in (5.0, 20.0, 40.0)]
    assert sigmas[0] > sigmas[1] > sigmas[2]
    assert sigmas[0] > WristPrior().gate_deg > sigmas[2]


def test_fused_pose_is_the_exact_pose_under_a_loose_prior(model, camera):
    M = model.markers_hand_m
    pose = _pose(30.0)
    xy = camera.pixel_to_normalized(camera.project(M @ pose.rotation.T + pose.translation_m))
    prediction = WristPose(cv2.Rodrigues(np.radians([2.0, -1.5, 1.0]))[0] @ pose.rotation,
                           pose.translation_m + [0.004, -0.003, 0.006])
    loose = WristPrior(rotation_sigma_deg=1e6, translation_sigma_m=1e4)
    fused = fused_pose(M, xy, prediction, 0.3 / camera.fx, loose)
    assert rotation_angle_deg(fused.rotation, pose.rotation) < 1e-6
    np.testing.assert_allclose(fused.translation_m, pose.translation_m, atol=1e-9)
    # A tight prior keeps the prediction.
    tight = WristPrior(rotation_sigma_deg=1e-6, translation_sigma_m=1e-9)
    kept = fused_pose(M, xy, prediction, 0.3 / camera.fx, tight)
    assert rotation_angle_deg(kept.rotation, prediction.rotation) < 1e-3


def test_near_frontal_the_fused_pose_beats_the_exact_one(model, camera):
    """Dots with 0.3 px noise near a frontal view, predictions off by the prior's sigma: the
    fused pose is nearer the truth than the exact P3P solution continuous with the prediction (less
    than half its error: 3.1 against 8.7 degrees median), and
    an oblique view is left exactly as measured."""
    M, prior = model.markers_hand_m, WristPrior()
    rng = np.random.default_rng(7)
    exact, fused = [], []
    for _ in range(200):
        # Tilts of 5-12 degrees about the camera's x axis: the back of the hand within 4 degrees of
        # facing the camera.
        pose = _pose(rng.uniform(5.0, 12.0), axis=(1.0, rng.uniform(-0.1, 0.1), 0.0))
        uv = camera.project(M @ pose.rotation.T + pose.translation_m) + rng.normal(0, 0.3, (3, 2))
        w = rng.normal(0, math.radians(prior.rotation_sigma_deg), 3)
        prediction = WristPose(cv2.Rodrigues(w)[0] @ pose.rotation,
                               pose.translation_m + rng.normal(0, 0.002, 3))
        try:
            measured = palm_pose_solutions(camera, M, uv, previous=prediction)[0].pose
        except TrackingError:  # noise made a triangle no pose in front of the camera projects to
            continue
        steadied = steadied_wrist(camera, M, uv, measured, prediction, prior)
        exact.append(rotation_angle_deg(measured.rotation, pose.rotation))
        fused.append(rotation_angle_deg(steadied.rotation, pose.rotation))
    assert len(exact) > 150
    assert np.median(fused) < 0.5 * np.median(exact)
    oblique = _pose(40.0)
    uv = camera.project(M @ oblique.rotation.T + oblique.translation_m)
    assert steadied_wrist(camera, M, uv, oblique, _pose(41.0), prior) is oblique


def test_a_prediction_behind_the_camera_leaves_the_measured_pose(model, camera):
    M = model.markers_hand_m
    frontal = _pose(5.0, axis=(1.0, 0.0, 0.0))
    uv = camera.project(M @ frontal.rotation.T + frontal.translation_m)
    behind = WristPose(frontal.rotation, frontal.translation_m * [1.0, 1.0, -1.0])
    assert rotation_sigma_deg(M, frontal, 0.3 / camera.fx) > WristPrior().gate_deg
    assert steadied_wrist(camera, M, uv, frontal, behind, WristPrior()) is frontal
