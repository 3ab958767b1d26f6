"""What a QP back end returns (:class:`Solution`)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, slots=True)
class Solution:
    """The outcome of one solve.

    Attributes
    ----------
    x:
        The primal solution (n,), a fresh array of the call, or ``None`` when not found.
    status:
        The back end's status: its solver's name for it (``"OSQP_SOLVED"``, ``"exitflag 1"``,
        ``"solved"``) or ``"error: ..."`` when the solver raised.
    found:
        True when ``x`` is a solution (solved, and every entry finite).
    iterations:
        Solver iterations (0 when the back end does not say).
    """

    x: np.ndarray | None
    status: str
    found: bool
    iterations: int = 0


def is_finite(x: np.ndarray) -> bool:
    """Whether every entry of a solution is finite (one dot product: NaN and ±inf propagate into it;
    a solution beyond ~1e150 also counts as failed)."""
    return math.isfinite(x.dot(x))
