"""The limit interface: a limit gives linear bounds on the joint velocities (:class:`Bounds`).

A limit states two-sided bounds ``l <= A q̇ <= u`` (``A`` is ``None`` for the identity: a *box*
limit on ``q̇`` itself), equivalently the one-sided form ``G q̇ <= h`` with ``G = [A; -A]`` and
``h = [u; -l]`` that :meth:`servo.control.qp.problem.Problem.to_qpsolvers` writes. The controller
intersects the box limits into ``lb <= q̇ <= ub`` and stacks the rows of the others.
"""

from __future__ import annotations

import abc
from typing import NamedTuple

import numpy as np

from ...errors import ControllerConfigError
from ..state import ControlState


class Bounds(NamedTuple):
    """``lower <= A q̇ <= upper`` (``A`` ``None``: the identity).

    The arrays may be buffers of the limit (or the ``out`` arrays given to it) that its next call
    overwrites: copy them to keep them.
    """

    A: np.ndarray | None
    lower: np.ndarray
    upper: np.ndarray


class Limit(abc.ABC):
    """A constraint of the controller's QP (see the module docstring)."""

    #: True when ``A`` is the identity (bounds on ``q̇`` itself).
    is_box: bool = False
    #: True when the controller may drop this limit to recover from a failed solve.
    soft: bool = False

    def rows(self, nq: int) -> int:
        """Number of two-sided rows of ``A``."""
        return nq

    @abc.abstractmethod
    def compute_bounds(self, state: ControlState,
                       out: tuple[np.ndarray, np.ndarray] | None = None) -> Bounds:
        """The limit's :class:`Bounds` at the state of the step; with ``out = (lower, upper)`` the
        bounds are written into those arrays (and returned)."""


def check_fraction(gain: float, name: str) -> float:
    """``float(gain)``, which must be in (0, 1] (the fraction of a remaining distance allowed per step)."""
    gain = float(gain)
    if not 0.0 < gain <= 1.0:
        raise ControllerConfigError(f"{name} gain must be in (0, 1], got {gain}")
    return gain
