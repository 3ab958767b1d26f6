"""Arms from example-robot-data, gripper, feature points, robot camera and scene."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from handposture.camera import PinholeCamera, save_calibration
from robots.arm import load_arm, robot_names
from robots.camera import check_sees_points, look_at, robot_camera
from robots.description import example_robot_data_dir, package_dir
from robots.errors import RobotCameraError, RobotDataError, RobotNotFoundError
from robots.feature_points import FeaturePointSet
from robots.scene import default_scene


def _urdf_limits(urdf: Path, joints) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    root = ET.parse(urdf).getroot()
    by_name = {j.get("name"): j.find("limit") for j in root.findall("joint")}
    lim = [by_name[j] for j in joints]
    return (np.array([float(x.get("lower")) for x in lim]), np.array([float(x.get("upper")) for x in lim]),
            np.array([float(x.get("velocity")) for x in lim]))


def test_share_folder_found_without_environment(monkeypatch):
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    share = example_robot_data_dir()
    assert (share / "robots" / "panda_description" / "urdf" / "panda.urdf").is_file()
    assert package_dir() == share.parent


@pytest.mark.parametrize("name", ["panda", "ur5"])
def test_limits_are_the_urdf_ones(name):
    arm = load_arm(name)
    lower, upper, velocity = _urdf_limits(arm.urdf_path, arm.arm_joints)
    np.testing.assert_allclose(arm.limits.lower_rad, lower)
    np.testing.assert_allclose(arm.limits.upper_rad, upper)
    np.testing.assert_allclose(arm.limits.velocity_rad_s, velocity)
    assert arm.nq == len(arm.arm_joints) == (7 if name == "panda" else 6)
    assert np.all(arm.q_rest >= arm.limits.lower_rad) and np.all(arm.q_rest <= arm.limits.upper_rad)


@pytest.mark.parametrize("name", ["panda", "ur5"])
def test_meshes_resolve(name):
    arm = load_arm(name)
    meshes = [g.meshPath for g in arm.visual_model.geometryObjects
              if g.meshPath.endswith((".dae", ".stl", ".obj"))]
    if name == "panda":
        assert meshes
    assert all(Path(p).is_file() for p in meshes)


def test_panda_tcp_matches_franka_kinematics():
    # Franka's published kinematics at q = 0: flange at x = a4 + a5 + a7 = 0.088, z = d1 + d3 + d5 - d_F
    # = 0.333 + 0.316 + 0.384 - 0.107; the hand TCP is 0.1034 further along the flange z (pointing down).
    arm = load_arm("panda")
    T = arm.tcp_pose(np.zeros(7))
    np.testing.assert_allclose(T[:3, 3], [0.088, 0.0, 0.926 - 0.1034], atol=1e-6)
    np.testing.assert_allclose(T[:3, 2], [0.0, 0.0, -1.0], atol=1e-9)


def test_ur5_tcp_is_offset_from_tool0():
    import pinocchio as pin

    arm = load_arm("ur5")
    q = np.array([0.3, -1.2, 1.4, -1.0, -1.5, 0.4])
    data = arm.model.createData()
    pin.framesForwardKinematics(arm.model, data, arm.full_configuration(q))
    tool0 = data.oMf[arm.model.getFrameId("tool0")].homogeneous
    expected = tool0 @ np.r_[0.0, 0.0, 0.06, 1.0]
    np.testing.assert_allclose(arm.tcp_pose(q)[:3, 3], expected[:3], atol=1e-12)


def test_unknown_robot_names_the_choices():
    with pytest.raises(RobotNotFoundError, match="choose from"):
        load_arm("kuka")
    assert set(robot_names()) >= {"panda", "ur5"}


def test_gripper_follows_aperture_at_finger_speed():
    arm = load_arm("panda")
    g = arm.gripper
    assert (g.aperture_min_m, g.aperture_max_m) == pytest.approx((0.0, 0.08))
    a = 0.08
    a = g.follow(a, 0.0, 0.01)
    assert a == pytest.approx(0.08 - g.speed_m_s * 0.01)
    for _ in range(100):
        a = g.follow(a, 0.03, 0.01)
    assert a == pytest.approx(0.03)
    q_full = arm.full_configuration(arm.q_rest, 0.05)
    assert q_full[list(g.finger_q_index)].sum() == pytest.approx(0.05)
    assert g.clip(0.2) == pytest.approx(0.08)


@pytest.mark.parametrize("name", ["panda", "ur5"])
def test_feature_point_sets(name):
    arm = load_arm(name)
    assert {s.count for s in arm.point_sets.values()} == {2, 3, 4}
    three = arm.point_set("3").points_tcp_m
    assert np.linalg.norm(np.cross(three[1] - three[0], three[2] - three[0])) > 1e-4
    with pytest.raises(RobotDataError, match="no feature point set"):
        arm.point_set("5")


def test_collinear_three_points_rejected():
    with pytest.raises(RobotDataError, match="collinear"):
        FeaturePointSet("3", [[0, 0, 0], [0.1, 0, 0], [0.2, 0, 0]])


def test_look_at_points_the_optical_axis():
    T = look_at([1.0, 0.5, 1.0], [0.2, 0.1, 0.3])
    cam = PinholeCamera(np.array([[800.0, 0, 320], [0, 800.0, 240], [0, 0, 1]]), np.zeros(5), 640, 480, T)
    np.testing.assert_allclose(cam.project_world(np.array([0.2, 0.1, 0.3])), [320.0, 240.0], atol=1e-9)
    # World up appears towards the top of the image (smaller v).
    above = cam.project_world(np.array([0.2, 0.1, 0.4]))
    assert above[1] < 240.0


@pytest.mark.parametrize("name", ["panda", "ur5"])
def test_scene_camera_frames_the_workspace(name):
    scene = default_scene(name)
    cam = scene.camera
    uv = cam.project_world(scene.workspace.corners())
    assert np.all(cam.in_image(uv))
    span = (uv.max(0) - uv.min(0)) / [cam.width_px, cam.height_px]
    assert max(span) == pytest.approx(0.9, abs=1e-3)
    arm = load_arm(name)
    for points in arm.point_sets.values():
        check_sees_points(cam, points.points_world(arm.tcp_pose(arm.q_rest)))


def test_calibration_without_pose_is_refused(tmp_path):
    cam = PinholeCamera(np.array([[800.0, 0, 320], [0, 800.0, 240], [0, 0, 1]]), np.zeros(5), 640, 480)
    path = tmp_path / "calib.yaml"
    save_calibration(cam, path)
    with pytest.raises(RobotCameraError, match="camera_pose"):
        robot_camera(path)
    with pytest.raises(RobotCameraError, match="camera_pose"):
        default_scene("panda", camera=path)
    posed = cam.with_pose(look_at([1.5, 0, 1.0], [0.4, 0, 0.4]))
    save_calibration(posed, path)
    np.testing.assert_allclose(default_scene("panda", camera=path).camera.transform_camera_to_world,
                               posed.transform_camera_to_world, atol=1e-12)


def test_camera_that_does_not_see_the_gripper():
    arm = load_arm("panda")
    scene = default_scene("panda")
    pts = arm.point_set("3").points_world(arm.tcp_pose(arm.q_rest))
    away = scene.camera.with_pose(look_at([1.5, 0, 1.0], [3.0, 0, 1.0]))      # looking away
    with pytest.raises(RobotCameraError, match="behind the robot camera"):
        check_sees_points(away, pts)
    aside = scene.camera.with_pose(look_at([1.5, 0, 1.0], [1.5, 2.0, 1.0]))   # gripper out of the image
    with pytest.raises(RobotCameraError, match="does not see the gripper"):
        check_sees_points(aside, pts)
