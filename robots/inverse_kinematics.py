"""Inverse kinematics of an arm's TCP: damped least squares on SE(3), within the joint limits.

Iterates ``q <- clip(q + J^T (J J^T + mu^2 I)^{-1} e)`` with ``e = log6(T(q)^{-1} T*)`` the pose error
in the TCP's local frame and ``J`` the TCP frame Jacobian in the same (``LOCAL``) frame.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .arm import Arm
from .errors import RobotsError


class UnreachablePoseError(RobotsError):
    """No arm configuration within the joint limits reaches the pose; move the target into reach."""


def solve_tcp_pose(arm: Arm, transform_tcp_to_world: np.ndarray, q_start: np.ndarray | None = None,
                   tol_m: float = 1e-4, tol_rad: float = 1e-3, iterations: int = 200,
                   damping: float = 1e-3, restarts: int = 12) -> np.ndarray:
    """An arm configuration (nq,) whose TCP is at ``transform_tcp_to_world`` (4, 4).

    Starts from ``q_start`` (default the rest configuration), then, if that converges to a local
    minimum, from up to ``restarts`` configurations drawn uniformly within the limits (seeded, so the
    answer is reproducible).

    Raises
    ------
    UnreachablePoseError
        If no start reaches the pose within ``tol_m`` / ``tol_rad`` (the message gives the residual).
    """
    model = arm.control_model
    data = model.createData()
    target = pin.SE3(np.asarray(transform_tcp_to_world, dtype=float))
    lo, hi = arm.limits.lower_rad, arm.limits.upper_rad
    rng = np.random.default_rng(0)
    starts = [np.array(arm.q_rest if q_start is None else q_start, dtype=float)]
    best_err = np.full(6, np.inf)
    for attempt in range(restarts + 1):
        q = starts[0] if attempt == 0 else rng.uniform(lo, hi)
        err = np.full(6, np.inf)
        for _ in range(iterations):
            pin.framesForwardKinematics(model, data, q)
            err = pin.log6(data.oMf[arm.tcp_frame_id].actInv(target)).vector
            if np.linalg.norm(err[:3]) < tol_m and np.linalg.norm(err[3:]) < tol_rad:
                return q
            J = pin.computeFrameJacobian(model, data, q, arm.tcp_frame_id, pin.LOCAL)
            q = np.clip(q + J.T @ np.linalg.solve(J @ J.T + damping**2 * np.eye(6), err), lo, hi)
        if np.linalg.norm(err) < np.linalg.norm(best_err):
            best_err = err
    raise UnreachablePoseError(
        f"arm '{arm.name}' cannot reach the TCP pose at {np.round(target.translation, 3).tolist()} m "
        f"(best residual {1000 * np.linalg.norm(best_err[:3]):.1f} mm, "
        f"{np.degrees(np.linalg.norm(best_err[3:])):.1f} deg after {restarts + 1} starts); "
        "move the target into the arm's workspace or change the setup's mapping")
