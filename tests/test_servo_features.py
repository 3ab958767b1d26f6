"""Interaction matrix and image Jacobian of the gripper points, desired features."""

from __future__ import annotations

import numpy as np
import pytest

from handposture.so3 import skew
from robots.arm import load_arm
from robots.camera import look_at
from robots.scene import default_scene
from servo.control.feature_trajectory import FeatureTrajectory, feature_trajectory_from_poses
from servo.control.features import GripperPointFeatures, point_interaction_matrix, project_gripper_points
from servo.errors import DesiredFeatureError, FeatureVisibilityError


def _textbook(x, y, Z):
    # Chaumette & Hutchinson, "Visual servo control, Part I", IEEE RAM 2006, eq. (11).
    return np.array([[-1 / Z, 0, x / Z, x * y, -(1 + x**2), y],
                     [0, -1 / Z, y / Z, 1 + y**2, -x * y, -x]])


@pytest.mark.parametrize("x, y, Z", [(0.0, 0.0, 1.0), (0.21, -0.13, 0.7), (-0.4, 0.35, 2.5)])
def test_interaction_matrix_textbook(x, y, Z):
    np.testing.assert_allclose(point_interaction_matrix(x, y, Z), _textbook(x, y, Z), rtol=0, atol=1e-15)


def test_interaction_matrix_is_the_rate_under_camera_motion():
    # A static point P (camera frame); the camera moves with twist (v, w): dP/dt = -v - w x P.
    rng = np.random.default_rng(3)
    for _ in range(5):
        P = np.r_[rng.uniform(-0.3, 0.3, 2), rng.uniform(0.5, 2.0)]
        twist = rng.normal(size=6)
        dt = 1e-7
        P2 = P + dt * (-twist[:3] - np.cross(twist[3:], P))
        rate = (P2[:2] / P2[2] - P[:2] / P[2]) / dt
        L = point_interaction_matrix(P[0] / P[2], P[1] / P[2], P[2])
        np.testing.assert_allclose(L @ twist, rate, rtol=1e-5, atol=1e-6)


def test_interaction_matrix_matches_machinevision_toolbox():
    mvt = pytest.importorskip("machinevisiontoolbox", reason="machinevision-toolbox-python not installed "
                              "(test extra); it gives the outside check of the interaction matrix")
    f, pp = 800.0, (320.0, 240.0)
    cam = mvt.CentralCamera(f=f, rho=1, imagesize=(640, 480), pp=pp)
    for u, v, Z in [(400.0, 300.0, 1.5), (12.0, 470.0, 0.6), (320.0, 240.0, 3.0)]:
        ours = f * point_interaction_matrix((u - pp[0]) / f, (v - pp[1]) / f, Z)
        np.testing.assert_allclose(ours, cam.visjac_p(np.array([u, v]), Z), rtol=1e-12, atol=1e-9)


def test_point_behind_camera_rejected():
    with pytest.raises(FeatureVisibilityError, match="behind the camera"):
        point_interaction_matrix(0.1, 0.1, -0.5)


@pytest.mark.parametrize("robot, name", [("panda", "2"), ("panda", "3"), ("panda", "4"), ("ur5", "3")])
def test_image_jacobian_vs_finite_differences(robot, name):
    arm = load_arm(robot)
    scene = default_scene(robot)
    f = GripperPointFeatures(arm, scene.camera, name)
    rng = np.random.default_rng(7)
    for _ in range(3):
        q = np.array(arm.q_rest) + rng.uniform(-0.15, 0.15, arm.nq)
        f.update(q)
        J = f.jacobian_px.copy()
        s0 = f.s_px.copy()
        np.testing.assert_allclose(s0, scene.camera.project_world(
            arm.point_set(name).points_world(arm.tcp_pose(q))).ravel(), atol=1e-9)
        num = np.zeros_like(J)
        for i in range(arm.nq):
            dq = np.zeros(arm.nq)
            dq[i] = 1e-6
            f.update(q + dq)
            sp = f.s_px.copy()
            f.update(q - dq)
            num[:, i] = (sp - f.s_px) / 2e-6
        np.testing.assert_allclose(J, num, rtol=1e-6, atol=1e-4)


def test_image_jacobian_is_L_times_point_twist_times_frame_jacobian():
    # Assemble ds/dq literally from the interaction matrix, the camera twist of each point and
    # Pinocchio's LOCAL_WORLD_ALIGNED TCP Jacobian, and compare with the vectorised implementation.
    import pinocchio as pin

    arm = load_arm("panda")
    cam = default_scene("panda").camera
    f = GripperPointFeatures(arm, cam, "3")
    q = np.array(arm.q_rest) + 0.05
    f.update(q)
    data = arm.control_model.createData()
    J = pin.computeFrameJacobian(arm.control_model, data, q, arm.tcp_frame_id, pin.LOCAL_WORLD_ALIGNED)
    T = data.oMf[arm.tcp_frame_id]
    R_cw = cam.transform_world_to_camera[:3, :3]
    K2 = cam.camera_matrix[:2, :2]
    rows = []
    for p in arm.point_set("3").points_tcp_m:
        r = T.rotation @ p
        pc = cam.world_to_camera(T.rotation @ p + T.translation)
        twist = np.vstack([-R_cw @ (J[:3] - skew(r) @ J[3:]), np.zeros((3, arm.nq))])
        rows.append(K2 @ _textbook(pc[0] / pc[2], pc[1] / pc[2], pc[2]) @ twist)
    np.testing.assert_allclose(f.jacobian_px, np.vstack(rows), rtol=1e-10, atol=1e-8)


def test_depth_scale_scales_the_translational_part():
    arm = load_arm("panda")
    cam = default_scene("panda").camera
    exact = GripperPointFeatures(arm, cam, "3")
    biased = GripperPointFeatures(arm, cam, "3", depth_scale=2.0)
    q = np.array(arm.q_rest)
    exact.update(q)
    biased.update(q)
    np.testing.assert_allclose(biased.jacobian_px, exact.jacobian_px / 2.0, rtol=1e-12)
    np.testing.assert_allclose(biased.s_px, exact.s_px)


def test_features_raise_when_camera_looks_away():
    arm = load_arm("panda")
    cam = default_scene("panda").camera
    away = cam.with_pose(look_at([1.5, 0, 1.0], [3.0, 0, 1.0]))
    with pytest.raises(FeatureVisibilityError, match="behind the robot camera"):
        GripperPointFeatures(arm, away, "3").update(np.array(arm.q_rest))


def test_desired_features_and_rate_from_poses():
    # A joint-space motion q(t) = q0 + t qd: the pose trajectory's feature rate must equal J_s(q) qd.
    arm = load_arm("panda")
    cam = default_scene("panda").camera
    pts = arm.point_set("3")
    qd = 0.4 * np.array([0.1, 0.05, 0.08, 0.1, -0.1, 0.05, 0.2])
    t = np.linspace(0.0, 1.0, 201)
    poses = np.stack([arm.tcp_pose(arm.q_rest + tk * qd) for tk in t])
    traj = feature_trajectory_from_poses(cam, pts, t, poses, aperture_m=np.full(t.size, 0.04))
    f = GripperPointFeatures(arm, cam, pts)
    for k in (0, 57, 200):
        f.update(arm.q_rest + t[k] * qd)
        np.testing.assert_allclose(traj.s_px[k], f.s_px, atol=1e-9)
        np.testing.assert_allclose(traj.s_dot_px_s[k], f.jacobian_px @ qd, rtol=1e-3, atol=2e-3)
    s, sd = traj.at(0.5 * (t[10] + t[11]))
    np.testing.assert_allclose(s, 0.5 * (traj.s_px[10] + traj.s_px[11]))
    assert traj.aperture_at(0.3) == pytest.approx(0.04)
    np.testing.assert_allclose(traj.pose_at(t[57]), poses[57], atol=1e-12)
    np.testing.assert_allclose(project_gripper_points(cam, pts, poses[3]), traj.s_px[3])


def test_desired_feature_outside_image_or_behind_camera():
    arm = load_arm("panda")
    cam = default_scene("panda").camera
    pts = arm.point_set("3")
    T = arm.tcp_pose(arm.q_rest)
    far_left = T.copy()
    far_left[:3, 3] += [0.0, 1.5, 0.0]
    with pytest.raises(DesiredFeatureError, match="outside the image"):
        project_gripper_points(cam, pts, far_left, margin_px=0.0)
    behind = T.copy()
    behind[:3, 3] = cam.transform_camera_to_world[:3, 3] - 0.5 * cam.transform_camera_to_world[:3, 2]
    with pytest.raises(DesiredFeatureError, match="behind the robot camera"):
        project_gripper_points(cam, pts, behind)
    with pytest.raises(DesiredFeatureError, match="strictly increasing"):
        FeatureTrajectory(np.array([0.0, 0.0]), np.zeros((2, 6)), np.zeros((2, 6)))
    traj = FeatureTrajectory(np.array([0.0, 1.0]), np.full((2, 6), 700.0), np.zeros((2, 6)))
    with pytest.raises(DesiredFeatureError, match="outside the 640x480 image"):
        traj.check_in_image(cam)


def test_depth_scale_set_after_construction_applies():
    # The simulation sets depth_scale on an existing feature model to emulate a depth error.
    arm = load_arm("panda")
    cam = default_scene("panda").camera
    f = GripperPointFeatures(arm, cam, "3")
    q = np.array(arm.q_rest)
    f.update(q)
    exact = f.jacobian_px.copy()
    f.depth_scale = 1.25
    f.update(q)
    np.testing.assert_allclose(f.jacobian_px, exact / 1.25, rtol=1e-12)
    with pytest.raises(DesiredFeatureError, match="positive"):
        f.depth_scale = 0.0
