"""Filtering over a finger's one-parameter family of postures in time: triangulation over frames.

One tip cue fixes two of a planar finger's three angles: the postures whose tip lies on the cue's
line of sight form a family indexed by the abduction ``q0`` (:mod:`handposture.fingers`), sampled on
the grid ``q0_k``, ``k = 1..K``, with joint vectors ``q_t(k) = (q0_k, q1_t(k), q2_t(k))`` at frame
``t``. The finger's angles live in the hand frame and change slowly, while each new wrist rotation
turns the line of sight in that frame and cuts the family elsewhere: only the true posture stays on
every frame's family. A hidden Markov model over ``k`` with a random walk on the joints,

.. math::

    \\log \\alpha_t(k') = \\log L_t(k') + \\operatorname{logsumexp}_k \\Big(\\log \\alpha_{t-1}(k)
        - \\tfrac12 \\sum_j \\big(\\tfrac{q_{t,j}(k') - q_{t-1,j}(k)}{\\sigma_j \\sqrt{n}}\\big)^2\\Big),

accumulates that evidence (``n`` the frames since the finger's last update, ``sigma_j`` the
per-frame joint step). The observation term keeps the candidates that reach the line of sight
within the joint limits,

.. math::

    \\log L_t(k) = \\min(m_t(k), 0) / \\mu - \\tfrac12 \\big((q_{0,k} - \\bar q_0) / s_0\\big)^2,

with ``m`` the candidate's margin to its limits (negative outside) over a softness ``mu``, and a weak
prior around the rest abduction ``bar q_0`` (width ``s_0``). The forward pass is causal (online
tracking); :meth:`FamilyFilter.posterior` gives the weights and the spread of any per-candidate
quantity (the depth along the line of sight), the honest uncertainty of a single-cue tip.
"""

from __future__ import annotations

import numpy as np

#: Per-frame random-walk step of (q0, q1, q2), radians.
JOINT_STEP_RAD = np.array([0.03, 0.10, 0.10])

#: Softness of the reachability term, in margin units (fraction of a joint's range).
REACH_SOFTNESS = 0.02

#: Scale of the preference for candidates far from their limits (the paper's rule, made soft).
MARGIN_SCALE = 0.05

#: Width of the prior around the rest abduction, radians.
REST_PRIOR_RAD = 0.35


def _logsumexp(a: np.ndarray, axis: int) -> np.ndarray:
    m = np.max(a, axis=axis, keepdims=True)
    m = np.where(np.isfinite(m), m, 0.0)
    return np.squeeze(m, axis=axis) + np.log(np.sum(np.exp(a - m), axis=axis))


class FamilyFilter:
    """Forward filter over each planar finger's abduction family (see the module docstring).

    Parameters
    ----------
    q0_grid:
        (F, K) abduction samples per finger (:attr:`handposture.fingers.FingerSolver.q0_grid`).
    rest_q0:
        (F,) rest abductions.
    """

    def __init__(self, q0_grid: np.ndarray, rest_q0: np.ndarray,
                 joint_step_rad: np.ndarray = JOINT_STEP_RAD):
        self.q0_grid = np.asarray(q0_grid, float)
        self.rest_q0 = np.asarray(rest_q0, float).reshape(-1)
        self.step = np.asarray(joint_step_rad, float)
        self.reset()

    def reset(self) -> None:
        f, k = self.q0_grid.shape
        self.log_alpha = np.full((f, k), -np.log(k))
        self.positions = np.full((f, k, 3), np.nan)  # the joint vectors of the last update
        self.since = np.zeros(f, int)

    def observation(self, margin: np.ndarray) -> np.ndarray:
        """``log L`` (F, K) from the candidates' margins (F, K)."""
        reach = np.minimum(margin, 0.0) / REACH_SOFTNESS + np.maximum(margin, 0.0) / MARGIN_SCALE
        prior = -0.5 * ((self.q0_grid - self.rest_q0[:, None]) / REST_PRIOR_RAD) ** 2
        return reach + prior

    def update(self, candidates_rad: np.ndarray, margin: np.ndarray, seen: np.ndarray) -> np.ndarray:
        """Fold in one frame: ``candidates_rad`` (F, K, 3) the family's joint vectors on the grid,
        ``margin`` (F, K), ``seen`` (F,). Returns the normalised ``log alpha`` (F, K); rows of
        unseen fingers are carried over (their ``n`` grows)."""
        seen = np.asarray(seen, bool)
        q = np.asarray(candidates_rad, float)
        obs = self.observation(margin)
        for i in np.nonzero(seen)[0]:
            prev = self.positions[i]
            if np.all(np.isfinite(prev)):
                n = max(int(self.since[i]), 1)
                d = (q[i][:, None, :] - prev[None, :, :]) / (self.step * np.sqrt(n))  # (K', K, 3)
                trans = -0.5 * np.sum(d * d, axis=-1)
                pred = _logsumexp(self.log_alpha[i][None, :] + trans, axis=1)
            else:
                pred = np.full(q.shape[1], -np.log(q.shape[1]))
            la = pred + obs[i]
            la = np.where(np.isfinite(la), la, -1e9)
            self.log_alpha[i] = la - _logsumexp(la, axis=0)
            self.positions[i] = q[i]
            self.since[i] = 0
        self.since[~seen] += 1
        return self.log_alpha.copy()

    def posterior(self, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Posterior mean and standard deviation (F,) of a per-candidate quantity (F, K)."""
        w = np.exp(self.log_alpha)
        w = w / np.sum(w, axis=1, keepdims=True)
        v = np.where(np.isfinite(values), values, 0.0)
        mean = np.sum(w * v, axis=1)
        var = np.sum(w * (v - mean[:, None]) ** 2, axis=1)
        return mean, np.sqrt(np.maximum(var, 0.0))
