"""Joint position limits over the next control step."""

from __future__ import annotations

import numpy as np

from ...errors import ControllerConfigError
from ..state import ControlState
from .limit import Bounds, Limit, check_fraction


class ConfigurationLimit(Limit):
    """Joint position limits over the next step ``dt``: ``q_min <= q + q̇ dt / γ <= q_max``, i.e.

    ``γ (q_min - q) / dt <= q̇ <= γ (q_max - q) / dt``

    with ``γ`` in (0, 1] the fraction of the remaining range allowed per step.
    """

    is_box = True

    def __init__(self, lower_rad: np.ndarray, upper_rad: np.ndarray, gain: float = 0.5):
        self.lower_rad = np.array(lower_rad, dtype=float)
        self.upper_rad = np.array(upper_rad, dtype=float)
        if self.lower_rad.shape != self.upper_rad.shape or np.any(self.lower_rad > self.upper_rad):
            raise ControllerConfigError("configuration limits need lower <= upper, same shapes")
        self.gain = check_fraction(gain, "configuration limit")
        self._k = None

    def compute_bounds(self, state: ControlState, out=None) -> Bounds:
        k = self.gain / state.dt_s
        if k != self._k:
            self._k, self._k_lower, self._k_upper = k, k * self.lower_rad, k * self.upper_rad
            self._k_0d = np.array(k)                       # a 0-d array multiplies faster than a float
            self._kq, self._out = np.empty_like(self.lower_rad), (np.empty_like(self.lower_rad),
                                                                   np.empty_like(self.lower_rad))
        lower, upper = self._out if out is None else out
        kq = np.multiply(state.q, self._k_0d, out=self._kq)
        return Bounds(None, np.subtract(self._k_lower, kq, out=lower),
                      np.subtract(self._k_upper, kq, out=upper))
