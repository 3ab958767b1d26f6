"""The QP handed to a back end, apart from how it is solved.

.. math::

    \\min_x \\tfrac12 x^T P x + c^T x \\quad \\text{s.t.} \\quad l \\le [I; A] x \\le u

``l`` and ``u`` have ``n + m`` entries: the first ``n`` bound ``x`` itself (the box), the others the
``m`` rows of ``A``. Infinite bounds are written ``±1e30`` (:data:`INF`). The same problem in the
one-sided form of qpsolvers (``G x <= h``, ``lb <= x <= ub``) is :meth:`Problem.to_qpsolvers`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import qpsolvers

#: Magnitude standing for an infinite bound.
INF = 1e30


class Problem(NamedTuple):
    """``min ½ xᵀ P x + cᵀ x`` s.t. ``l <= [I; A] x <= u`` (the arrays are referred to, not copied).

    Attributes
    ----------
    P:
        Hessian (n, n), symmetric positive semi-definite.
    c:
        Linear cost (n,).
    A:
        Constraint rows (m, n), ``m`` possibly 0.
    l, u:
        Bounds (n + m,): the box on ``x``, then the rows of ``A``.
    """

    P: np.ndarray
    c: np.ndarray
    A: np.ndarray
    l: np.ndarray
    u: np.ndarray

    def to_qpsolvers(self) -> qpsolvers.Problem:
        """The problem as a :class:`qpsolvers.Problem` (see :func:`to_qpsolvers`)."""
        return to_qpsolvers(self.P, self.c, self.A, self.l, self.u)


def to_qpsolvers(P, c, A, lower, upper) -> qpsolvers.Problem:
    """The problem ``l <= [I; A] x <= u`` as a :class:`qpsolvers.Problem`.

    ``lb, ub`` are the first ``n`` bounds; the rows of ``A`` become ``G = [A; -A]``, ``h = [u; -l]``,
    leaving out rows whose bounds are both infinite (a relaxed limit).
    """
    n = P.shape[0]
    lb, ub = lower[:n], upper[:n]
    if A is not None and A.shape[0]:
        lo, hi = lower[n:], upper[n:]
        keep = (hi < INF) | (lo > -INF)
        A, lo, hi = A[keep], lo[keep], hi[keep]
    if A is None or not A.shape[0]:
        return qpsolvers.Problem(P, c, lb=lb, ub=ub)
    return qpsolvers.Problem(P, c, G=np.vstack([A, -A]), h=np.concatenate([hi, -lo]), lb=lb, ub=ub)
