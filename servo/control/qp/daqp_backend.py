"""DAQP, the dual active-set solver, on the dense problem (the box rows as its simple bounds)."""

from __future__ import annotations

import numpy as np

from .backend import QPBackend
from .problem import Problem
from .solution import Solution, is_finite


class DaqpBackend(QPBackend):
    """DAQP on the dense problem; ``options`` go to ``daqp.solve``."""

    name = "daqp"

    def __init__(self, **options):
        import daqp

        self._daqp = daqp
        self.options = options
        self._sense = None

    def solve(self, problem: Problem) -> Solution:
        P, c, A, lower, upper = problem
        if self._sense is None or self._sense.size != lower.size:
            self._sense = np.zeros(lower.size, dtype=np.int32)
        try:
            x, _, flag, info = self._daqp.solve(P, c, A, upper, lower, self._sense, **self.options)
        except (ValueError, RuntimeError, TypeError) as exc:
            return Solution(None, f"error: {exc}", False)
        iterations = int(info.get("iterations", 0))
        found = flag >= 1 and is_finite(x)
        return Solution(x if found else None, f"exitflag {flag}", found, iterations)  # x: fresh each call
