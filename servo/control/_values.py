"""Value-type helpers of the controller on top of :mod:`handposture.values` (whose ``frozen_array``
and ``check_fields`` the whole project uses): whole-dataclass freezing and a checked positive float."""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from handposture.values import frozen_array


def freeze_fields(obj, names: Iterable[str]) -> None:
    """Replace each named field of the frozen dataclass ``obj`` that is not ``None`` by a read-only
    float copy (:func:`handposture.values.frozen_array`)."""
    for name in names:
        value = getattr(obj, name)
        if value is not None:
            object.__setattr__(obj, name, frozen_array(value))


def check_positive(value: float, name: str, error: type[Exception], allow_zero: bool = False) -> float:
    """``float(value)``, raising ``error`` unless it is finite and positive (or zero with ``allow_zero``)."""
    value = float(value)
    if not (value >= 0 if allow_zero else value > 0) or not np.isfinite(value):
        raise error(f"{name} must be {'non-negative' if allow_zero else 'positive'}, got {value}")
    return value
