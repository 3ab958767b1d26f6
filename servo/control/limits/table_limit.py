"""Keep the gripper above the table top: the hard limit of the grasp trials."""

from __future__ import annotations

import numpy as np

from handposture.so3 import skew

from ...errors import ControllerConfigError
from ..qp.problem import INF
from ..state import ControlState
from .limit import Bounds, Limit, check_fraction


class TableLimit(Limit):
    """Guard points of the gripper (TCP, fingertips, hand) stay ``margin_m`` above the plane
    ``z = floor_z_m`` (the table top) over the next step:

    ``z_i + γ⁻¹ (J_z,i q̇) dt >= z_0 + margin``

    with ``J_z,i = e_zᵀ R C_i J_l`` the vertical velocity of point ``i`` (``J_l`` the TCP Jacobian in
    TCP axes, ``C_i = [I, -[p_i]×]``, ``R`` the TCP orientation). A hard limit: never relaxed.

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
        self.gain = check_fraction(gain, "table limit")
        m = len(pts)
        C = np.zeros((m, 3, 6))                      # C_i = [I, -[p_i]x]
        C[:, :, :3] = np.eye(3)
        for i, p in enumerate(pts):
            C[i, :, 3:] = -skew(p)
        self._C = C
        self._h = np.vstack([pts.T, np.ones(m)])    # (4, m), homogeneous
        self._upper = np.full(m, INF)

    def rows(self, nq: int) -> int:
        return len(self.points_tcp_m)

    def heights_m(self, transform_tcp_to_world: np.ndarray) -> np.ndarray:
        """Heights ``z_i`` (m,) of the guard points at a TCP pose (4, 4)."""
        return np.asarray(transform_tcp_to_world, float)[2] @ self._h

    def compute_bounds(self, state: ControlState, out=None) -> Bounds:
        """``(J_z, γ (z_0 + margin - z) / dt, +inf)``."""
        T = state.features.transform_tcp_to_world
        J_l = state.features.tcp_jacobian_local
        rz = T[2, :3]                                               # e_z^T R
        A = np.einsum("j,mjk,kn->mn", rz, self._C, J_l)
        k = self.gain / state.dt_s
        if out is None:
            return Bounds(A, k * (self.floor_z_m + self.margin_m - self.heights_m(T)), self._upper)
        np.multiply(k, self.floor_z_m + self.margin_m - self.heights_m(T), out=out[0])
        out[1][:] = self._upper
        return Bounds(A, out[0], out[1])

    def lifted(self, transform_tcp_to_world: np.ndarray) -> np.ndarray:
        """A copy of the TCP pose (4, 4) raised along world ``z`` until its lowest guard point is
        ``margin_m`` above the plane (unchanged when it already is): a start the limit allows."""
        T = np.array(transform_tcp_to_world, dtype=float)
        T[2, 3] += max(0.0, self.floor_z_m + self.margin_m - float(self.heights_m(T).min()))
        return T

    def penetration_m(self, transform_tcp_to_world: np.ndarray) -> float:
        """How far the lowest guard point is below the plane (0 when all are above)."""
        return max(0.0, self.floor_z_m - float(np.min(self.heights_m(transform_tcp_to_world))))
