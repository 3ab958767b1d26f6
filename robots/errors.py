"""Exceptions of the :mod:`robots` package; every one derives from :class:`RobotsError`."""

from __future__ import annotations


class RobotsError(Exception):
    """Root of every error raised by :mod:`robots`."""


class RobotNotFoundError(RobotsError):
    """An unknown robot name, or the example-robot-data package (and its URDFs) is not installed."""


class RobotDataError(RobotsError):
    """A robot or scene data file (TOML) is missing a key or has a value of the wrong shape."""


class RobotCameraError(RobotsError):
    """The robot camera cannot be used: no pose in the world, or it does not see the gripper."""
