"""The table limit: its rows are the guard points' vertical velocity (finite differences), and a
desired pose below the table top leaves every guard point above it, where without the limit the
gripper goes through."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from robots.arm import load_arm
from robots.scene import default_scene
from servo.control.controller import QPController
from servo.control.features import GripperPointFeatures
from servo.control.limits import TableLimit
from servo.errors import ControllerConfigError

DT = 0.01
GUARDS = np.array([[0.0, 0.0, 0.0], [0.0, 0.04, 0.01], [0.0, -0.04, 0.01], [0.03, 0.0, -0.05]])


@pytest.fixture(scope="module")
def setup():
    return load_arm("panda"), default_scene("panda")


def test_rows_are_the_vertical_velocity_of_the_guard_points(setup):
    arm, scene = setup
    f = GripperPointFeatures(arm, scene.camera, "3")
    limit = TableLimit(GUARDS, floor_z_m=0.0)
    q = np.array(arm.q_rest) + 0.05
    f.update(q)

    class State:
        features, dt_s = f, DT

    A, lower, upper = limit.compute_bounds(State)
    z0 = limit.heights_m(f.transform_tcp_to_world)
    eps = 1e-6
    for j in range(arm.nq):
        dq = np.zeros(arm.nq)
        dq[j] = eps
        f.update(pin.integrate(arm.control_model, q, dq))
        fd = (limit.heights_m(f.transform_tcp_to_world) - z0) / eps
        np.testing.assert_allclose(A[:, j], fd, atol=1e-5)
    assert np.allclose(lower, 0.5 / DT * (0.003 - z0)) and np.all(upper > 1e20)


def _drive_down(setup, table: TableLimit | None) -> float:
    """Servo 3 points towards the rest pose moved 0.3 m down; the lowest guard height reached."""
    arm, scene = setup
    f = GripperPointFeatures(arm, scene.camera, "3")
    q = np.array(arm.q_rest)
    f.update(q)
    T_goal = f.transform_tcp_to_world.copy()
    T_goal[2, 3] -= 0.3
    s_star = f.project(T_goal)
    ctrl = QPController.default(f, DT, table=table)
    probe = TableLimit(GUARDS, 0.0)
    lowest = np.inf
    for _ in range(300):
        out = ctrl.step(q, None, s_star)
        q = pin.integrate(arm.control_model, q, out.q_dot * DT)
        f.update(q)
        lowest = min(lowest, float(probe.heights_m(f.transform_tcp_to_world).min()))
    return lowest


def test_a_goal_below_the_table_is_not_reached_through_it(setup):
    arm, scene = setup
    f = GripperPointFeatures(arm, scene.camera, "3")
    f.update(np.array(arm.q_rest))
    floor = float(TableLimit(GUARDS, 0.0).heights_m(f.transform_tcp_to_world).min()) - 0.1
    free = _drive_down(setup, None)
    held = _drive_down(setup, TableLimit(GUARDS, floor, margin_m=0.003))
    assert free < floor - 0.05                 # without the limit the gripper goes through
    assert held >= floor + 0.003 - 1e-4        # with it every guard point stays above


def test_bad_parameters_are_refused():
    with pytest.raises(ControllerConfigError):
        TableLimit(np.full((2, 3), np.nan), 0.0)
    with pytest.raises(ControllerConfigError):
        TableLimit(GUARDS, 0.0, margin_m=-1.0)
    with pytest.raises(ControllerConfigError):
        TableLimit(GUARDS, 0.0, gain=0.0)


def test_lifted_raises_a_pose_below_the_guard_and_keeps_one_above():
    guard = TableLimit([[0.0, 0.0, 0.0], [0.0, 0.0, 0.05]], floor_z_m=0.2, margin_m=0.004)
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])  # approach down: the second point is 5 cm lower
    T[:3, 3] = [0.4, 0.1, 0.21]
    up = guard.lifted(T)
    assert float(guard.heights_m(up).min()) == pytest.approx(0.204, abs=1e-12)
    np.testing.assert_array_equal(up[:3, :3], T[:3, :3])
    np.testing.assert_array_equal(up[:2, 3], T[:2, 3])
    assert T[2, 3] == 0.21  # the input is not changed
    high = T.copy()
    high[2, 3] = 0.5
    np.testing.assert_array_equal(guard.lifted(high), high)
