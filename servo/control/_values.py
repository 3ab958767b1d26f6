"""Small helpers for value types: read-only arrays and field checks (``__post_init__`` boilerplate)."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any

import numpy as np


def frozen(a) -> np.ndarray:
    """A read-only float copy of ``a`` (``np.array(a, dtype=float)`` with ``write=False``)."""
    out = np.array(a, dtype=float)
    out.setflags(write=False)
    return out


def freeze_fields(obj, names: Iterable[str]) -> None:
    """Replace each named field of the frozen dataclass ``obj`` that is not ``None`` by a read-only
    float copy (:func:`frozen`)."""
    for name in names:
        value = getattr(obj, name)
        if value is not None:
            object.__setattr__(obj, name, frozen(value))


def check_fields(obj, names: Iterable[str], ok: Callable[[Any], bool], error: type[Exception],
                 message: str) -> None:
    """Raise ``error(message.format(name=name, value=value))`` for the first field ``name`` of ``obj``
    (in the order of ``names``) whose ``value`` fails ``ok`` (the ``__post_init__`` check loop)."""
    for name in names:
        value = getattr(obj, name)
        if not ok(value):
            raise error(message.format(name=name, value=value))


def check_positive(value: float, name: str, error: type[Exception], allow_zero: bool = False) -> float:
    """``float(value)``, raising ``error`` unless it is finite and positive (or zero with ``allow_zero``)."""
    value = float(value)
    if not (value >= 0 if allow_zero else value > 0) or not np.isfinite(value):
        raise error(f"{name} must be {'non-negative' if allow_zero else 'positive'}, got {value}")
    return value
