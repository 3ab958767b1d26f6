"""QP solver back ends, chosen by name, that solve the controller's problem

.. math::

    \\min_x \\tfrac12 x^T P x + c^T x \\quad \\text{s.t.} \\quad l \\le A x \\le u, \\quad lb \\le x \\le ub

(two-sided rows ``A``, box ``lb, ub``). Every back end returns the solution or ``None`` (failure or
infeasibility) and never raises in the control loop.

- ``"osqp"`` (default): one ``osqp.OSQP`` problem set up at the first call and then only updated
  (``update(Px=..., q=..., Ax=..., l=..., u=...)``), warm-started from the previous solution. The
  constraint matrix is ``[I; A]`` with a fixed dense pattern so its values can be updated in place.
- ``"daqp"``: the dual active-set solver DAQP on the dense problem (box rows as simple bounds).
- any other name of :data:`qpsolvers.available_solvers`, or ``"qpsolvers:<name>"`` to force this
  path for ``osqp``/``daqp`` too: the problem as a :class:`qpsolvers.Problem` (``G = [A; -A]``,
  ``h = [u; -l]``, ``lb``, ``ub``) through :func:`qpsolvers.solve_problem`, set up afresh each call.
"""

from __future__ import annotations

import time

import numpy as np
import qpsolvers

from .errors import UnknownSolverError

_INF = 1e30


def available_backends() -> tuple[str, ...]:
    """Solver names :func:`make_backend` accepts on this machine."""
    names = list(qpsolvers.available_solvers)
    return tuple(names + [f"qpsolvers:{n}" for n in names])


def to_problem(P, c, A, lower, upper, lb, ub) -> qpsolvers.Problem:
    """The two-sided problem as a :class:`qpsolvers.Problem` (``G = [A; -A]``, ``h = [u; -l]``).

    Rows whose bounds are both infinite (a relaxed limit) are left out.
    """
    if A is not None and A.shape[0]:
        keep = (np.abs(upper) < _INF) | (np.abs(lower) < _INF)
        A, lower, upper = A[keep], lower[keep], upper[keep]
    if A is None or not A.shape[0]:
        return qpsolvers.Problem(P, c, lb=lb, ub=ub)
    lo = np.maximum(lower, -_INF)
    hi = np.minimum(upper, _INF)
    return qpsolvers.Problem(P, c, G=np.vstack([A, -A]), h=np.concatenate([hi, -lo]), lb=lb, ub=ub)


class OsqpBackend:
    """Persistent, warm-started OSQP (see the module docstring). ``options`` go to ``OSQP.setup``."""

    name = "osqp"
    DEFAULTS = {"eps_abs": 1e-5, "eps_rel": 1e-5, "polishing": False, "warm_starting": True,
                "verbose": False, "max_iter": 4000}

    def __init__(self, **options):
        import osqp

        self._osqp = osqp
        self.options = {**self.DEFAULTS, **options}
        self._solver = None
        self._ok = {osqp.SolverStatus.OSQP_SOLVED, osqp.SolverStatus.OSQP_SOLVED_INACCURATE}
        self.last_status = ""
        self.last_iterations = 0

    def _setup(self, P, c, A, lower, upper, lb, ub):
        import scipy.sparse as sp

        n = P.shape[0]
        m = 0 if A is None else A.shape[0]
        rows, cols = np.triu_indices(n)
        order = np.lexsort((rows, cols))                    # column-major, rows ascending
        self._p_rows, self._p_cols = rows[order], cols[order]
        Pu = sp.csc_matrix((P[self._p_rows, self._p_cols], (self._p_rows, self._p_cols)), shape=(n, n))
        # [I; A] with every entry of A stored (column-major): data column j = [1, A[:, j]].
        self._a_data = np.ones((1 + m, n))
        if m:
            self._a_data[1:] = A
        indptr = np.arange(0, (1 + m) * n + 1, 1 + m)
        indices = np.concatenate([np.r_[j, n + np.arange(m)] for j in range(n)])
        Ac = sp.csc_matrix((self._a_data.ravel(order="F"), indices, indptr), shape=(n + m, n))
        self._l = np.empty(n + m)
        self._u = np.empty(n + m)
        self._fill_bounds(lower, upper, lb, ub)
        self._solver = self._osqp.OSQP()
        self._solver.setup(P=Pu, q=c, A=Ac, l=self._l, u=self._u, **self.options)
        self._m = m

    def _fill_bounds(self, lower, upper, lb, ub):
        n = lb.size
        np.clip(lb, -_INF, _INF, out=self._l[:n])
        np.clip(ub, -_INF, _INF, out=self._u[:n])
        if lower is not None and lower.size:
            np.clip(lower, -_INF, _INF, out=self._l[n:])
            np.clip(upper, -_INF, _INF, out=self._u[n:])

    def solve(self, P, c, A, lower, upper, lb, ub) -> np.ndarray | None:
        """Solve, updating the persistent problem in place; ``None`` when OSQP does not report solved."""
        try:
            if self._solver is None:
                self._setup(P, c, A, lower, upper, lb, ub)
            else:
                self._fill_bounds(lower, upper, lb, ub)
                if self._m:
                    self._a_data[1:] = A
                self._solver.update(Px=P[self._p_rows, self._p_cols], q=c,
                                    Ax=self._a_data.ravel(order="F"), l=self._l, u=self._u)
            result = self._solver.solve()
        except (ValueError, RuntimeError) as exc:
            self.last_status = f"error: {exc}"
            return None
        self.last_status = str(result.info.status)
        self.last_iterations = int(result.info.iter)
        if result.info.status_val not in self._ok or not np.all(np.isfinite(result.x)):
            return None
        return result.x


class DaqpBackend:
    """DAQP on the dense problem; box bounds as DAQP simple bounds; ``options`` go to ``daqp.solve``."""

    name = "daqp"

    def __init__(self, **options):
        import daqp

        self._daqp = daqp
        self.options = options
        self.last_status = ""
        self.last_iterations = 0
        self._bu = self._bl = self._sense = None

    def solve(self, P, c, A, lower, upper, lb, ub) -> np.ndarray | None:
        n = lb.size
        m = 0 if A is None else A.shape[0]
        if self._bu is None or self._bu.size != n + m:
            self._bu, self._bl = np.empty(n + m), np.empty(n + m)
            self._sense = np.zeros(n + m, dtype=np.int32)
            self._A = np.zeros((m, n))
        np.clip(ub, -_INF, _INF, out=self._bu[:n])
        np.clip(lb, -_INF, _INF, out=self._bl[:n])
        if m:
            np.clip(upper, -_INF, _INF, out=self._bu[n:])
            np.clip(lower, -_INF, _INF, out=self._bl[n:])
            self._A[:] = A
        try:
            x, _, flag, info = self._daqp.solve(P, c, self._A, self._bu, self._bl, self._sense,
                                                **self.options)
        except (ValueError, RuntimeError) as exc:
            self.last_status = f"error: {exc}"
            return None
        self.last_status = f"exitflag {flag}"
        self.last_iterations = int(info.get("iterations", 0))
        if flag < 1 or not np.all(np.isfinite(x)):
            return None
        return np.asarray(x)


class QpsolversBackend:
    """Any qpsolvers solver, through :func:`qpsolvers.solve_problem` (set up afresh each call)."""

    def __init__(self, solver: str, **options):
        self.name = f"qpsolvers:{solver}"
        self.solver = solver
        self.options = options
        self.last_status = ""
        self.last_iterations = 0

    def solve(self, P, c, A, lower, upper, lb, ub) -> np.ndarray | None:
        problem = to_problem(P, c, A, lower, upper, lb, ub)
        try:
            solution = qpsolvers.solve_problem(problem, solver=self.solver, **self.options)
        except Exception as exc:  # noqa: BLE001 - any back-end failure must become a safe command
            self.last_status = f"error: {type(exc).__name__}: {exc}"
            return None
        ok = solution.found and solution.x is not None and np.all(np.isfinite(solution.x))
        self.last_status = "solved" if ok else "not found"
        return solution.x if ok else None


def make_backend(name: str = "osqp", **options):
    """The back end for a solver name (see the module docstring).

    Raises
    ------
    UnknownSolverError
        If the name is not a qpsolvers solver installed here; the message lists those that are.
    """
    key = str(name).strip().lower()
    generic = key.startswith("qpsolvers:")
    solver = key.split(":", 1)[1] if generic else key
    if solver not in qpsolvers.available_solvers:
        known = {n[:-len("_solve_qp")] for n in getattr(qpsolvers.solvers, "__all__", ())
                 if n.endswith("_solve_qp")}
        what = "known to qpsolvers but not installed" if solver in known else "unknown"
        raise UnknownSolverError(
            f"QP solver '{name}' is {what}; choose one of {list(available_backends())} "
            "(install others with e.g. 'pip install qpsolvers[open_source_solvers]')")
    if not generic and solver == "osqp":
        return OsqpBackend(**options)
    if not generic and solver == "daqp":
        return DaqpBackend(**options)
    return QpsolversBackend(solver, **options)


def timed_solve(backend, *args) -> tuple[np.ndarray | None, float]:
    """``(x, seconds)`` of one back-end call."""
    t0 = time.perf_counter()
    x = backend.solve(*args)
    return x, time.perf_counter() - t0
