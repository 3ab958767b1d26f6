"""Joint velocity limits (the URDF's)."""

from __future__ import annotations

import numpy as np

from ...errors import ControllerConfigError
from ..state import ControlState
from .limit import Bounds, Limit


class VelocityLimit(Limit):
    """``-v_max <= q̇ <= v_max``; ``velocity_rad_s`` (nq,) positive, typically the URDF limits, times
    ``scale``."""

    is_box = True

    def __init__(self, velocity_rad_s: np.ndarray, scale: float = 1.0):
        v = np.array(velocity_rad_s, dtype=float) * float(scale)
        if v.ndim != 1 or np.any(~(v > 0)):
            raise ControllerConfigError("velocity limits must be a 1-D array of positive values")
        self.upper = v
        self.lower = -v

    def compute_bounds(self, state: ControlState, out=None) -> Bounds:
        if out is None:
            return Bounds(None, self.lower, self.upper)
        out[0][:] = self.lower
        out[1][:] = self.upper
        return Bounds(None, out[0], out[1])
