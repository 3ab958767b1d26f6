"""The classic image-based visual servoing law, the baseline of the QP controller (same interface).

.. math::

    \\dot q = J_s^{+} \\left( \\dot s^* - \\lambda (s - s^*) \\right)

with ``J_s = ds/dq`` (:class:`~servo.control.features.GripperPointFeatures`) and ``J⁺`` its pseudo-inverse
(minimum-norm least squares, :func:`numpy.linalg.lstsq`, singular values below ``rcond`` dropped).
With ``feed_forward=False`` it is the textbook ``q̇ = -λ J_s⁺ (s - s*)``.

.. warning::
   A baseline only: it enforces **no joint position limits and no field-of-view limit**. Joints can
   run past their URDF range and features can leave the image (the simulation counts both as
   violations; nonzero counts are expected here, not a bug). The only safeguard is that, by default
   (``scale_to_velocity_limits=True``), a command beyond the joint velocity limits is scaled down
   uniformly (direction kept). Use :class:`servo.control.controller.QPController` for a limited controller.
"""

from __future__ import annotations

import time

import numpy as np

from ..errors import ControllerConfigError, FeatureVisibilityError
from .features import GripperPointFeatures
from .state import ControlOutput, ControlState, SolveStatus


class IBVSController:
    """``q̇ = -λ J⁺ (s - s*) (+ J⁺ ṡ*)``; :meth:`step` as :meth:`servo.control.controller.QPController.step`.

    Enforces no joint position or field-of-view limit (see the module docstring): a baseline.
    """

    def __init__(self, features: GripperPointFeatures, dt_s: float, gain: float = 10.0,
                 feed_forward: bool = True, rcond: float = 1e-6, scale_to_velocity_limits: bool = True):
        if not gain > 0 or not dt_s > 0:
            raise ControllerConfigError(f"IBVS gain and dt_s must be positive, got {gain}, {dt_s}")
        self.features = features
        self.state = ControlState(features, dt_s)
        self.gain = float(gain)
        self.feed_forward = bool(feed_forward)
        self.rcond = float(rcond)
        self.v_max = np.array(features.arm.limits.velocity_rad_s) if scale_to_velocity_limits else None
        self.solver = "ibvs"

    def step(self, q, s_px, s_star_px, s_star_dot_px_s=None,
             transform_tcp_to_world_star=None) -> ControlOutput:
        """One step of the law (the desired pose, accepted as the QP controller's, is not used)."""
        t0 = time.perf_counter()
        try:
            self.features.update(np.asarray(q, dtype=float))
        except FeatureVisibilityError:              # a point behind the camera: stop safely
            return ControlOutput(np.zeros(self.features.nq), SolveStatus.STOPPED,
                                 time.perf_counter() - t0, 0.0)
        s = self.features.s_px if s_px is None else s_px
        b = -self.gain * (s - s_star_px)
        if self.feed_forward and s_star_dot_px_s is not None:
            b += s_star_dot_px_s
        q_dot = np.linalg.lstsq(self.features.jacobian_px, b, rcond=self.rcond)[0]
        if self.v_max is not None:
            ratio = np.max(np.abs(q_dot) / self.v_max)
            if ratio > 1.0:
                q_dot /= ratio
        return ControlOutput(q_dot, SolveStatus.UNCONSTRAINED, time.perf_counter() - t0, 0.0)
