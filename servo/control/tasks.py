"""Tasks of the QP controller: each gives its error and Jacobian, and so a quadratic objective.

A task with error ``e(q)``, Jacobian ``J`` and weight ``w`` asks for ``J q̇ = b`` (a desired rate) and
contributes ``w || J q̇ - b ||²`` to the objective, that is ``½ q̇ᵀ H q̇ + cᵀ q̇`` with
``H = 2 w JᵀJ`` and ``c = -2 w Jᵀ b`` (the constant is dropped). The controller adds the ``(H, c)``
of all its tasks.

- :class:`FeatureTask`: ``J = ds/dq`` (pixels/rad), ``b = ṡ* - λ (s - s*)``: the features converge
  to the moving target exponentially with rate ``λ``, the feed-forward ``ṡ*`` cancels the lag.
- :class:`PostureTask`: ``J = I``, ``b = k (q_ref - q)``, a low-weight pull to a rest posture that
  settles the redundant joints (the Panda's seventh; the rotation left free by two points).
- :class:`DampingTask`: ``J = I``, ``b = 0``: keeps ``H`` positive definite (Levenberg-Marquardt damping).
"""

from __future__ import annotations

import numpy as np

from ..errors import ControllerConfigError
from .state import ControlState


def _positive(value: float, name: str, allow_zero: bool = False) -> float:
    value = float(value)
    if not (value >= 0 if allow_zero else value > 0) or not np.isfinite(value):
        raise ControllerConfigError(f"{name} must be {'non-negative' if allow_zero else 'positive'}, "
                                    f"got {value}")
    return value


class FeatureTask:
    """Track the desired image features: ``|| J_s q̇ - (ṡ* - λ (s - s*)) ||²``, pixels.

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
        self.gain = _positive(gain, "feature task gain")
        self.weight = _positive(weight, "feature task weight")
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

    def compute_qp_objective(self, state: ControlState, out: tuple[np.ndarray, np.ndarray] | None = None
                             ) -> tuple[np.ndarray, np.ndarray]:
        """``(H, c) = (2 w JᵀJ, -2 w Jᵀ b)``.

        Written into ``out = (H (nq, nq), c (nq,))`` when given, else into buffers of the task that the
        next call overwrites (no allocation in the control loop). Computed as ``H = (2 w J)ᵀ J`` and
        ``c = (2 w J)ᵀ r`` with ``r = -b = λ (s - s*) - ṡ*``.
        """
        J = state.features.jacobian_px
        if out is None:
            if self._H is None or self._H.shape[0] != J.shape[1]:
                self._H, self._c = np.empty((J.shape[1], J.shape[1])), np.empty(J.shape[1])
            out = (self._H, self._c)
        if self._r is None or self._r.shape != J.shape:
            self._r, self._Jw = np.empty(J.shape[0]), np.empty(J.shape)
        H, c = out
        r = np.subtract(state.s_px, state.s_star_px, out=self._r)
        r *= self.gain
        if self.feed_forward:
            r -= state.s_star_dot_px_s
        Jw_t = np.multiply(J, 2.0 * self.weight, out=self._Jw).T
        np.dot(Jw_t, J, out=H)
        np.dot(Jw_t, r, out=c)
        return H, c


class PostureTask:
    """Pull the joints to a reference posture: ``w || q̇ - k (q_ref - q) ||²``.

    Parameters
    ----------
    q_ref:
        Reference configuration (nq,), rad.
    gain:
        Rate ``k``, 1/s.
    weight:
        Objective weight, low next to the feature task.
    """

    def __init__(self, q_ref: np.ndarray, gain: float = 1.0, weight: float = 1e-3):
        self.q_ref = np.array(q_ref, dtype=float)
        if self.q_ref.ndim != 1 or not np.all(np.isfinite(self.q_ref)):
            raise ControllerConfigError("posture task q_ref must be a finite 1-D configuration")
        self.gain = _positive(gain, "posture task gain", allow_zero=True)
        self.weight = _positive(weight, "posture task weight")
        self._g = np.zeros(self.q_ref.size)

    def compute_error(self, state: ControlState) -> np.ndarray:
        """``q - q_ref`` (nq,)."""
        return state.q - self.q_ref

    def compute_jacobian(self, state: ControlState) -> np.ndarray:
        return np.eye(state.q.size)

    def compute_qp_objective(self, state: ControlState) -> tuple[np.ndarray, float | np.ndarray]:
        """``(H, c) = (2 w I, -2 w k (q_ref - q))``; ``H`` is returned as the scalar ``2 w`` times I,
        ``c`` in a buffer of the task that the next call overwrites."""
        g = np.subtract(state.q, self.q_ref, out=self._g)
        g *= 2.0 * self.weight * self.gain
        return 2.0 * self.weight, g


class DampingTask:
    """Damping ``w || q̇ ||²`` (keeps the Hessian positive definite)."""

    def __init__(self, weight: float = 1e-4):
        self.weight = _positive(weight, "damping weight")

    def compute_qp_objective(self, state: ControlState) -> tuple[float, float]:
        """``(H, c) = (2 w I, 0)``, the identity given as the scalar ``2 w``."""
        return 2.0 * self.weight, 0.0
