"""Boilerplate of the frozen value types: read-only arrays and checked fields.

Every value type of the package is a frozen dataclass whose array fields are read-only copies (so a
caller cannot change a model, a pose or a calibration behind its back) and whose ``__post_init__``
checks its fields. The two helpers here are those two steps, written once.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

import numpy as np


def frozen_array(value, dtype=float) -> np.ndarray:
    """A read-only copy of ``value`` as an array of ``dtype`` (``float`` unless told)."""
    array = np.array(value, dtype=dtype)
    array.setflags(write=False)
    return array


def freeze(array: np.ndarray) -> np.ndarray:
    """Make ``array`` itself read-only (no copy) and return it."""
    array.setflags(write=False)
    return array


def is_number_at_least_zero(value) -> bool:
    """A finite real number ``>= 0`` (an ``int`` or a ``float``; ``bool`` counts as ``int``)."""
    return isinstance(value, int | float) and bool(np.isfinite(value)) and value >= 0


def is_positive_number(value) -> bool:
    """A finite real number ``> 0``."""
    return isinstance(value, int | float) and bool(np.isfinite(value)) and value > 0


def is_count(value) -> bool:
    """An ``int`` (not a ``bool``) ``>= 0``."""
    return not isinstance(value, bool) and isinstance(value, int) and value >= 0


def check_fields(obj, names: Iterable[str], test: Callable[[object], bool], message: str,
                 error: type[Exception]) -> None:
    """Raise ``error`` for the first field of ``obj`` among ``names`` whose value fails ``test``.

    Parameters
    ----------
    obj:
        The value whose fields are checked (typically ``self`` in ``__post_init__``).
    names:
        Field names, checked in this order.
    test:
        ``test(value) -> bool``, true for a good value.
    message:
        Format string of the error message, with the fields ``{name}`` and ``{value}`` (for instance
        ``"option {name} must be positive, got {value!r}"``).
    error:
        The exception type raised with the formatted message.
    """
    for name in names:
        value = getattr(obj, name)
        if not test(value):
            raise error(message.format(name=name, value=value))
