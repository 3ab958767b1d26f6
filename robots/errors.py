"""Exceptions of the :mod:`robots` package; every one derives from :class:`RobotsError`."""

from __future__ import annotations


class RobotsError(Exception):
    """Root of every error raised by :mod:`robots`."""
