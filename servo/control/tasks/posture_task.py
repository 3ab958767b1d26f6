"""Pull the joints to a reference posture (settles the redundant joints)."""

from __future__ import annotations

import numpy as np

from handposture.values import frozen_array

from ...errors import ControllerConfigError
from .._values import check_positive
from ..state import ControlState
from .task import Objective, Task


class PostureTask(Task):
    """``w || q̇ - k (q_ref - q) ||²``: ``J = I``, ``b = k (q_ref - q)``, a low-weight pull that settles
    the redundant joints (the Panda's seventh; the rotation left free by two points).

    Parameters
    ----------
    q_ref:
        Reference configuration (nq,), rad.
    gain:
        Rate ``k``, 1/s.
    weight:
        Objective weight, low next to the feature task.
    """

    def __init__(self, q_ref: np.ndarray, gain: float = 1.0, weight: float = 1e-3):
        self.q_ref = np.array(q_ref, dtype=float)
        if self.q_ref.ndim != 1 or not np.all(np.isfinite(self.q_ref)):
            raise ControllerConfigError("posture task q_ref must be a finite 1-D configuration")
        self.gain = check_positive(gain, "posture task gain", ControllerConfigError, allow_zero=True)
        self.weight = check_positive(weight, "posture task weight", ControllerConfigError)
        self._H = frozen_array(2.0 * self.weight * np.eye(self.q_ref.size))
        self._c = np.zeros(self.q_ref.size)

    def compute_error(self, state: ControlState) -> np.ndarray:
        """``q - q_ref`` (nq,)."""
        return state.q - self.q_ref

    def compute_jacobian(self, state: ControlState) -> np.ndarray:
        return np.eye(state.q.size)

    def compute_qp_objective(self, state: ControlState) -> Objective:
        """``(H, c) = (2 w I, -2 w k (q_ref - q))``; ``c`` in a buffer of the task."""
        c = np.subtract(state.q, self.q_ref, out=self._c)
        c *= 2.0 * self.weight * self.gain
        return Objective(self._H, c)
