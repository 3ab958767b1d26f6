"""Closed-loop simulation: convergence, camera model (noise, drops, latency), gripper, bad input, bench."""

from __future__ import annotations

import json

import numpy as np
import pytest

from robots.arm import load_arm
from robots.camera import look_at
from robots.errors import RobotCameraError
from robots.scene import default_scene
from servo.control.controller import QPController
from servo.control.feature_trajectory import FeatureTrajectory, feature_trajectory_from_poses
from servo.control.features import GripperPointFeatures
from servo.control.pose_trajectories import smooth_pose_trajectory
from servo.control.simulation import SimulationConfig, simulate
from servo.errors import DesiredFeatureError

DT = 0.01


@pytest.fixture(scope="module")
def world():
    arm = load_arm("panda")
    scene = default_scene("panda")
    nominal = arm.tcp_pose(arm.q_rest)
    nominal[:3, 3] += [0.03, 0.0, -0.06]
    t, poses = smooth_pose_trajectory(nominal, 3.0, DT, amplitude_m=(0.03, 0.04, 0.02),
                                      amplitude_deg=(5.0, 5.0, 8.0))
    return arm, scene, t, poses


def _run(world, name="3", config=None, solver="daqp", aperture=None):
    arm, scene, t, poses = world
    pts = arm.point_set(name)
    traj = feature_trajectory_from_poses(scene.camera, pts, t, poses, aperture_m=aperture)
    ctrl = QPController.default(GripperPointFeatures(arm, scene.camera, pts), DT, solver=solver)
    return simulate(ctrl, traj, arm.q_rest, config), traj


def test_three_points_converge_to_the_pose(world):
    log, _ = _run(world, "3", solver="osqp")
    late = log.after(1.5)
    assert log.feature_error_rms_px(late) < 0.5
    assert np.sqrt(np.mean(log.orientation_error_deg[late] ** 2)) < 0.5
    assert np.max(log.position_error_m[late]) < 1e-3
    assert log.joint_limit_violations == 0 and log.fov_violations == 0
    assert set(log.status) == {"solved"}
    # The log's pose is the forward kinematics of its q.
    arm = world[0]
    np.testing.assert_allclose(log.transform_tcp_to_world[-1], arm.tcp_pose(log.q[-1]), atol=1e-12)
    np.testing.assert_allclose(log.q[1], log.q[0] + DT * log.q_dot[0], atol=1e-15)


def test_two_points_leave_the_rotation_free(world):
    log, _ = _run(world, "2")
    late = log.after(1.5)
    assert log.feature_error_rms_px(late) < 0.5                  # the image is matched...
    assert np.max(log.orientation_error_deg[late]) > 1.0         # ...but not the gripper's orientation


def test_latency_and_drops_and_noise(world):
    arm, scene, t, poses = world
    log, _ = _run(world, config=SimulationConfig(latency_s=0.03, duration_s=1.0))
    k = 50
    np.testing.assert_allclose(log.s_measured_px[k], log.s_px[k - 3], atol=1e-9)
    assert np.all(np.isnan(log.s_measured_px[:3]))
    log, _ = _run(world, config=SimulationConfig(drop_probability=0.5, duration_s=2.0, seed=4))
    assert 0.35 < log.frame_received.mean() < 0.65
    log, _ = _run(world, config=SimulationConfig(noise_px=0.7, duration_s=2.0, seed=5))
    noise = (log.s_measured_px - log.s_px)[1:]
    assert np.std(noise) == pytest.approx(0.7, rel=0.1)
    log, _ = _run(world, config=SimulationConfig(camera_rate_hz=25.0, duration_s=1.0))
    assert log.frame_received.sum() == pytest.approx(26, abs=1)


def test_depth_error_is_restored_and_still_converges(world):
    log, _ = _run(world, config=SimulationConfig(depth_error=0.2))
    assert log.feature_error_rms_px(log.after(1.5)) < 1.0


def test_gripper_follows_the_commanded_aperture(world):
    arm, _, t, _ = world
    command = np.where(t < 1.0, 0.08, 0.02)
    log, _ = _run(world, aperture=command)
    speed = arm.gripper.speed_m_s
    k_close = int(1.0 / DT)
    assert log.aperture_m[k_close - 1] == pytest.approx(0.08)
    assert log.aperture_m[k_close + 5] == pytest.approx(0.08 - 5 * speed * DT)
    assert log.aperture_m[-1] == pytest.approx(0.02)


def test_bad_inputs(world):
    arm, scene, t, poses = world
    pts = arm.point_set("3")
    traj2 = feature_trajectory_from_poses(scene.camera, arm.point_set("2"), t, poses)
    ctrl = QPController.default(GripperPointFeatures(arm, scene.camera, pts), DT)
    with pytest.raises(DesiredFeatureError, match="same point set"):
        simulate(ctrl, traj2, arm.q_rest)
    outside = FeatureTrajectory(t[:2], np.full((2, 6), -50.0), np.zeros((2, 6)))
    with pytest.raises(DesiredFeatureError, match="outside"):
        simulate(ctrl, outside, arm.q_rest)
    aside = scene.camera.with_pose(look_at([1.5, 0, 1.0], [1.5, 2.0, 1.0]))
    blind = QPController.default(GripperPointFeatures(arm, aside, pts), DT)
    traj_aside = FeatureTrajectory(t[:2], np.full((2, 6), 300.0), np.zeros((2, 6)))
    with pytest.raises(RobotCameraError, match="does not see the gripper"):
        simulate(blind, traj_aside, arm.q_rest)
    far = np.stack([poses[0], poses[0]])
    far[1, 1, 3] += 2.0                                          # 2 m to the side at the second sample
    with pytest.raises(DesiredFeatureError, match="outside the image"):
        feature_trajectory_from_poses(scene.camera, pts, t[:2], far, margin_px=0)


def test_bench_servo_quick_writes_the_keys(tmp_path):
    from servo.cli import main

    out = tmp_path / "bench.json"
    assert main(["bench", "--only", "servo", "--quick", "--json", str(out)]) == 0
    data = json.loads(out.read_text())["servo"]
    keys = {"feature_error_px_rms", "orientation_error_deg_rms", "orientation_error_deg_max",
            "position_error_mm_rms", "joint_limit_violations", "fov_violations", "step_time_us_median",
            "step_time_us_p95"}
    for name in ("2", "3", "4"):
        assert keys <= set(data[name])
        assert {"osqp", "daqp", "ibvs"} <= set(data[name]["backends"])
        assert data[name]["backends"]["osqp"]["solve_time_us_median"] > 0
        assert data[name]["joint_limit_violations"] == 0 and data[name]["fov_violations"] == 0
    assert data["3"]["orientation_error_deg_rms"] < 0.5
    assert data["3"]["feature_error_px_rms"] < 0.5
