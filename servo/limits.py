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
"""

from __future__ import annotations

import numpy as np

from handposture.camera import PinholeCamera

from .controller_state import ControlState
from .errors import ControllerConfigError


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
