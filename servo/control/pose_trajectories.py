"""Reference TCP pose trajectories: smooth, known motions to servo on (the bench and the tests)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin


def smooth_pose_trajectory(nominal_tcp_to_world: np.ndarray, duration_s: float, dt_s: float,
                           amplitude_m=(0.05, 0.07, 0.04), amplitude_deg=(8.0, 8.0, 15.0),
                           period_s=(9.0, 7.0, 11.0, 10.0, 8.0, 12.0)) -> tuple[np.ndarray, np.ndarray]:
    """``(time_s (T,), transform_tcp_to_world (T, 4, 4))``: a smooth pose trajectory about a nominal pose.

    ``T(t) = T_n · exp([ρ(t); φ(t)])`` (SE(3) exponential, TCP frame) with
    ``ρ_i = A_i sin(2π t / P_i)``, ``φ_i = B_i sin(2π t / P_{i+3})``; velocities are continuous, and zero
    offset at ``t = 0``.
    """
    t = np.arange(int(round(duration_s / dt_s)) + 1) * dt_s
    nominal = pin.SE3(np.asarray(nominal_tcp_to_world, dtype=float))
    amp = np.concatenate([np.asarray(amplitude_m, float), np.radians(np.asarray(amplitude_deg, float))])
    period = np.asarray(period_s, dtype=float)
    poses = np.empty((t.size, 4, 4))
    for k, tk in enumerate(t):
        xi = amp * np.sin(2.0 * np.pi * tk / period)
        poses[k] = (nominal * pin.exp6(pin.Motion(xi))).homogeneous
    return t, poses
