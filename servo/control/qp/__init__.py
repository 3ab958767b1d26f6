"""The QP of the controller: the problem (:mod:`.problem`), the back-end interface (:mod:`.backend`)
and its solution (:mod:`.solution`), and one back end a module, chosen by name with
:func:`make_backend`:

- ``"osqp"`` (default): persistent, warm-started OSQP (:mod:`.osqp_backend`);
- ``"daqp"``: the dual active-set solver DAQP on the dense problem (:mod:`.daqp_backend`);
- any other name of :data:`qpsolvers.available_solvers`, or ``"qpsolvers:<name>"`` to force this path
  for ``osqp``/``daqp`` too: through :func:`qpsolvers.solve_problem` (:mod:`.qpsolvers_backend`).
"""

from __future__ import annotations

import qpsolvers

from ...errors import UnknownSolverError
from .backend import QPBackend
from .daqp_backend import DaqpBackend
from .osqp_backend import OsqpBackend
from .problem import INF, Problem, to_qpsolvers
from .qpsolvers_backend import QpsolversBackend
from .solution import Solution

__all__ = ["INF", "DaqpBackend", "OsqpBackend", "Problem", "QPBackend", "QpsolversBackend", "Solution",
           "available_backends", "make_backend", "to_qpsolvers"]


def available_backends() -> tuple[str, ...]:
    """Solver names :func:`make_backend` accepts on this machine."""
    names = list(qpsolvers.available_solvers)
    return tuple(names + [f"qpsolvers:{n}" for n in names])


def make_backend(name: str = "osqp", **options) -> QPBackend:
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
