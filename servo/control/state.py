"""What a controller sees at one step (:class:`ControlState`) and what it returns (:class:`ControlOutput`).

Tasks (:mod:`servo.control.tasks`) and limits (:mod:`servo.control.limits`) read the state and return
pieces of the QP; the controller only adds them up. The state is one mutable object per controller,
refreshed in place at every step to keep the control loop free of allocations.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

from .features import GripperPointFeatures


class SolveStatus(enum.StrEnum):
    """Outcome of one control step, in the order of the safe fallbacks.

    ``SOLVED``: the QP with every limit. ``RELAXED_FOV``: the QP failed or was infeasible, and was
    solved again without the field-of-view limit (the soft constraint, relaxed first).
    ``STOPPED``: that failed too, the command is zero velocity. ``UNCONSTRAINED``: a law without a
    QP (the IBVS baseline).
    """

    SOLVED = "solved"
    RELAXED_FOV = "relaxed_fov"
    STOPPED = "stopped"
    UNCONSTRAINED = "unconstrained"


class ControlState:
    """The quantities of one control step (one object per controller, its attributes rebound each step
    to the step's arrays, without copies).

    Attributes
    ----------
    features:
        The feature model, updated at ``q``: model features ``features.s_px`` (2n,), image Jacobian
        ``features.jacobian_px`` (2n, nq).
    q:
        Arm configuration (nq,), rad.
    s_px:
        Measured features (2n,), pixels (the model features when no measurement is given).
    s_star_px, s_star_dot_px_s:
        Desired features (2n,) and their rate (2n,), pixels and pixels per second.
    transform_tcp_to_world_star:
        The desired TCP pose (4, 4) the features were projected from, when the caller knows it (for
        :class:`~servo.control.tasks.PoseTask`), else None.
    dt_s:
        Control period, seconds: limits hold over the next step of this length.
    """

    def __init__(self, features: GripperPointFeatures, dt_s: float):
        self.features = features
        self.dt_s = float(dt_s)
        n = features.size
        self.q = np.zeros(features.nq)
        self.s_px = np.zeros(n)
        self.s_star_px = np.zeros(n)
        self.s_star_dot_px_s = np.zeros(n)
        self.transform_tcp_to_world_star: np.ndarray | None = None

    @property
    def feature_error_px(self) -> np.ndarray:
        """``s - s*`` (2n,)."""
        return self.s_px - self.s_star_px


@dataclass(frozen=True, slots=True)
class ControlOutput:
    """One control step.

    Attributes
    ----------
    q_dot:
        Commanded joint velocities (nq,), rad/s.
    status:
        How the command was obtained (:class:`SolveStatus`).
    step_time_s:
        Wall time of the whole step (kinematics, Jacobian, QP), seconds.
    solve_time_s:
        Wall time inside the QP solver call(s), seconds (0 for the IBVS baseline).
    """

    q_dot: np.ndarray
    status: SolveStatus
    step_time_s: float
    solve_time_s: float
