"""Levenberg-Marquardt damping: keeps the Hessian positive definite."""

from __future__ import annotations

import numpy as np

from handposture.values import frozen_array

from ...errors import ControllerConfigError
from .._values import check_positive
from ..state import ControlState
from .task import Objective, Task


class DampingTask(Task):
    """``w || q̇ ||²``: ``J = I``, ``b = 0``, so ``(H, c) = (2 w I, 0)``."""

    def __init__(self, weight: float = 1e-4):
        self.weight = check_positive(weight, "damping weight", ControllerConfigError)
        self._objective: Objective | None = None

    def compute_qp_objective(self, state: ControlState) -> Objective:
        nq = state.q.size
        if self._objective is None or self._objective.c.size != nq:
            self._objective = Objective(frozen_array(2.0 * self.weight * np.eye(nq)),
                                        frozen_array(np.zeros(nq)))
        return self._objective
