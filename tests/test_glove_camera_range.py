"""The glove camera's stated range: poses drawn within it, a range that loses the hand refused."""

from __future__ import annotations

import math

import numpy as np
import pytest

from handposture import so3
from servo.cli import main
from servo.errors import SetupFileError
from servo.experiments.trial_config import TrialConfig
from servo.experiments.trials import run_trial, trial_glove_camera
from servo.teleop.mapping import check_hand_camera_range, load_setup


def _setup_file(tmp_path, position_range_m, aim_range_deg):
    path = tmp_path / f"setup_{position_range_m}_{aim_range_deg}.toml"
    path.write_text(f"[hand_camera]\nposition_range_m = {position_range_m}\n"
                    f"aim_range_deg = {aim_range_deg}\n")
    return str(path)


def test_drawn_poses_stay_within_the_range(tmp_path):
    setup = load_setup(_setup_file(tmp_path, 0.04, 6.0))
    T0 = np.asarray(setup.transform_handcam_to_operator)
    rng = np.random.default_rng(1)
    for _ in range(200):
        T = setup.hand_camera_pose(rng)
        assert np.all(np.abs(T[:3, 3] - T0[:3, 3]) <= 0.04 + 1e-12)
        turn = T0[:3, :3].T @ T[:3, :3]
        assert math.degrees(float(so3.angle(turn))) <= 6.0 + 1e-9
        assert abs(float(so3.log(turn)[2])) < 1e-9  # turned about an axis across the view
    default = load_setup(None)
    assert np.array_equal(default.hand_camera_pose(rng), default.transform_handcam_to_operator)


def test_a_range_that_loses_the_hand_is_refused_with_the_range_named(tmp_path, capsys):
    camera = TrialConfig().glove_camera
    check_hand_camera_range(load_setup(_setup_file(tmp_path, 0.04, 6.0)), camera)  # fits
    with pytest.raises(SetupFileError, match="aim_range_deg = 40"):
        check_hand_camera_range(load_setup(_setup_file(tmp_path, 0.0, 40.0)), camera)
    wide = _setup_file(tmp_path, 0.5, 0.0)
    assert main(["trials", "--n", "2", "--setup", wide, "--no-results", "--vision", "truth"]) == 2
    err = capsys.readouterr().err.strip()
    assert "position_range_m = 0.5" in err and len(err.splitlines()) == 1


def test_each_trial_draws_its_glove_camera_and_still_grasps(tmp_path):
    path = _setup_file(tmp_path, 0.04, 5.0)
    setup = load_setup(path)
    config = TrialConfig(feature_sets=("3",), vision="truth", setup_path=path)
    poses = [trial_glove_camera(seed, config, setup).transform_camera_to_world for seed in (0, 1)]
    assert not np.allclose(poses[0], poses[1])
    plain = TrialConfig()
    assert trial_glove_camera(0, plain, load_setup(None)) is plain.glove_camera
    result = run_trial(0, config)[0]
    assert result.success, result.reason
