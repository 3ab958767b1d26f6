"""Exceptions of the :mod:`servo` package; every one derives from :class:`ServoError`."""

from __future__ import annotations


class ServoError(Exception):
    """Root of every error raised by :mod:`servo`."""


class UsageError(ServoError):
    """A command-line argument or option is invalid (the message says which and how to fix it)."""
