"""QP controller (tasks, limits, back ends, fallbacks) and the IBVS baseline."""

from __future__ import annotations

import numpy as np
import pytest
import qpsolvers

from robots.arm import load_arm
from robots.scene import default_scene
from servo.control.controller import QPController
from servo.control.features import GripperPointFeatures
from servo.control.ibvs import IBVSController
from servo.control.qp import Solution
from servo.control.state import SolveStatus
from servo.control.tasks import DampingTask, Objective, PostureTask
from servo.errors import ControllerConfigError, UnknownSolverError

DT = 0.01


@pytest.fixture(scope="module")
def setup():
    arm = load_arm("panda")
    scene = default_scene("panda")
    return arm, scene


def _controller(setup, solver="osqp", name="3", **kw):
    arm, scene = setup
    return QPController.default(GripperPointFeatures(arm, scene.camera, name), DT, solver=solver, **kw)


def _target(setup, name="3", dq=None):
    arm, scene = setup
    f = GripperPointFeatures(arm, scene.camera, name)
    f.update(np.array(arm.q_rest) + (0.0 if dq is None else dq))
    return f.s_px.copy()


@pytest.mark.parametrize("solver", ["osqp", "daqp", "qpsolvers:osqp", "qpsolvers:daqp"])
def test_inactive_limits_give_the_least_squares_solution(setup, solver):
    arm, _ = setup
    ctrl = _controller(setup, solver)
    q = np.array(arm.q_rest)
    s_star = _target(setup, dq=np.full(7, 0.002))
    s_dot = np.linspace(-3, 3, 6)
    out = ctrl.step(q, None, s_star, s_dot)
    assert out.status == SolveStatus.SOLVED
    # Closed form of  |J q̇ - b|² + w_p |q̇ - k (q_ref - q)|² + w_d |q̇|²  (weights of the default tasks).
    J = ctrl.features.jacobian_px
    b = s_dot - 10.0 * (ctrl.features.s_px - s_star)
    posture = next(task for task in ctrl.tasks if isinstance(task, PostureTask))
    damping = next(task for task in ctrl.tasks if isinstance(task, DampingTask))
    H = J.T @ J + (posture.weight + damping.weight) * np.eye(7)
    expected = np.linalg.solve(H, J.T @ b + posture.weight * posture.gain * (arm.q_rest - q))
    # OSQP (first order) is looser in the low-weight null-space direction than the active-set DAQP.
    tol = 1e-2 if "osqp" in solver else 1e-7
    np.testing.assert_allclose(out.q_dot, expected, rtol=0, atol=tol * np.abs(expected).max())
    np.testing.assert_allclose(J @ out.q_dot, J @ expected, rtol=0, atol=tol * np.abs(J @ expected).max())
    # The same QP as a qpsolvers.Problem.
    x = qpsolvers.solve_problem(ctrl.problem(), solver="daqp").x
    np.testing.assert_allclose(x, expected, rtol=1e-6, atol=1e-8)


@pytest.mark.parametrize("solver", ["osqp", "daqp"])
def test_velocity_and_fov_limits_hold(setup, solver):
    arm, scene = setup
    ctrl = _controller(setup, solver, fov_margin_px=20.0)
    q = np.array(arm.q_rest)
    ctrl.features.update(q)
    s_star = ctrl.features.s_px.copy()
    s_star[1::2] = -200.0                  # far above the image: the FoV limit must stop the motion
    out = ctrl.step(q, None, s_star)
    assert out.status == SolveStatus.SOLVED
    v = arm.limits.velocity_rad_s
    assert np.all(np.abs(out.q_dot) <= v * (1 + 1e-4) + 1e-6)
    predicted = ctrl.features.s_px + ctrl.features.jacobian_px @ out.q_dot * DT
    assert np.all(predicted[1::2] >= 20.0 - 0.5 - 1e-2)
    assert np.any(predicted[1::2] < ctrl.features.s_px[1::2] - 1e-3)     # it did move towards the target


def test_position_limit_over_next_step(setup):
    arm, _ = setup
    ctrl = _controller(setup, "daqp")
    q = np.array(arm.q_rest)
    q[3] = arm.limits.upper_rad[3] - 1e-3          # joint 4 almost at its upper limit
    out = ctrl.step(q, None, _target(setup, dq=np.r_[0, 0, 0, 0.3, 0, 0, 0]))
    assert q[3] + out.q_dot[3] * DT <= arm.limits.upper_rad[3] + 1e-9


def test_infeasible_fov_is_relaxed_then_stopped(setup):
    arm, _ = setup
    ctrl = _controller(setup, "daqp", fov_margin_px=100.0)
    q = np.array(arm.q_rest)             # the rest-pose features lie within 100 px of the top border
    out = ctrl.step(q, None, _target(setup))
    assert out.status == SolveStatus.RELAXED_FOV
    assert np.all(np.isfinite(out.q_dot))
    ctrl.backend.solve = lambda problem: Solution(None, "failed", False)   # a back end that always fails
    out = ctrl.step(q, None, _target(setup))
    assert out.status == SolveStatus.STOPPED
    np.testing.assert_array_equal(out.q_dot, 0.0)


def test_osqp_is_set_up_once_and_warm_started(setup, monkeypatch):
    import osqp

    calls = []
    original = osqp.OSQP.setup

    def counting_setup(self, *args, **kwargs):
        calls.append(1)
        return original(self, *args, **kwargs)

    monkeypatch.setattr(osqp.OSQP, "setup", counting_setup)
    arm, _ = setup
    ctrl = _controller(setup, "osqp")
    q = np.array(arm.q_rest)
    s_star = _target(setup, dq=np.full(7, 0.01))
    for _ in range(20):
        out = ctrl.step(q, None, s_star)
        q = q + out.q_dot * DT
    assert len(calls) == 1
    assert ctrl.backend.options["warm_starting"] is True


def test_unknown_solver_and_bad_parameters(setup):
    with pytest.raises(UnknownSolverError, match="choose one of"):
        _controller(setup, "gurobi_magic")
    with pytest.raises(ControllerConfigError):
        _controller(setup, gain=-1.0)
    with pytest.raises(ControllerConfigError, match="margin"):
        _controller(setup, fov_margin_px=400.0)


def test_point_behind_camera_gives_stop_not_exception(setup):
    from robots.camera import look_at

    arm, scene = setup
    away = scene.camera.with_pose(look_at([1.5, 0, 1.0], [3.0, 0, 1.0]))
    ctrl = QPController.default(GripperPointFeatures(arm, away, "3"), DT)
    out = ctrl.step(np.array(arm.q_rest), None, np.zeros(6))
    assert out.status == SolveStatus.STOPPED


def test_ibvs_is_the_pseudo_inverse_law(setup):
    arm, scene = setup
    f = GripperPointFeatures(arm, scene.camera, "2")
    ibvs = IBVSController(f, DT, gain=5.0, scale_to_velocity_limits=False)
    q = np.array(arm.q_rest)
    s_star = _target(setup, "2", dq=np.full(7, 0.01))
    s_dot = np.array([1.0, -2.0, 0.5, 0.3])
    out = ibvs.step(q, None, s_star, s_dot)
    f.update(q)
    expected = np.linalg.pinv(f.jacobian_px) @ (s_dot - 5.0 * (f.s_px - s_star))
    np.testing.assert_allclose(out.q_dot, expected, rtol=1e-8, atol=1e-10)
    assert out.status == SolveStatus.UNCONSTRAINED


@pytest.mark.parametrize("solver", ["osqp", "daqp", "qpsolvers:daqp"])
def test_every_back_end_returns_a_frozen_solution(setup, solver):
    import dataclasses

    from servo.control.qp import INF, Problem, QPBackend, make_backend

    backend = make_backend(solver)
    assert isinstance(backend, QPBackend)
    # min ½ |x|² - x_0  s.t.  -1 <= x <= 1, x_0 + x_1 <= 0.5: the solution is (0.75, -0.25).
    P, c = np.eye(2), np.array([-1.0, 0.0])
    A = np.array([[1.0, 1.0]])
    problem = Problem(P, c, A, np.array([-1.0, -1.0, -INF]), np.array([1.0, 1.0, 0.5]))
    solution = backend.solve(problem)
    assert solution.found and isinstance(solution.status, str) and solution.status
    np.testing.assert_allclose(solution.x, [0.75, -0.25], atol=1e-4)
    with pytest.raises(dataclasses.FrozenInstanceError):
        solution.found = False
    infeasible = Problem(P, c, A, np.array([-1.0, -1.0, 3.0]), np.array([1.0, 1.0, 4.0]))  # x_0 + x_1 <= 2
    failed = backend.solve(infeasible)
    assert not failed.found and failed.x is None


def test_tasks_give_objectives_and_limits_give_bounds_of_one_shape(setup):
    ctrl = _controller(setup)
    arm, _ = setup
    ctrl.set_state(np.array(arm.q_rest), None, _target(setup, dq=np.full(7, 0.01)), None)
    total_H, total_c = np.zeros((7, 7)), np.zeros(7)
    for task in ctrl.tasks:
        objective = task.compute_qp_objective(ctrl.state)
        assert isinstance(objective, Objective)
        assert objective.H.shape == (7, 7) and objective.c.shape == (7,)
        total_H += objective.H
        total_c += objective.c
    ctrl.build()
    np.testing.assert_allclose(ctrl.P, total_H, rtol=1e-15, atol=0)
    np.testing.assert_allclose(ctrl.c, total_c, rtol=1e-15, atol=1e-300)
    for limit in ctrl.limits:
        A, lower, upper = limit.compute_bounds(ctrl.state)
        rows = limit.rows(7)
        assert (A is None) == limit.is_box
        assert lower.shape == upper.shape == (rows,) and np.all(lower <= upper)
