"""The desired-pose tie-breaker task: its Jacobian against finite differences of the TCP pose, its
objective's minimiser against the closed-form twist, and its effect on a controller step."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from robots.arm import load_arm
from robots.scene import default_scene
from servo.control.controller import QPController
from servo.control.features import GripperPointFeatures
from servo.control.state import ControlState
from servo.control.tasks import PoseTask
from servo.errors import ControllerConfigError


@pytest.fixture(scope="module")
def features():
    arm = load_arm("panda")
    return GripperPointFeatures(arm, default_scene("panda").camera, "3")


def _state(features, q, T_star):
    st = ControlState(features, 0.01)
    features.update(q)
    st.q = q
    st.transform_tcp_to_world_star = T_star
    return st


def test_tcp_jacobian_is_the_local_twist_of_finite_differences(features):
    """``log6(T(q)⁻¹ T(q + h dq)) / h`` equals ``J_local dq`` to O(h)."""
    arm = features.arm
    rng = np.random.default_rng(0)
    q = np.array(arm.q_rest) + rng.normal(0, 0.1, arm.nq)
    dq = rng.normal(0, 1.0, arm.nq)
    features.update(q)
    J, T0 = features.tcp_jacobian_local.copy(), pin.SE3(features.transform_tcp_to_world)
    h = 1e-6
    features.update(q + h * dq)
    twist = pin.log6(T0.actInv(pin.SE3(features.transform_tcp_to_world))).vector / h
    np.testing.assert_allclose(J @ dq, twist, atol=1e-5)


def test_objective_minimiser_closes_the_pose_error_at_its_rate(features):
    """The least-norm minimiser of ``½ q̇ᵀ H q̇ + cᵀ q̇`` has ``J q̇ = k log6(T⁻¹ T*)``, and a small step
    along it shrinks the pose error."""
    arm = features.arm
    q = np.array(arm.q_rest)
    features.update(q)
    twist = pin.Motion(np.array([0.02, -0.01, 0.03, 0.1, -0.05, 0.08]))
    T_star = features.transform_tcp_to_world @ pin.exp6(twist).homogeneous
    task = PoseTask(gain=5.0, position_weight=3.0, orientation_weight=2.0)
    st = _state(features, q, T_star)
    H, c = task.compute_qp_objective(st)
    q_dot = -np.linalg.pinv(H) @ c
    e = task.compute_error(st)
    np.testing.assert_allclose(features.tcp_jacobian_local @ q_dot, 5.0 * e, atol=1e-9)
    st2 = _state(features, pin.integrate(arm.control_model, q, q_dot * 0.01), T_star)
    assert np.linalg.norm(task.compute_error(st2)) < np.linalg.norm(e)


def test_no_desired_pose_or_no_error_gives_no_pull(features):
    q = np.array(features.arm.q_rest)
    task = PoseTask()
    H, c = task.compute_qp_objective(_state(features, q, None))
    assert not H.any() and not c.any()
    features.update(q)
    H, c = task.compute_qp_objective(_state(features, q, features.transform_tcp_to_world.copy()))
    assert np.abs(c).max() < 1e-9 and np.abs(H).max() > 0
    with pytest.raises(ControllerConfigError):
        PoseTask(gain=-1.0)


def test_controller_adds_the_pose_objective_and_converges_to_the_pose(features):
    """The controller's QP Hessian grows by the task's ``H`` exactly, and servoing on the desired
    pose's own image with the pose task lands on that pose (1 mm, 0.1 degree)."""
    from servo.control.features import project_gripper_points

    arm = features.arm
    q = np.array(arm.q_rest)
    features.update(q)
    motion = pin.Motion(np.array([0.0, 0.03, 0.04, 0.0, 0.3, 0.1]))
    T_star = features.transform_tcp_to_world @ pin.exp6(motion).homogeneous
    s_star = project_gripper_points(features.camera, features.point_set, T_star).reshape(-1)
    plain = QPController.default(GripperPointFeatures(arm, features.camera, "3"), 0.01)
    task = PoseTask()
    posed = QPController.default(GripperPointFeatures(arm, features.camera, "3"), 0.01, pose=task)
    for ctrl in (plain, posed):
        ctrl.set_state(q, None, s_star, None, T_star)
        ctrl.build()
    H, _ = task.compute_qp_objective(posed.state)
    np.testing.assert_allclose(posed.P - plain.P, H, rtol=1e-9, atol=1e-6)
    for _ in range(300):
        q = pin.integrate(arm.control_model, q, posed.step(q, None, s_star, None, T_star).q_dot * 0.01)
    features.update(q)
    err = pin.log6(pin.SE3(features.transform_tcp_to_world).actInv(pin.SE3(T_star))).vector
    assert np.linalg.norm(err[:3]) < 1e-3 and np.degrees(np.linalg.norm(err[3:])) < 0.1
