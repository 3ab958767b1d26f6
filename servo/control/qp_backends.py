"""QP solver back ends, chosen by name, that solve the controller's problem

.. math::

    \\min_x \\tfrac12 x^T P x + c^T x \\quad \\text{s.t.} \\quad l \\le [I; A] x \\le u

given as ``solve(P, c, A, l, u)``: ``l`` and ``u`` have ``n + m`` entries, the first ``n`` bound ``x``
itself (box), the others the ``m`` rows of ``A``. Infinite bounds are written ``±1e30``
(:data:`INF`). Every back end returns the solution or ``None`` (failure or infeasibility) and never
raises in the control loop.

- ``"osqp"`` (default): one ``osqp.OSQP`` problem set up at the first call and then only updated
  (``P``, ``c``, ``A`` values and bounds), warm-started from the previous solution. The constraint
  matrix ``[I; A]`` has a fixed dense pattern so its values are updated in place. On osqp >= 1.0 the
  compiled solver object is called directly (``update_data_vec``, ``update_data_mat``, ``solve``),
  skipping the Python wrapper's per-call warnings and result copies, which cost more than the
  solve itself for this 7-variable problem.
- ``"daqp"``: the dual active-set solver DAQP on the dense problem (box rows as its simple bounds).
- any other name of :data:`qpsolvers.available_solvers`, or ``"qpsolvers:<name>"`` to force this
  path for ``osqp``/``daqp`` too: the problem as a :class:`qpsolvers.Problem` (``G = [A; -A]``,
  ``h = [u; -l]``, ``lb``, ``ub``) through :func:`qpsolvers.solve_problem`, set up afresh each call.
"""

from __future__ import annotations

import math

import numpy as np
import qpsolvers

from ..errors import UnknownSolverError

#: Magnitude standing for an infinite bound.
INF = 1e30


def _finite(x: np.ndarray) -> bool:
    """Whether every entry of a solution is finite (one dot product: NaN and ±inf propagate into it;
    a solution beyond ~1e150 also counts as failed)."""
    return math.isfinite(x.dot(x))


def available_backends() -> tuple[str, ...]:
    """Solver names :func:`make_backend` accepts on this machine."""
    names = list(qpsolvers.available_solvers)
    return tuple(names + [f"qpsolvers:{n}" for n in names])


def to_problem(P, c, A, lower, upper) -> qpsolvers.Problem:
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


class OsqpBackend:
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
        self._status: int | str = ""
        self.last_iterations = 0

    def _setup(self, P, c, A, lower, upper):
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

    def solve(self, P, c, A, lower, upper) -> np.ndarray | None:
        """Solve, updating the persistent problem in place; ``None`` when OSQP does not report solved."""
        try:
            if self._solver is None:
                self._setup(P, c, A, lower, upper)
            else:
                if self._m:
                    self._a_data[:, 1:] = A.T
                Px = P.take(self._p_flat, out=self._px)
                Ax = self._a_data.ravel()
                if self._ext is not None:
                    self._ext.update_data_vec(q=c, l=lower, u=upper)
                    self._ext.update_data_mat(P_x=Px, P_i=None, A_x=Ax, A_i=None)
                else:
                    self._solver.update(Px=Px, q=c, Ax=Ax, l=lower, u=upper)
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
            self._status = f"error: {type(exc).__name__}: {exc}"
            return None
        self._status = status
        self.last_iterations = iterations
        if x is None or not _finite(x):
            return None
        return x

    @property
    def last_status(self) -> str:
        """OSQP's status of the last solve (name), or the error message."""
        s = self._status
        return s if isinstance(s, str) else self._osqp.SolverStatus(s).name


class DaqpBackend:
    """DAQP on the dense problem; box bounds as DAQP simple bounds; ``options`` go to ``daqp.solve``."""

    name = "daqp"

    def __init__(self, **options):
        import daqp

        self._daqp = daqp
        self.options = options
        self._status: int | str = ""
        self.last_iterations = 0
        self._sense = None

    def solve(self, P, c, A, lower, upper) -> np.ndarray | None:
        if self._sense is None or self._sense.size != lower.size:
            self._sense = np.zeros(lower.size, dtype=np.int32)
        try:
            x, _, flag, info = self._daqp.solve(P, c, A, upper, lower, self._sense, **self.options)
        except (ValueError, RuntimeError, TypeError) as exc:
            self._status = f"error: {exc}"
            return None
        self._status = flag
        self.last_iterations = info.get("iterations", 0)
        if flag < 1 or not _finite(x):
            return None
        return x                                            # a fresh array of each call

    @property
    def last_status(self) -> str:
        """DAQP's exit flag of the last solve, or the error message."""
        s = self._status
        return s if isinstance(s, str) else f"exitflag {s}"


class QpsolversBackend:
    """Any qpsolvers solver, through :func:`qpsolvers.solve_problem` (set up afresh each call)."""

    def __init__(self, solver: str, **options):
        self.name = f"qpsolvers:{solver}"
        self.solver = solver
        if solver == "osqp":          # the tolerances of the persistent back end, for a fair comparison
            options = {"eps_abs": OsqpBackend.DEFAULTS["eps_abs"], "eps_rel": OsqpBackend.DEFAULTS["eps_rel"],
                       "polishing": False, **options}
        self.options = options
        self.last_status = ""
        self.last_iterations = 0

    def solve(self, P, c, A, lower, upper) -> np.ndarray | None:
        problem = to_problem(P, c, A, lower, upper)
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
