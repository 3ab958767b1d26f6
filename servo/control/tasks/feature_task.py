"""Track the desired image features: the main task of the visual servo."""

from __future__ import annotations

import numpy as np

from ...errors import ControllerConfigError
from .._values import check_positive
from ..state import ControlState
from .task import Objective, Task


class FeatureTask(Task):
    """``w || J_s q̇ - (ṡ* - λ (s - s*)) ||²``, pixels: with ``J = ds/dq`` (pixels/rad) and
    ``b = ṡ* - λ (s - s*)`` the features converge to the moving target exponentially with rate ``λ``;
    the feed-forward ``ṡ*`` cancels the lag.

    Parameters
    ----------
    gain:
        Convergence rate ``λ``, 1/s.
    weight:
        Objective weight (per pixel/s squared).
    feed_forward:
        Use ``ṡ*`` (True) or only the feedback term.
    """

    def __init__(self, gain: float = 10.0, weight: float = 1.0, feed_forward: bool = True):
        self.gain = check_positive(gain, "feature task gain", ControllerConfigError)
        self.weight = check_positive(weight, "feature task weight", ControllerConfigError)
        self.feed_forward = bool(feed_forward)
        self._H = self._c = self._r = self._Jw = None

    def compute_error(self, state: ControlState) -> np.ndarray:
        """``e = s - s*`` (2n,), pixels."""
        return state.s_px - state.s_star_px

    def compute_jacobian(self, state: ControlState) -> np.ndarray:
        """``ds/dq`` (2n, nq), pixels per radian (the feature model's buffer, not a copy)."""
        return state.features.jacobian_px

    def desired_rate(self, state: ControlState) -> np.ndarray:
        """``b = ṡ* - λ e`` (2n,), pixels per second."""
        b = -self.gain * (state.s_px - state.s_star_px)
        if self.feed_forward:
            b += state.s_star_dot_px_s
        return b

    def compute_qp_objective(self, state: ControlState) -> Objective:
        """``(H, c) = (2 w JᵀJ, -2 w Jᵀ b)``, computed as ``H = (2 w J)ᵀ J`` and ``c = (2 w J)ᵀ r``
        with ``r = -b = λ (s - s*) - ṡ*``, into buffers of the task (no allocation in the loop)."""
        J = state.features.jacobian_px
        if self._H is None or self._H.shape[0] != J.shape[1]:
            self._H, self._c = np.empty((J.shape[1], J.shape[1])), np.empty(J.shape[1])
        if self._r is None or self._r.shape != J.shape:
            self._r, self._Jw = np.empty(J.shape[0]), np.empty(J.shape)
        H, c = self._H, self._c
        r = np.subtract(state.s_px, state.s_star_px, out=self._r)
        r *= self.gain
        if self.feed_forward:
            r -= state.s_star_dot_px_s
        Jw_t = np.multiply(J, 2.0 * self.weight, out=self._Jw).T
        np.dot(Jw_t, J, out=H)
        np.dot(Jw_t, r, out=c)
        return Objective(H, c)
