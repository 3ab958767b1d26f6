"""Keep the gripper features inside the robot camera's image: the soft limit."""

from __future__ import annotations

import numpy as np

from handposture.camera import PinholeCamera

from ...errors import ControllerConfigError
from ..state import ControlState
from .limit import Bounds, Limit, check_fraction


class FieldOfViewLimit(Limit):
    """Every feature stays ``margin_px`` inside the image over the next step:

    ``s_lo <= s + γ⁻¹ J_s q̇ dt <= s_hi``

    with ``s`` the model features at ``q``, ``s_lo = margin - 0.5`` and
    ``s_hi = (width or height) - 0.5 - margin`` per u or v row. A soft limit: the controller relaxes it
    first when the QP fails.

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
        self.gain = check_fraction(gain, "field-of-view limit")
        n = int(n_points)
        self.s_lo = np.full(2 * n, margin - 0.5)
        self.s_hi = np.tile([camera.width_px - 0.5 - margin, camera.height_px - 0.5 - margin], n)
        self._n_rows = 2 * n
        self._k = None

    def rows(self, nq: int) -> int:
        return self._n_rows

    def compute_bounds(self, state: ControlState, out=None) -> Bounds:
        """``(J_s, k s_lo - k s, k s_hi - k s)``, ``k = γ / dt``; ``J_s``: the features' buffer."""
        k = self.gain / state.dt_s
        if k != self._k:
            self._k, self._k_lo, self._k_hi = k, k * self.s_lo, k * self.s_hi
            self._ks, self._k_0d = np.empty_like(self.s_lo), np.array(k)
            self._out = (np.empty_like(self.s_lo), np.empty_like(self.s_lo))
        lower, upper = self._out if out is None else out
        ks = np.multiply(state.features.s_px, self._k_0d, out=self._ks)
        return Bounds(state.features.jacobian_px, np.subtract(self._k_lo, ks, out=lower),
                      np.subtract(self._k_hi, ks, out=upper))

    def violations(self, s_px: np.ndarray) -> int:
        """Number of features (u or v entries) beyond the margin, for a feature vector (2n,)."""
        return int(np.sum((s_px < self.s_lo - 1e-9) | (s_px > self.s_hi + 1e-9)))
