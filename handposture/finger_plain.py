"""The finger solver's result (:class:`FingerFit`) and its last step on plain Python floats
(:class:`PlainFloatTail`).

After the vectorised abduction search of :class:`handposture.fingers.FingerSolver`, each seen finger's
best candidate is refined (a parabola through the best grid sample and its neighbours) and solved
exactly: the flexion ``q2`` from the knuckle-to-tip distance ``|S(q2)| = |(x - d0, y)|`` by the
tabulated inverse and Newton steps, then ``q1 = atan2(y, x - d0) - arg S(q2)``. For four fingers of
one frame, scalar arithmetic is faster than NumPy's per-call overhead, so this step is written on
floats; it gives the numbers of the array version (:meth:`FingerSolver._tail_arrays`, kept for the
cases it does not cover) to rounding, within 1e-12 (``math.atan2`` and ``math.hypot`` may differ from
NumPy's in the last bit).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class FingerFit:
    """Result of fitting index..little to their tip cues.

    Attributes
    ----------
    angles_rad:
        Shape (4, 3): ``(q0, q1, q2)`` of index, middle, ring, little (rows of unseen tips are the
        prediction, untouched).
    fitted:
        Shape (4,), bool: the tip was seen and fitted.
    reachable:
        Shape (4,), bool: the fitted tip lies on the line of sight within the limits.
    margin:
        Shape (4,): the kept candidate's distance to critical positions (see :mod:`handposture.fingers`).
    depth_m:
        Shape (4,): distance from the optical centre to the fitted tip along the line of sight.
    """

    angles_rad: np.ndarray
    fitted: np.ndarray
    reachable: np.ndarray
    margin: np.ndarray
    depth_m: np.ndarray



class PlainFloatTail:
    """The plain-float refinement and exact solution, mixed into
    :class:`handposture.fingers.FingerSolver` (it uses the solver's tables, limits and weights)."""

    def _interp(self, i: int, r: float) -> float:
        """``numpy.interp(r, norm_i, q2_i)`` on plain floats (same formula and end rules)."""
        xp, fp = self._table_lists[i]
        if r != r:
            return math.nan
        if r <= xp[0]:
            return fp[0]
        if r >= xp[-1]:
            return fp[-1]
        j = bisect.bisect_right(xp, r) - 1
        slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j])
        out = slope * (r - xp[j]) + fp[j]
        if out != out:
            out = slope * (r - xp[j + 1]) + fp[j + 1]
            if out != out and fp[j] == fp[j + 1]:
                out = fp[j]
        return out

    def _chain1(self, i: int, q2: float):
        """:meth:`_chain` of finger ``i`` at one ``q2``, plain floats."""
        d1, d2, d3 = self._d123_lists[i]
        k = 1.0 + 2.0 / 3.0
        c2, s2, c3, s3 = math.cos(q2), math.sin(q2), math.cos(k * q2), math.sin(k * q2)
        return d1 + d2 * c2 + d3 * c3, d2 * s2 + d3 * s3, -d2 * s2 - k * d3 * s3, d2 * c2 + k * d3 * c3

    def _evaluate1(self, i: int, o, d, q0: float):
        """:meth:`evaluate` of finger ``i`` at one ``q0``: ``(q1, q2, margin, lam)``; None if degenerate."""
        s, c = math.sin(q0), math.cos(q0)
        n_d = s * d[0] + c * d[2]
        if n_d == 0.0:
            return None
        lam = -(s * o[0] + c * o[2]) / n_d
        if not (math.isfinite(lam) and lam > 0):
            return None
        px, py, pz = o[0] + lam * d[0], o[1] + lam * d[1], o[2] + lam * d[2]
        a, b = (c * px - s * pz) - self._d0_list[i], py
        r = math.hypot(a, b)
        q2 = self._interp(i, r)
        sx, sy, _, _ = self._chain1(i, q2)
        q1 = (math.atan2(b, a) - math.atan2(sy, sx) + math.pi) % (2 * math.pi) - math.pi
        lo, hi, span = self._lo_lists[i], self._hi_lists[i], self._span_lists[i]
        r_min, r_max = self._r_lists[i]
        m1 = min(q1 - lo[1], hi[1] - q1) / span[1]
        m2 = min(r - r_min, r_max - r) / (r_max - r_min) * 0.5
        return q1, q2, min(m1, m2), lam

    def _tail_plain(self, origin, dirs, q0, score, best, seen, pred) -> FingerFit | None:
        """:meth:`_tail_arrays` on plain floats, finger by finger, seen fingers only.

        Returns None (the caller then runs the array version) when a seen finger's line of sight
        is degenerate (parallel to its plane, or meeting it behind the camera) or the tables are
        not monotonic.
        """
        if not self.monotonic:
            return None
        o = origin.tolist()
        D = dirs.tolist()
        q0l, sc, bl = q0.tolist(), score.tolist(), best.tolist()
        seen_l = seen.tolist()
        pl = None if pred is None else pred.tolist()
        q_out = (pred.copy() if pred is not None else self._rest.copy())
        reachable = np.zeros(4, bool)
        margin = np.full(4, np.nan)
        depth = np.full(4, np.nan)
        for i in range(4):
            if not seen_l[i]:
                continue
            fit = self._plain_finger(i, o, D[i], q0l[i], sc[i], bl[i], None if pl is None else pl[i])
            if fit is None:
                return None
            q_out[i], reachable[i], margin[i], depth[i] = fit
        return FingerFit(q_out, seen.copy(), reachable, margin, depth)

    def _plain_finger(self, i, o, d, q0_row, score_row, k, pred_row):
        """One seen finger of :meth:`_tail_plain`: the best knuckle angle refined by a parabola
        through the scores of its neighbours (kept when its score is not lower), then ``q1, q2``.

        Returns ``(q clamped to the limits, reachable, margin, depth)`` or None when degenerate.
        """
        K = self.candidates
        span = self._span_lists[i]
        q0b = q0_row[k]
        chosen = None
        if 0 < k < K - 1:
            f0, fl, fr = score_row[k], score_row[k - 1], score_row[k + 1]
            denom = fl - 2 * f0 + fr
            off = 0.5 * (fl - fr) / denom if denom < -1e-12 else 0.0
            off = min(max(off, -0.5), 0.5)
            q0r = q0b + off * self._q0_step[i]
            ev = self._evaluate1(i, o, d, q0r)
            if ev is None:
                return None
            sr = ev[2] - self.rest_weight * ((q0r - self._rest_q0_list[i]) / span[0]) ** 2
            if pred_row is not None:
                p = pred_row
                sr = sr - self.prediction_weight * (((q0r - p[0]) / span[0]) ** 2
                                                    + ((ev[0] - p[1]) / span[1]) ** 2
                                                    + ((ev[1] - p[2]) / span[2]) ** 2)
            if sr >= f0:
                chosen, q0b = ev, q0r
        if chosen is None:
            chosen = self._evaluate1(i, o, d, q0b)
            if chosen is None:
                return None
        _, q2, m_k, lam = chosen
        return self._plain_flexion(i, o, d, q0b, q2, m_k, lam)

    def _plain_flexion(self, i, o, d, q0b, q2, m_k, lam):
        """``q2`` by two Newton steps on ``|S(q2)| = r`` (``r`` the knuckle-to-point distance in the
        finger plane of the point at depth ``lam`` on the line of sight), then ``q1`` from the angle
        of that point; the result of :meth:`_plain_finger`."""
        lo, hi = self._lo_lists[i], self._hi_lists[i]
        s, c = math.sin(q0b), math.cos(q0b)
        px, py, pz = o[0] + lam * d[0], o[1] + lam * d[1], o[2] + lam * d[2]
        a, b = (c * px - s * pz) - self._d0_list[i], py
        r = math.hypot(a, b)
        for _ in range(2):  # _newton_q2
            sx, sy, dsx, dsy = self._chain1(i, q2)
            norm = math.hypot(sx, sy)
            deriv = (sx * dsx + sy * dsy) / norm
            step = (norm - r) / deriv if abs(deriv) > 1e-9 else 0.0
            q2 = min(max(q2 - step, lo[2]), hi[2])
        sx, sy, _, _ = self._chain1(i, q2)
        q1 = (math.atan2(b, a) - math.atan2(sy, sx) + math.pi) % (2 * math.pi) - math.pi
        qe = (q0b, q1, q2)
        if not all(math.isfinite(v) for v in qe):
            return None
        inside = all(lo[j] - 1e-9 <= qe[j] <= hi[j] + 1e-9 for j in range(3))
        r_min, r_max = self._r_lists[i]
        reachable = inside and r_min - 1e-12 <= r <= r_max + 1e-12
        return [min(max(qe[j], lo[j]), hi[j]) for j in range(3)], reachable, m_k, lam
