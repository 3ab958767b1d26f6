"""The task interface: a task gives a quadratic objective in the joint velocities (:class:`Objective`).

A task with error ``e(q)``, Jacobian ``J`` and weight ``w`` asks for ``J q̇ = b`` (a desired rate) and
contributes ``w || J q̇ - b ||²`` to the cost, that is ``½ q̇ᵀ H q̇ + cᵀ q̇`` with

.. math::

    H = 2 w J^T J, \\qquad c = -2 w J^T b

(the constant ``w bᵀ b`` is dropped). The controller adds the objectives of all its tasks.
"""

from __future__ import annotations

import abc
from typing import NamedTuple

import numpy as np

from ..state import ControlState


class Objective(NamedTuple):
    """The quadratic cost ``½ q̇ᵀ H q̇ + cᵀ q̇`` of a task.

    Attributes
    ----------
    H:
        Hessian (nq, nq), symmetric positive semi-definite.
    c:
        Linear term (nq,).

    The arrays may be buffers of the task that its next call overwrites: copy them to keep them.
    """

    H: np.ndarray
    c: np.ndarray


class Task(abc.ABC):
    """A term of the controller's cost (see the module docstring)."""

    #: Objective weight ``w``.
    weight: float

    @abc.abstractmethod
    def compute_qp_objective(self, state: ControlState) -> Objective:
        """The task's ``(H, c)`` at the state of the step."""
