"""Index to little from their tip cues: abduction search, finger plane, line of sight, IK (paper, 3.3).

For a finger with abduction ``q0`` the plane of motion contains the palm normal Y and passes through
the wrist centre C; its normal in the hand frame is ``n(q0) = (sin q0, 0, cos q0)`` and its in-plane
axis ``e(q0) = (cos q0, 0, -sin q0)``. The line of sight of the tip cue, in the hand frame, is
``o + lambda d`` (``o = -R^T t`` the optical centre, ``d = R^T`` times the camera ray). It meets the
plane at

.. math::

    \\lambda(q_0) = - \\frac{n(q_0) . o}{n(q_0) . d}, \\qquad
    P(q_0) = o + \\lambda d, \\qquad (x, y) = (e(q_0) . P, P_Y),

and the planar IK of :mod:`handposture.ik` gives ``q2`` from ``|S(q2)| = |(x - d0, y)|`` and
``q1 = atan2(y, x - d0) - arg S(q2)``. One cue gives two equations for three angles, so the
candidates form a one-parameter family in ``q0``: it is sampled over the model's abduction range
(all fingers and candidates at once, as arrays) and, while tracking, also at the abductions whose
plane meets the line of sight at depths spread evenly over the finger's reach
(:meth:`FingerSolver.family_grid`: seen edge-on, a finger's whole reachable stretch lies within a
sliver of abduction that an even grid steps over), and the candidate kept maximises

.. math::

    \\mathrm{margin}(q) - w \\sum_k \\left(\\frac{q_k - \\hat q_k}{\\Delta_k}\\right)^2,

where ``margin`` is the smallest distance of ``q1``, ``q2`` to their limits relative to their ranges
(negative outside, i.e. for an unreachable tip), ``\\hat q`` the prediction from the previous frames
and ``\\Delta_k`` the joint ranges. The chosen candidate is then solved exactly (bracketed root
polished by Newton), so its tip lies on the line of sight and reprojects onto the cue.

``|S(q2)|`` is tabulated once per finger; the model is checked to make it monotonic over the
flexion range (the case for any real hand), else the exact per-candidate root of
:func:`handposture.ik.planar_finger_ik` is used.
"""

from __future__ import annotations

import numpy as np

from .finger_plain import FingerFit, PlainFloatTail  # noqa: F401 (FingerFit: the solver's result)
from .ik import chain_vector, planar_finger_ik
from .model import HandModel

#: Fingers handled here, as indices into the model's finger list.
PLANAR_FINGERS: tuple[int, ...] = (1, 2, 3, 4)

#: Abductions added to the uniform grid per frame, at depths spread evenly along each line of sight
#: (see :meth:`FingerSolver.family_grid`).
DEPTH_SAMPLES = 16


class FingerSolver(PlainFloatTail):
    """Vectorised abduction search for index..little.

    Parameters
    ----------
    model:
        The hand model.
    candidates:
        Number of ``q0`` samples over each finger's abduction range.
    prediction_weight:
        Weight ``w`` of the prediction term.
    """

    def __init__(self, model: HandModel, candidates: int = 33, prediction_weight: float = 2.0,
                 rest_weight: float = 0.0, table_size: int = 512):
        self.model = model
        self.fingers = [model.fingers[i] for i in PLANAR_FINGERS]
        self.candidates = int(candidates)
        self.prediction_weight = float(prediction_weight)
        self.rest_weight = float(rest_weight)
        self.rest_q0 = np.array([f.rest_rad[0] for f in self.fingers])[:, None]
        lo = np.stack([f.lower_rad for f in self.fingers])  # (4, 3)
        hi = np.stack([f.upper_rad for f in self.fingers])
        self.lower, self.upper = lo, hi
        self.span = np.maximum(hi - lo, 1e-6)
        s = np.linspace(0.0, 1.0, self.candidates)
        self.q0_grid = lo[:, :1] + (hi[:, :1] - lo[:, :1]) * s[None, :]  # (4, K)
        self.d0 = np.array([f.lengths_m[0] for f in self.fingers])[:, None]
        self.tables = []
        self.monotonic = True
        for f in self.fingers:
            q2 = np.linspace(f.flexion_rad[1, 0], f.flexion_rad[1, 1], table_size)
            sx, sy = chain_vector(f, q2)
            norm = np.hypot(sx, sy)
            if not np.all(np.diff(norm) < 0):
                self.monotonic = False
            # np.interp needs increasing abscissae: store reversed.
            self.tables.append((norm[::-1].copy(), q2[::-1].copy()))
        self.r_min = np.array([t[0][0] for t in self.tables])[:, None]
        self.r_max = np.array([t[0][-1] for t in self.tables])[:, None]
        self._r_span = self.r_max - self.r_min
        self._q1_limits = (lo[:, 1:2], hi[:, 1:2], self.span[:, 1:2])  # (4, 1) each
        L = np.array([f.lengths_m for f in self.fingers])
        self._d123 = (L[:, 1], L[:, 2], L[:, 3])
        self._d123_columns = (L[:, 1:2], L[:, 2:3], L[:, 3:4])  # (4, 1) each, for q2 (4, K)
        # Plain-float copies of the per-finger constants for :meth:`_tail_plain`.
        self._table_lists = [(norm.tolist(), q2.tolist()) for norm, q2 in self.tables]
        self._d123_lists = L[:, 1:].tolist()
        self._d0_list = self.d0[:, 0].tolist()
        self._lo_lists, self._hi_lists, self._span_lists = lo.tolist(), hi.tolist(), self.span.tolist()
        self._r_lists = np.concatenate([self.r_min, self.r_max], axis=1).tolist()
        self._q0_step = ((hi[:, 0] - lo[:, 0]) / (self.candidates - 1)).tolist()
        self._rest_q0_list = self.rest_q0[:, 0].tolist()
        self._rest = np.stack([f.rest_rad for f in self.fingers])

    # -------------------------------------------------------------- pieces
    def _q2_from_distance(self, r: np.ndarray, q2_hint: np.ndarray | None = None) -> np.ndarray:
        """``q2`` with ``|S(q2)| = r`` per finger row (r shape (4, K)); outside the span: clamped."""
        out = np.empty_like(r)
        for i, (norm, q2) in enumerate(self.tables):
            if self.monotonic:
                out[i] = np.interp(r[i], norm, q2)
            else:  # pragma: no cover - only for odd models
                hint = None if q2_hint is None else q2_hint[i]
                res = planar_finger_ik(self.fingers[i], np.stack([r[i] + self.d0[i], 0 * r[i]], -1),
                                       q2_hint_rad=hint)
                out[i] = res.q_rad[..., 2]
        return out

    def _newton_q2(self, q2: np.ndarray, r: np.ndarray, steps: int = 2) -> np.ndarray:
        """Polish ``|S(q2)| = r`` by Newton steps, staying in the limits."""
        lo, hi = self.lower[:, 2:3], self.upper[:, 2:3]
        for _ in range(steps):
            sx, sy, dsx, dsy = self._chain(q2)
            norm = np.hypot(sx, sy)
            deriv = (sx * dsx + sy * dsy) / norm
            with np.errstate(divide="ignore", invalid="ignore"):
                step = np.where(np.abs(deriv) > 1e-9, (norm - r) / deriv, 0.0)
            q2 = np.clip(q2 - step, lo, hi)
        return q2

    def _chain(self, q2: np.ndarray, derivative: bool = True):
        """``S(q2)`` and (unless ``derivative`` is False: None) its derivative per finger row; q2 (4, ...)."""
        if q2.ndim == 2:
            d1, d2, d3 = self._d123_columns
        else:
            d1, d2, d3 = (d.reshape((4,) + (1,) * (q2.ndim - 1)) for d in self._d123)
        k = 1.0 + 2.0 / 3.0
        c2, s2, c3, s3 = np.cos(q2), np.sin(q2), np.cos(k * q2), np.sin(k * q2)
        if not derivative:
            return d1 + d2 * c2 + d3 * c3, d2 * s2 + d3 * s3, None, None
        return d1 + d2 * c2 + d3 * c3, d2 * s2 + d3 * s3, -d2 * s2 - k * d3 * s3, d2 * c2 + k * d3 * c3

    def evaluate(self, origin_hand: np.ndarray, dirs_hand: np.ndarray, q0: np.ndarray):
        """Candidates for abductions ``q0`` (4, K): angles (4, K, 3), margin (4, K), lambda (4, K).

        ``origin_hand`` (3,) is the optical centre and ``dirs_hand`` (4, 3) the tips' lines of sight,
        both in the hand frame.
        """
        s, c = np.sin(q0), np.cos(q0)
        ox, oy, oz = origin_hand
        dx, dy, dz = dirs_hand[:, 0:1], dirs_hand[:, 1:2], dirs_hand[:, 2:3]
        n_o = s * ox + c * oz
        n_d = s * dx + c * dz
        with np.errstate(divide="ignore", invalid="ignore"):
            lam = -n_o / n_d
            px, py, pz = ox + lam * dx, oy + lam * dy, oz + lam * dz
        x = c * px - s * pz
        a, b = x - self.d0, py
        r = np.hypot(a, b)
        q2 = self._q2_from_distance(r)
        sx, sy, _, _ = self._chain(q2, derivative=False)
        q1 = np.arctan2(b, a) - np.arctan2(sy, sx)
        q1 = (q1 + np.pi) % (2 * np.pi) - np.pi
        lo1, hi1, span1 = self._q1_limits
        r_min, r_max = self.r_min, self.r_max
        m1 = np.minimum(q1 - lo1, hi1 - q1) / span1
        m2 = np.minimum(r - r_min, r_max - r) / self._r_span * 0.5
        margin = np.minimum(m1, m2)
        margin = np.where(np.isfinite(lam) & (lam > 0), margin, -10.0)
        q = np.empty(q1.shape + (3,))
        q[..., 0], q[..., 1], q[..., 2] = q0, q1, q2
        return q, margin, lam

    def family_grid(self, origin_hand: np.ndarray, dirs_hand: np.ndarray,
                    extra_q0: np.ndarray | None = None) -> np.ndarray:
        """Abductions (4, K + DEPTH_SAMPLES [+ 1]) to search, sorted per finger: the uniform grid
        :attr:`q0_grid`, ``extra_q0`` (4,) if given (the prediction), and the abductions whose plane
        passes through points spread evenly in depth along each line of sight.

        The family's depth ``lambda(q0) = -n(q0).o / n(q0).d`` is singular where the finger plane
        contains the line of sight (a finger seen edge-on): there the whole reachable stretch of the
        line lies within a fraction of a degree of abduction, which a uniform grid can step over and
        call the tip unreachable. A point ``P = o + lambda d`` lies in the plane of
        ``q0 = atan2(-P_z, P_x)``; the depths are spread over the stretch of the line inside the
        ball of radius ``d0 + r_max`` (the finger's reach) about the wrist centre, and the
        abductions clipped to the limits.
        """
        grids = [self.q0_grid]
        if extra_q0 is not None:
            extra = np.asarray(extra_q0, float).reshape(4, 1)
            grids.append(np.clip(extra, self.lower[:, :1], self.upper[:, :1]))
        o = np.asarray(origin_hand, float)
        d = np.asarray(dirs_hand, float)
        reach = (self.d0 + self.r_max)[:, 0]
        od = d @ o
        disc = od * od - o @ o + reach * reach
        half = np.sqrt(np.maximum(disc, 0.0))
        near, far = np.maximum(-od - half, 1e-3), -od + half
        s = (np.arange(DEPTH_SAMPLES) + 0.5) / DEPTH_SAMPLES
        lam = near[:, None] + (far - near)[:, None] * s[None, :]
        P = o + lam[..., None] * d[:, None, :]
        q0 = np.arctan2(-P[..., 2], P[..., 0])
        q0 = np.where(((disc > 0) & (far > near))[:, None], q0, self.rest_q0)
        grids.append(np.clip(q0, self.lower[:, :1], self.upper[:, :1]))
        return np.sort(np.concatenate(grids, axis=1), axis=1)

    # -------------------------------------------------------------- fit
    def fit(self, rotation: np.ndarray, translation_m: np.ndarray, rays_camera: np.ndarray,
            seen: np.ndarray, predicted_rad: np.ndarray | None = None) -> FingerFit:
        """Fit index..little to the lines of sight of their tip cues.

        Parameters
        ----------
        rotation, translation_m:
            Wrist pose (``p_camera = R p_hand + t``).
        rays_camera:
            Shape (4, 3): unit lines of sight of the tip cues in the camera frame (rows of unseen
            tips are ignored).
        seen:
            Shape (4,), bool.
        predicted_rad:
            Shape (4, 3): predicted ``(q0, q1, q2)``, or None (first frame: margin only).
        """
        R = np.asarray(rotation, float)
        t = np.asarray(translation_m, float)
        seen = np.asarray(seen, bool)
        pred = None if predicted_rad is None else np.asarray(predicted_rad, float)
        origin = -(R.T @ t)
        rays = np.where(seen[:, None], np.asarray(rays_camera, float), np.array([0.0, 0.0, 1.0]))
        dirs = rays @ R  # rows R^T d
        q0 = self.q0_grid
        if pred is not None:
            q0 = np.concatenate([q0, np.clip(pred[:, :1], self.lower[:, :1], self.upper[:, :1])], axis=1)
        q, margin, lam = self.evaluate(origin, dirs, q0)
        score = self.rule_score(q0, q, margin, pred)
        best = np.argmax(score, axis=1)
        fast = self._tail_plain(origin, dirs, q0, score, best, seen, pred)
        if fast is not None:
            return fast
        return self._tail_arrays(origin, dirs, q0, score, best, seen, pred)

    def rule_score(self, q0: np.ndarray, q: np.ndarray, margin: np.ndarray,
                   predicted_rad: np.ndarray | None) -> np.ndarray:
        """The score of the module docstring (4, K) of candidates ``q`` (4, K, 3) at abductions
        ``q0`` (4, K) with their margins (4, K): margin, rest and prediction terms."""
        score = margin - self.rest_weight * ((q0 - self.rest_q0) / self.span[:, :1]) ** 2
        if predicted_rad is not None:
            dq = (q - np.asarray(predicted_rad, float)[:, None, :]) / self.span[:, None, :]
            score = score - self.prediction_weight * np.sum(dq * dq, axis=-1)
        return score

    def fit_scored(self, rotation: np.ndarray, translation_m: np.ndarray, rays_camera: np.ndarray,
                   seen: np.ndarray, score: np.ndarray, predicted_rad: np.ndarray | None = None,
                   q0_grid: np.ndarray | None = None) -> FingerFit:
        """Fit index..little at the abduction that maximises a given ``score`` (4, K) over
        ``q0_grid`` (default :attr:`q0_grid`; any grid sorted per finger, e.g. :meth:`family_grid`)
        (for instance a filter's log posterior), refined by a parabola through the
        best sample and its neighbours, then solved exactly. Other arguments as :meth:`fit`
        (``predicted_rad`` only fills the unseen rows)."""
        R = np.asarray(rotation, float)
        t = np.asarray(translation_m, float)
        seen = np.asarray(seen, bool)
        pred = None if predicted_rad is None else np.asarray(predicted_rad, float)
        origin = -(R.T @ t)
        dirs = np.where(seen[:, None], np.asarray(rays_camera, float), np.array([0.0, 0.0, 1.0])) @ R
        score = np.asarray(score, float)
        rows, K = np.arange(4), score.shape[1]
        best = np.argmax(score, axis=1)
        bl, br = np.clip(best - 1, 0, K - 1), np.clip(best + 1, 0, K - 1)
        f0, fl, fr = score[rows, best], score[rows, bl], score[rows, br]
        denom = fl - 2 * f0 + fr
        inner = (best > 0) & (best < K - 1) & (denom < -1e-12)
        if q0_grid is None:
            with np.errstate(divide="ignore", invalid="ignore"):
                off = np.where(inner, np.clip(0.5 * (fl - fr) / denom, -0.5, 0.5), 0.0)
            q0 = self.q0_grid[rows, best] + off * (self.upper[:, 0] - self.lower[:, 0]) / (K - 1)
        else:
            g = np.asarray(q0_grid, float)
            q0 = _parabola_vertex(g[rows, bl], g[rows, best], g[rows, br], fl, f0, fr, inner)
        zero = np.zeros(4, int)
        return self._tail_arrays(origin, dirs, q0[:, None], np.zeros((4, 1)), zero, seen, pred)

    def _tail_arrays(self, origin, dirs, q0, score, best, seen, pred) -> FingerFit:
        """The fit after the grid search, as arrays (all four fingers at once)."""
        rows = np.arange(4)
        # Refine q0 by a parabola through the best sample and its neighbours on the grid.
        K = self.candidates
        q0_best = q0[rows, best]
        inner = (best > 0) & (best < K - 1)
        if np.any(inner):
            bl = np.clip(best - 1, 0, K - 1)
            br = np.clip(best + 1, 0, K - 1)
            f0, fl, fr = score[rows, best], score[rows, bl], score[rows, br]
            denom = fl - 2 * f0 + fr
            with np.errstate(divide="ignore", invalid="ignore"):
                off = np.where(inner & (denom < -1e-12), 0.5 * (fl - fr) / denom, 0.0)
            off = np.clip(off, -0.5, 0.5)
            step = (self.upper[:, 0] - self.lower[:, 0]) / (K - 1)
            q0_ref = q0_best + off * step
            # The kept sample and its refinement in one evaluation (columns 0 and 1).
            q2c, m2c, l2c = self.evaluate(origin, dirs, np.stack([q0_best, q0_ref], axis=1))
            qr, mr = q2c[:, 1:], m2c[:, 1:]
            sr = mr[:, 0] - self.rest_weight * ((q0_ref - self.rest_q0[:, 0]) / self.span[:, 0]) ** 2
            if pred is not None:
                dq = (qr[:, 0] - pred) / self.span
                sr = sr - self.prediction_weight * np.sum(dq * dq, axis=-1)
            better = sr >= score[rows, best]
            q0_best = np.where(better, q0_ref, q0_best)
            pick = better.astype(int)
            qk, mk, lk = (x[rows, pick][:, None] for x in (q2c, m2c, l2c))
        else:
            # Exact solve of the kept candidate.
            qk, mk, lk = self.evaluate(origin, dirs, q0_best[:, None])
        s, c = np.sin(q0_best), np.cos(q0_best)
        lam_k = lk[:, 0]
        with np.errstate(invalid="ignore"):
            P = origin[None, :] + lam_k[:, None] * dirs
        a = (c * P[:, 0] - s * P[:, 2]) - self.d0[:, 0]
        b = P[:, 1]
        r = np.hypot(a, b)
        q2 = self._newton_q2(qk[:, 0, 2:3], r[:, None])[:, 0]
        sx, sy, _, _ = self._chain(q2[:, None], derivative=False)
        q1 = np.arctan2(b, a) - np.arctan2(sy[:, 0], sx[:, 0])
        q1 = (q1 + np.pi) % (2 * np.pi) - np.pi
        q_exact = np.stack([q0_best, q1, q2], axis=-1)
        inside = np.all((q_exact >= self.lower - 1e-9) & (q_exact <= self.upper + 1e-9), axis=1)
        r_ok = (r <= self.r_max[:, 0] + 1e-12) & (r >= self.r_min[:, 0] - 1e-12)
        reachable = seen & inside & r_ok & np.isfinite(lam_k) & (lam_k > 0)
        q_out = np.clip(q_exact, self.lower, self.upper)
        q_out = np.where(np.isfinite(q_out), q_out, self.lower)
        if pred is not None:
            q_out = np.where(seen[:, None], q_out, pred)
        else:
            rest = np.stack([f.rest_rad for f in self.fingers])
            q_out = np.where(seen[:, None], q_out, rest)
        return FingerFit(q_out, seen.copy(), reachable, np.where(seen, mk[:, 0], np.nan),
                         np.where(seen, lam_k, np.nan))

    def tables_span(self) -> tuple[np.ndarray, np.ndarray]:
        """Per finger, the smallest and largest knuckle-to-tip distance ``|S|`` over the range."""
        return (np.array([t[0][0] for t in self.tables]), np.array([t[0][-1] for t in self.tables]))


def _parabola_vertex(xl, x0, xr, fl, f0, fr, inner):
    """Abscissa of the vertex of the parabola through ``(xl, fl), (x0, f0), (xr, fr)`` (unevenly
    spaced), kept between the midpoints to the neighbours; ``x0`` where not ``inner`` or degenerate.
    With ``a = x0 - xl`` and ``b = x0 - xr``:
    ``x* = x0 - (a^2 (f0 - fr) - b^2 (f0 - fl)) / (2 (a (f0 - fr) - b (f0 - fl)))``."""
    a, b = x0 - xl, x0 - xr
    num = a * a * (f0 - fr) - b * b * (f0 - fl)
    den = 2.0 * (a * (f0 - fr) - b * (f0 - fl))
    ok = inner & (a > 1e-12) & (b < -1e-12) & (np.abs(den) > 1e-300)
    with np.errstate(divide="ignore", invalid="ignore"):
        x = np.where(ok, x0 - num / np.where(ok, den, 1.0), x0)
    return np.clip(x, (xl + x0) / 2, (x0 + xr) / 2)
