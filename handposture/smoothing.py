"""Temporal smoothing and prediction of the posture: a One Euro filter (Casiez et al., CHI 2012).

Why One Euro: the tracker's jitter is small and white at rest, while hand motion is fast and
bursty; a fixed low-pass trades one for the other (smooth but laggy, or responsive but shaky). The
One Euro filter is a first-order low-pass whose cutoff grows with the filtered speed,

.. math::

    f_c = f_{c,min} + \\beta |\\dot{\\hat x}|, \\qquad
    \\alpha = \\frac{1}{1 + \\tau / T_e}, \\; \\tau = \\frac{1}{2 \\pi f_c}, \\qquad
    \\hat x_k = \\hat x_{k-1} + \\alpha (x_k - \\hat x_{k-1}),

so it smooths strongly when the hand is still and hardly at all on fast motion (no lag where lag
shows), with two intuitive parameters and no model of the motion; a Kalman filter would need one
(and its noise levels) per joint. The speed estimate ``\\dot{\\hat x}`` is itself low-passed at
``f_d`` and also serves as the constant-velocity prediction ``x_{k+1} = \\hat x_k + \\dot{\\hat x} T_e``
that places the search windows and seeds the finger fits.

The wrist rotation's ``beta`` (10 per rad/s) is set, as Casiez et al. advise, by raising it until
the lag on fast motion is small while ``f_c,min`` keeps the rest jitter: with 0.8 a 3 rad/s turn
lagged 4.4 degrees (the tracker's median wrist error on the waving sequences was the filter's lag,
3.7 degrees against 0.3 unfiltered); with 10 it lags 0.8 degrees, and 0.3 degrees of jitter at rest
still comes out at half (``tests/test_smoothing.py``).

Angles are filtered per component; the wrist rotation is filtered on the rotation vector of its
increment from the previous filtered rotation, ``R_k = \\hat R_{k-1} \\exp(\\alpha \\log(\\hat R_{k-1}^T
R_k^{meas}))`` (componentwise alpha on the rotation vector), so the filter never meets the
rotation vector's wrap-around.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from .posture import HandPosture, WristPose


class OneEuroFilter:
    """One Euro filter on a vector of independent components (shape ``(n,)``).

    Parameters
    ----------
    min_cutoff_hz, beta, derivative_cutoff_hz:
        ``f_c,min``, ``beta`` (per unit of the component per second) and ``f_d``; scalars or (n,).
    """

    def __init__(self, min_cutoff_hz=1.5, beta=0.5, derivative_cutoff_hz=1.0):
        self.min_cutoff = np.asarray(min_cutoff_hz, float)
        self.beta = np.asarray(beta, float)
        self.d_cutoff = np.asarray(derivative_cutoff_hz, float)
        self._lists = None
        self.x = None
        self.dx = None
        self.t = None

    def reset(self) -> None:
        self.x = self.dx = self.t = None

    def _params(self, n: int) -> tuple[list[float], list[float], list[float]]:
        """The three parameters broadcast to ``n`` components, as lists (cached)."""
        if self._lists is None or len(self._lists[0]) != n:
            self._lists = tuple(np.broadcast_to(v, (n,)).astype(float).tolist()
                                for v in (self.min_cutoff, self.beta, self.d_cutoff))
        return self._lists

    def __call__(self, x: np.ndarray, t_s: float) -> np.ndarray:
        x = np.asarray(x, float)
        if self.x is None or t_s <= self.t:
            self.x, self.dx, self.t = x.copy(), np.zeros_like(x), t_s
            return x.copy()
        dt = t_s - self.t
        # The same operations per component as on arrays, on plain floats (a few components).
        two_pi = 2.0 * math.pi
        xs, xf, dxf = x.ravel().tolist(), self.x.ravel().tolist(), self.dx.ravel().tolist()
        mins, betas, dcs = self._params(len(xs))
        new_x, new_dx = [], []
        for xi, xp, dxp, fmin, beta, fd in zip(xs, xf, dxf, mins, betas, dcs, strict=True):
            dx_raw = (xi - xp) / dt
            dx = dxp + (1.0 / (1.0 + (1.0 / (two_pi * fd)) / dt)) * (dx_raw - dxp)
            cutoff = fmin + beta * abs(dx)
            new_x.append(xp + (1.0 / (1.0 + (1.0 / (two_pi * cutoff)) / dt)) * (xi - xp))
            new_dx.append(dx)
        self.x = np.array(new_x).reshape(x.shape)
        self.dx = np.array(new_dx).reshape(x.shape)
        self.t = t_s
        return self.x.copy()

    def predict(self, t_s: float) -> np.ndarray | None:
        """Constant-velocity prediction at time ``t_s`` (None before the first sample)."""
        if self.x is None:
            return None
        return self.x + self.dx * (t_s - self.t)


class PostureSmoother:
    """One Euro filtering and prediction of a :class:`HandPosture` (wrist pose + 15 angles)."""

    def __init__(self, angle_min_cutoff_hz: float = 2.0, angle_beta: float = 0.8,
                 translation_min_cutoff_hz: float = 2.0, translation_beta: float = 20.0,
                 rotation_min_cutoff_hz: float = 2.0, rotation_beta: float = 10.0):
        self.angles = OneEuroFilter(angle_min_cutoff_hz, angle_beta)
        self.translation = OneEuroFilter(translation_min_cutoff_hz, translation_beta)
        self.rotation_increment = OneEuroFilter(rotation_min_cutoff_hz, rotation_beta)
        self.rotation = None
        self.rotation_vector = np.zeros(3)  # accumulated filtered rotation vector (of increments)

    def reset(self) -> None:
        self.angles.reset()
        self.translation.reset()
        self.rotation_increment.reset()
        self.rotation = None
        self.rotation_vector = np.zeros(3)

    def update(self, posture: HandPosture, t_s: float) -> HandPosture:
        """Filter a measured posture; returns the smoothed one."""
        q = self.angles(posture.angles_rad.ravel(), t_s).reshape(5, 3)
        tr = self.translation(posture.wrist.translation_m, t_s)
        R_meas = posture.wrist.rotation
        if self.rotation is None:
            self.rotation = R_meas.copy()
            self.rotation_increment(np.zeros(3), t_s)
            self._rot_speed = np.zeros(3)
        else:
            w_meas = cv2.Rodrigues(self.rotation.T @ R_meas)[0].ravel()
            # Filter the increment: feed the accumulated angle, read the filtered step back.
            before = self.rotation_increment.x.copy()
            after = self.rotation_increment(before + w_meas, t_s)
            step = after - before
            self.rotation = self.rotation @ cv2.Rodrigues(step)[0]
        return HandPosture(WristPose(self.rotation, tr), q)

    def predict(self, t_s: float) -> HandPosture | None:
        """Posture predicted at ``t_s`` by constant velocity (None before the first update)."""
        q = self.angles.predict(t_s)
        if q is None or self.rotation is None:
            return None
        tr = self.translation.predict(t_s)
        w = self.rotation_increment.dx * (t_s - self.rotation_increment.t)
        R = self.rotation @ cv2.Rodrigues(w)[0]
        return HandPosture(WristPose(R, tr), q.reshape(5, 3))
