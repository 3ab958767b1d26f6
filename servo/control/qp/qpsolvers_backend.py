"""Any solver of qpsolvers, through :func:`qpsolvers.solve_problem`, set up afresh at each call.

The problem goes over in the one-sided form (``G = [A; -A]``, ``h = [u; -l]``, ``lb``, ``ub``,
:meth:`~servo.control.qp.problem.Problem.to_qpsolvers`).
"""

from __future__ import annotations

import numpy as np
import qpsolvers

from .backend import QPBackend
from .osqp_backend import OsqpBackend
from .problem import Problem
from .solution import Solution


class QpsolversBackend(QPBackend):
    """Any qpsolvers solver, through :func:`qpsolvers.solve_problem` (set up afresh each call)."""

    def __init__(self, solver: str, **options):
        self.name = f"qpsolvers:{solver}"
        self.solver = solver
        if solver == "osqp":          # the tolerances of the persistent back end, for a fair comparison
            options = {"eps_abs": OsqpBackend.DEFAULTS["eps_abs"], "eps_rel": OsqpBackend.DEFAULTS["eps_rel"],
                       "polishing": False, **options}
        self.options = options

    def solve(self, problem: Problem) -> Solution:
        try:
            solution = qpsolvers.solve_problem(problem.to_qpsolvers(), solver=self.solver, **self.options)
        except Exception as exc:  # noqa: BLE001 - any back-end failure must become a safe command
            return Solution(None, f"error: {type(exc).__name__}: {exc}", False)
        ok = bool(solution.found and solution.x is not None and np.all(np.isfinite(solution.x)))
        return Solution(solution.x if ok else None, "solved" if ok else "not found", ok)
