"""A low-weight pull of the TCP towards the desired pose itself: the tie-breaker of three points.

Three coplanar image points do not determine a pose: up to four poses project them alike (the
perspective-3-point ambiguity), and an image-based servo has a local minimum at each (Michel and
Rives, 1993). Where the desired pose is known (the teleoperation maps the hand to a TCP pose before
projecting it), a task on that pose with a weight far below the image task's breaks the tie: near the
desired features it barely moves the optimum, while on a transient that swings the gripper it keeps the
arm out of the other basins (the idea of 2-1/2-D visual servoing, Malis, Chaumette and Boudet, 1999,
with the rotation from the model instead of a homography).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ...errors import ControllerConfigError
from .._values import check_positive
from ..state import ControlState
from .task import Objective, Task


class PoseTask(Task):
    """``|| W^½ (J q̇ - k e) ||²`` in the TCP frame, with ``e = log6(T⁻¹ T*)`` (linear, angular).

    ``J`` is the TCP's frame Jacobian in its own axes (Pinocchio ``LOCAL``), so that ``J q̇`` is the
    TCP twist and ``k e`` the twist that closes the pose error at rate ``k`` (to first order);
    ``W = diag(w_p, w_p, w_p, w_r, w_r, w_r)``. Then ``H = 2 Jᵀ W J`` and ``c = -2 k Jᵀ W e``. Without a
    desired pose in the state (``transform_tcp_to_world_star`` None) the objective is zero.

    Parameters
    ----------
    gain:
        Rate ``k``, 1/s.
    position_weight:
        ``w_p``, per (m/s)²: the default 1e4 makes a 1 cm error at ``k = 10`` cost what a 1 px error
        costs the image task (weight 1) at the same gain, while a camera 1 m away with a 600 px focal
        length sees 1 cm as 6 px: the image task dominates.
    orientation_weight:
        ``w_r``, per (rad/s)²: the default 1e3 makes 0.1 rad cost what about 3 px does.
    """

    def __init__(self, gain: float = 10.0, position_weight: float = 1e4, orientation_weight: float = 1e3):
        self.gain = check_positive(gain, "pose task gain", ControllerConfigError)
        self.position_weight = check_positive(position_weight, "pose task position weight",
                                              ControllerConfigError, allow_zero=True)
        self.orientation_weight = check_positive(orientation_weight, "pose task orientation weight",
                                                 ControllerConfigError, allow_zero=True)
        self.weight = self.position_weight
        self._w = np.array([self.position_weight] * 3 + [self.orientation_weight] * 3)

    def compute_error(self, state: ControlState) -> np.ndarray | None:
        """``e = log6(T⁻¹ T*)`` (6,), metres and radians in the TCP frame, or None without ``T*``."""
        T_star = state.transform_tcp_to_world_star
        if T_star is None:
            return None
        T = pin.SE3(state.features.transform_tcp_to_world)
        return pin.log6(T.actInv(pin.SE3(T_star))).vector

    def compute_qp_objective(self, state: ControlState) -> Objective:
        nq = state.q.size
        e = self.compute_error(state)
        if e is None:
            return Objective(np.zeros((nq, nq)), np.zeros(nq))
        J = state.features.tcp_jacobian_local
        WJ = self._w[:, None] * J
        return Objective(2.0 * J.T @ WJ, -2.0 * self.gain * (WJ.T @ e))
