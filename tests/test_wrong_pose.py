"""Counting the steps and runs a servo log spends on another pose with nearly the same image."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pytest

from servo.experiments.grasp_judgement import WRONG_POSE_DEG, WRONG_POSE_IMAGE_PX, wrong_pose_events


def _log(image_px, position_mm, orientation_deg):
    n = len(image_px)
    # Three points, every coordinate error equal: the per-step RMS point error is sqrt(2) e.
    e = np.repeat(np.asarray(image_px, float)[:, None] / np.sqrt(2), 6, axis=1)
    return SimpleNamespace(desired_transform_tcp_to_world=np.tile(np.eye(4), (n, 1, 1)), feature_error_px=e,
                           position_error_m=np.asarray(position_mm, float) / 1000,
                           orientation_error_deg=np.asarray(orientation_deg, float))


def test_runs_of_small_image_error_turned_from_the_pose_are_counted():
    img = [1, 1, 1, 10, 1, 1, 1, 1]
    pos = [5, 50, 5, 5, 5, 5, 5, 5]
    rot = [0, 0, 30, 30, 30, 0, 30, 0]
    # Step 1 (a position offset only: not counted), 2 (turned, image matches), 3 (image off: not
    # counted), 4 (turned again), 6 (turned).
    assert wrong_pose_events(_log(img, pos, rot)) == (3, 3)


def test_thresholds_and_a_log_without_desired_poses():
    just = _log([WRONG_POSE_IMAGE_PX], [0.0], [WRONG_POSE_DEG + 0.1])
    assert wrong_pose_events(just) == (1, 1)
    assert wrong_pose_events(_log([WRONG_POSE_IMAGE_PX + 0.01], [0.0], [90.0])) == (0, 0)
    assert wrong_pose_events(_log([0.0], [100.0], [WRONG_POSE_DEG])) == (0, 0)
    assert wrong_pose_events(SimpleNamespace(desired_transform_tcp_to_world=None)) == (0, 0)


def _scene_pose():
    """The Panda's 3- and 4-point sets, the default scene's robot camera and a TCP pose it sees."""
    from robots.arm import load_arm
    from robots.scene import default_scene

    arm, scene = load_arm("panda"), default_scene("panda")
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])                    # pointing down
    T[:3, 3] = scene.table.center_m + np.array([0.0, 0.0, scene.table.size_m[2] / 2 + 0.25])
    return arm, scene.camera, T


def _branch_log(camera, pts, T_star, T):
    """A one-step log: desired pose ``T_star``, gripper at ``T``, errors from their projections."""
    from handposture.so3 import angle

    s_star = camera.project_world(pts @ T_star[:3, :3].T + T_star[:3, 3]).reshape(1, -1)
    s = camera.project_world(pts @ T[:3, :3].T + T[:3, 3]).reshape(1, -1)
    return SimpleNamespace(desired_transform_tcp_to_world=T_star[None], transform_tcp_to_world=T[None],
                           s_star_px=s_star, feature_error_px=s - s_star,
                           orientation_error_deg=np.degrees(angle(T_star[:3, :3], T[:3, :3]))[None])


@pytest.mark.parametrize("feature_set", ["3", "4"])
def test_the_branch_test_finds_the_other_poses_of_the_image_and_spares_a_converging_gripper(feature_set):
    """OpenCV's poses of the desired image include the desired pose; a gripper on another of them
    (the image matched, the pose turned) is counted, a gripper turned the same amount towards the
    desired pose is not (the plain thresholds count both)."""
    from handposture.so3 import angle, exp
    from servo.experiments.pose_branches import pose_branches

    arm, camera, T_star = _scene_pose()
    pts = arm.point_set(feature_set).points_tcp_m
    s_star = camera.project_world(pts @ T_star[:3, :3].T + T_star[:3, 3])
    branches = pose_branches(camera, pts, s_star)
    gaps = np.degrees(angle(branches[:, :3, :3], T_star[:3, :3]))
    assert np.min(gaps) < 1e-4                               # the desired pose is one of them
    others = branches[gaps > WRONG_POSE_DEG]
    assert len(others) >= 1                                  # the ambiguity is there to find
    wrong = _branch_log(camera, pts, T_star, others[0])
    # Exact for three points; four coplanar ones' second pose is the near-ambiguity (IPPE), 2 px here.
    rms_px = float(np.sqrt(np.mean(wrong.feature_error_px ** 2) * 2))
    assert rms_px < (0.5 if feature_set == "3" else WRONG_POSE_IMAGE_PX)
    assert wrong_pose_events(wrong, camera, pts) == (1, 1)
    # The same rotation gap, but a tenth of it left to go on the way back: on the desired branch.
    w = pin.log3(T_star[:3, :3].T @ others[0][:3, :3])
    near = T_star.copy()
    near[:3, :3] = T_star[:3, :3] @ exp(0.1 * w)
    near_log = _branch_log(camera, pts, T_star, near)
    near_log.orientation_error_deg[:] = 2 * WRONG_POSE_DEG    # past the plain threshold
    near_log.feature_error_px[:] = 0.0
    assert wrong_pose_events(near_log) == (1, 1)
    assert wrong_pose_events(near_log, camera, pts) == (0, 0)
