"""Counting the steps and runs a servo log spends on another pose with nearly the same image."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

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
