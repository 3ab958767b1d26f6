"""The interface every QP back end implements (:class:`QPBackend`)."""

from __future__ import annotations

import abc

from .problem import Problem
from .solution import Solution


class QPBackend(abc.ABC):
    """A solver of :class:`~servo.control.qp.problem.Problem`.

    :meth:`solve` never raises in the control loop: a failure, an infeasible problem or a solver error
    is a :class:`~servo.control.qp.solution.Solution` with ``found=False`` and the reason in ``status``.
    """

    #: Name the back end is chosen by (:func:`servo.control.qp.make_backend`).
    name: str = ""
    #: Keyword options passed to the solver.
    options: dict

    @abc.abstractmethod
    def solve(self, problem: Problem) -> Solution:
        """Solve ``problem``; ``x`` of the solution is a fresh array the caller may modify."""
