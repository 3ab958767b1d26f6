"""Limits of the QP controller: each gives linear inequalities on the joint velocities ``q̇``.

A limit states two-sided bounds ``l <= A q̇ <= u`` (:meth:`compute_bounds`; ``A`` is ``None`` for the
identity, a *box* limit), equivalently the pink-style one-sided form ``G q̇ <= h`` with
``G = [A; -A]`` and ``h = [u; -l]`` (:meth:`compute_qp_inequalities`). The controller intersects the
box limits into ``lb <= q̇ <= ub`` and stacks the others.

- :class:`VelocityLimit`: ``-v_max <= q̇ <= v_max`` (URDF velocity limits).
- :class:`ConfigurationLimit`: joint position limits over the next step ``dt``:
  ``q_min <= q + q̇ dt / γ <= q_max``, i.e. ``γ (q_min - q) / dt <= q̇ <= γ (q_max - q) / dt``
  with ``γ`` in (0, 1] the fraction of the remaining range allowed per step.
- :class:`FieldOfViewLimit`: every feature stays ``margin_px`` inside the image over the next step:
  ``s_lo <= s + γ⁻¹ J_s q̇ dt <= s_hi``, with ``s`` the model features at ``q``,
  ``s_lo = margin - 0.5`` and ``s_hi = (width or height) - 0.5 - margin`` per u or v row.
  A soft limit: the controller relaxes it first when the QP fails.
- :class:`TableLimit`: guard points of the gripper (TCP, fingertips, hand) stay ``margin`` above a
  horizontal plane (the table top) over the next step: ``z_i + γ⁻¹ (J_z,i q̇) dt >= z_0 + margin``,
  with ``J_z,i = e_zᵀ R C_i J_l`` the vertical velocity of point ``i`` (``J_l`` the TCP Jacobian in
  TCP axes, ``C_i = [I, -[p_i]×]``, ``R`` the TCP orientation). A hard limit: never relaxed.
"""

from __future__ import annotations

import numpy as np

from handposture.camera import PinholeCamera

from ..errors import ControllerConfigError
from .qp_backends import INF
from .state import ControlState


class Limit:
    """Base class: derive :meth:`compute_qp_inequalities` from :meth:`compute_bounds`."""

    #: True when ``A`` is the identity (bounds on ``q̇`` itself).
    is_box: bool = False
    #: True when the controller may drop this limit to recover from a failed solve.
    soft: bool = False

    def rows(self, nq: int) -> int:
        """Number of two-sided rows of ``A``."""
        return nq

    def compute_bounds(self, state: ControlState, out=None):  # pragma: no cover - interface
        """``(A, lower, upper)`` (``A`` ``None`` for a box limit); with ``out = (lower, upper)`` the
        bounds are written into those arrays. The arrays returned may be buffers of the limit that
        the next call overwrites: copy them to keep them."""
        raise NotImplementedError

    def compute_qp_inequalities(self, state: ControlState) -> tuple[np.ndarray, np.ndarray]:
        """``(G, h)`` with ``G q̇ <= h``: ``G = [A; -A]``, ``h = [u; -l]``."""
        A, lower, upper = self.compute_bounds(state)
        if A is None:
            A = np.eye(state.q.size)
        return np.vstack([A, -A]), np.concatenate([upper, -lower])


def _fraction(gain: float, name: str) -> float:
    gain = float(gain)
    if not 0.0 < gain <= 1.0:
        raise ControllerConfigError(f"{name} gain must be in (0, 1], got {gain}")
    return gain


class VelocityLimit(Limit):
    """``|q̇_i| <= v_max_i``; ``velocity_rad_s`` (nq,) positive, typically the URDF limits."""

    is_box = True

    def __init__(self, velocity_rad_s: np.ndarray, scale: float = 1.0):
        v = np.array(velocity_rad_s, dtype=float) * float(scale)
        if v.ndim != 1 or np.any(~(v > 0)):
            raise ControllerConfigError("velocity limits must be a 1-D array of positive values")
        self.upper = v
        self.lower = -v

    def compute_bounds(self, state: ControlState, out=None):
        if out is None:
            return None, self.lower, self.upper
        out[0][:] = self.lower
        out[1][:] = self.upper
        return None, out[0], out[1]


class ConfigurationLimit(Limit):
    """Joint position limits over the next step: ``γ (q_min - q)/dt <= q̇ <= γ (q_max - q)/dt``."""

    is_box = True

    def __init__(self, lower_rad: np.ndarray, upper_rad: np.ndarray, gain: float = 0.5):
        self.lower_rad = np.array(lower_rad, dtype=float)
        self.upper_rad = np.array(upper_rad, dtype=float)
        if self.lower_rad.shape != self.upper_rad.shape or np.any(self.lower_rad > self.upper_rad):
            raise ControllerConfigError("configuration limits need lower <= upper, same shapes")
        self.gain = _fraction(gain, "configuration limit")
        self._k = None

    def compute_bounds(self, state: ControlState, out=None):
        k = self.gain / state.dt_s
        if k != self._k:
            self._k, self._k_lower, self._k_upper = k, k * self.lower_rad, k * self.upper_rad
            self._k_0d = np.array(k)                       # a 0-d array multiplies faster than a float
            self._kq, self._out = np.empty_like(self.lower_rad), (np.empty_like(self.lower_rad),
                                                                   np.empty_like(self.lower_rad))
        lower, upper = self._out if out is None else out
        kq = np.multiply(state.q, self._k_0d, out=self._kq)
        return None, np.subtract(self._k_lower, kq, out=lower), np.subtract(self._k_upper, kq, out=upper)


class FieldOfViewLimit(Limit):
    """Keep every gripper feature ``margin_px`` inside the image over the next step (soft limit).

    Parameters
    ----------
    camera:
        The robot camera (its image size).
    n_points:
        Number of feature points (rows ``2 n``).
    margin_px:
        Distance kept from the image border, pixels.
    gain:
        Fraction ``γ`` in (0, 1] of the remaining distance allowed per step.
    """

    soft = True

    def __init__(self, camera: PinholeCamera, n_points: int, margin_px: float = 20.0, gain: float = 1.0):
        margin = float(margin_px)
        if not 0 <= margin < min(camera.width_px, camera.height_px) / 2:
            raise ControllerConfigError(
                f"field-of-view margin {margin_px} px must be non-negative and below half the image size")
        self.margin_px = margin
        self.gain = _fraction(gain, "field-of-view limit")
        n = int(n_points)
        self.s_lo = np.full(2 * n, margin - 0.5)
        self.s_hi = np.tile([camera.width_px - 0.5 - margin, camera.height_px - 0.5 - margin], n)
        self._n_rows = 2 * n
        self._k = None

    def rows(self, nq: int) -> int:
        return self._n_rows

    def compute_bounds(self, state: ControlState, out=None):
        """``(J_s, k s_lo - k s, k s_hi - k s)``, ``k = γ / dt``; ``J_s``: the features' buffer."""
        k = self.gain / state.dt_s
        if k != self._k:
            self._k, self._k_lo, self._k_hi = k, k * self.s_lo, k * self.s_hi
            self._ks, self._k_0d = np.empty_like(self.s_lo), np.array(k)
            self._out = (np.empty_like(self.s_lo), np.empty_like(self.s_lo))
        lower, upper = self._out if out is None else out
        ks = np.multiply(state.features.s_px, self._k_0d, out=self._ks)
        return (state.features.jacobian_px, np.subtract(self._k_lo, ks, out=lower),
                np.subtract(self._k_hi, ks, out=upper))

    def violations(self, s_px: np.ndarray) -> int:
        """Number of features (u or v entries) beyond the margin, for a feature vector (2n,)."""
        return int(np.sum((s_px < self.s_lo - 1e-9) | (s_px > self.s_hi + 1e-9)))


class TableLimit(Limit):
    """Keep guard points of the gripper ``margin_m`` above the plane ``z = floor_z_m`` (the table top)
    over the next step (see the module docstring; a hard limit).

    Parameters
    ----------
    points_tcp_m:
        (m, 3) guard points in the TCP frame: the TCP, the fingertips at the widest aperture, the
        hand's lowest corners.
    floor_z_m:
        Height of the plane in the world (robot base) frame, metres.
    margin_m:
        Clearance kept above it.
    gain:
        Fraction ``γ`` in (0, 1] of the remaining height allowed per step.
    """

    def __init__(self, points_tcp_m: np.ndarray, floor_z_m: float, margin_m: float = 0.003,
                 gain: float = 0.5):
        pts = np.array(points_tcp_m, dtype=float).reshape(-1, 3)
        if pts.size == 0 or not np.all(np.isfinite(pts)):
            raise ControllerConfigError("table limit: guard points must be finite (m, 3) coordinates")
        if not (np.isfinite(floor_z_m) and np.isfinite(margin_m) and margin_m >= 0):
            raise ControllerConfigError("table limit: the floor height and margin must be finite, "
                                        "margin >= 0")
        self.points_tcp_m = pts
        self.floor_z_m, self.margin_m = float(floor_z_m), float(margin_m)
        self.gain = _fraction(gain, "table limit")
        m = len(pts)
        C = np.zeros((m, 3, 6))                      # C_i = [I, -[p_i]x]
        C[:, :, :3] = np.eye(3)
        for i, p in enumerate(pts):
            C[i, :, 3:] = -np.array([[0.0, -p[2], p[1]], [p[2], 0.0, -p[0]], [-p[1], p[0], 0.0]])
        self._C = C
        self._h = np.vstack([pts.T, np.ones(m)])    # (4, m), homogeneous
        self._upper = np.full(m, INF)

    def rows(self, nq: int) -> int:
        return len(self.points_tcp_m)

    def heights_m(self, transform_tcp_to_world: np.ndarray) -> np.ndarray:
        """Heights ``z_i`` (m,) of the guard points at a TCP pose (4, 4)."""
        return np.asarray(transform_tcp_to_world, float)[2] @ self._h

    def compute_bounds(self, state: ControlState):
        """``(J_z, γ (z_0 + margin - z) / dt, +inf)``."""
        T = state.features.transform_tcp_to_world
        J_l = state.features.tcp_jacobian_local
        rz = T[2, :3]                                               # e_z^T R
        A = np.einsum("j,mjk,kn->mn", rz, self._C, J_l)
        lower = self.gain / state.dt_s * (self.floor_z_m + self.margin_m - self.heights_m(T))
        return A, lower, self._upper

    def penetration_m(self, transform_tcp_to_world: np.ndarray) -> float:
        """How far the lowest guard point is below the plane (0 when all are above)."""
        return max(0.0, self.floor_z_m - float(np.min(self.heights_m(transform_tcp_to_world))))
