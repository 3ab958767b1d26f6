"""Persistent, warm-started OSQP: the default back end.

One ``osqp.OSQP`` problem is set up at the first call and then only updated (``P``, ``c``, ``A`` values
and bounds), warm-started from the previous solution. The constraint matrix ``[I; A]`` has a fixed
dense pattern so its values are updated in place. On osqp >= 1.0 the compiled solver object is called
directly (``update_data_vec``, ``update_data_mat``, ``solve``), skipping the Python wrapper's per-call
warnings and result copies, which cost more than the solve itself for this 7-variable problem.
"""

from __future__ import annotations

import numpy as np

from .backend import QPBackend
from .problem import Problem
from .solution import Solution, is_finite


class OsqpBackend(QPBackend):
    """Persistent, warm-started OSQP (see the module docstring). ``options`` go to ``OSQP.setup``."""

    name = "osqp"
    DEFAULTS = {"eps_abs": 1e-5, "eps_rel": 1e-5, "polishing": False, "warm_starting": True,
                "verbose": False, "max_iter": 4000, "check_termination": 5, "scaling": 1,
                # A fixed rho-adaptation interval: OSQP's default (0) adapts on wall-clock time, so a
                # loaded machine would give other iterates, and trials would not be reproducible.
                "adaptive_rho_interval": 25}

    def __init__(self, **options):
        import osqp

        self._osqp = osqp
        self.options = {**self.DEFAULTS, **options}
        self._solver = None
        self._ext = None
        self._ok = {int(osqp.SolverStatus.OSQP_SOLVED), int(osqp.SolverStatus.OSQP_SOLVED_INACCURATE)}
        self._names = {int(s): s.name for s in osqp.SolverStatus}

    def _setup(self, P, c, A, lower, upper) -> None:
        import scipy.sparse as sp

        n = P.shape[0]
        m = 0 if A is None else A.shape[0]
        rows, cols = np.triu_indices(n)
        order = np.lexsort((rows, cols))                    # column-major, rows ascending
        self._p_rows, self._p_cols = rows[order], cols[order]
        self._p_flat = self._p_rows * n + self._p_cols      # flat (row-major) indices of P's upper triangle
        self._px = np.empty(self._p_flat.size)
        Pu = sp.csc_matrix((P[self._p_rows, self._p_cols], (self._p_rows, self._p_cols)), shape=(n, n))
        # [I; A] with every entry of A stored, column-major: column j holds [1, A[:, j]].
        self._a_data = np.ones((n, 1 + m))                  # row j = CSC data of column j
        if m:
            self._a_data[:, 1:] = A.T
        indptr = np.arange(0, (1 + m) * n + 1, 1 + m)
        indices = np.concatenate([np.r_[j, n + np.arange(m)] for j in range(n)])
        Ac = sp.csc_matrix((self._a_data.ravel(), indices, indptr), shape=(n + m, n))
        solver = self._osqp.OSQP()
        solver.setup(P=Pu, q=c, A=Ac, l=lower, u=upper, **self.options)
        ext = getattr(solver, "_solver", None)
        if all(hasattr(ext, a) for a in ("update_data_vec", "update_data_mat", "solve", "info", "solution")):
            self._ext = ext
        self._m = m
        self._solver = solver                               # only once set up: a failed setup is retried

    def _update(self, P, c, A, lower, upper) -> None:
        """Write the step's values into the persistent problem."""
        if self._m:
            self._a_data[:, 1:] = A.T
        Px = P.take(self._p_flat, out=self._px)
        Ax = self._a_data.ravel()
        if self._ext is not None:
            self._ext.update_data_vec(q=c, l=lower, u=upper)
            self._ext.update_data_mat(P_x=Px, P_i=None, A_x=Ax, A_i=None)
        else:
            self._solver.update(Px=Px, q=c, Ax=Ax, l=lower, u=upper)

    def solve(self, problem: Problem) -> Solution:
        """Solve, updating the persistent problem in place; not found unless OSQP reports solved."""
        P, c, A, lower, upper = problem
        try:
            if self._solver is None:
                self._setup(P, c, A, lower, upper)
            else:
                self._update(P, c, A, lower, upper)
            if self._ext is not None:
                self._ext.solve()
                info = self._ext.info
                status, iterations = info.status_val, info.iter
                x = self._ext.solution.x if status in self._ok else None    # a fresh array
            else:
                result = self._solver.solve(raise_error=False)
                status, iterations = int(result.info.status_val), int(result.info.iter)
                x = np.array(result.x) if status in self._ok else None
        except Exception as exc:  # noqa: BLE001 - a failed solve must become a safe command
            return Solution(None, f"error: {type(exc).__name__}: {exc}", False)
        name = self._names.get(status, str(status))
        if x is None or not is_finite(x):
            return Solution(None, name, False, iterations)
        return Solution(x, name, True, iterations)
