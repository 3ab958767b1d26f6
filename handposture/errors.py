"""Exceptions of the :mod:`handposture` package.

Every error raised on bad user input derives from :class:`HandPostureError`, so a caller (the command
line, a trial runner) can catch one class and report the message, which always says what is wrong and
how to fix it.
"""

from __future__ import annotations


class HandPostureError(Exception):
    """Root of every error raised by :mod:`handposture`."""


class ModelFileError(HandPostureError):
    """A hand model file is missing, does not parse, or has a bad key.

    Parameters
    ----------
    message:
        What is wrong.
    key:
        Dotted name of the offending key (for instance ``fingers.index.lengths``), if any.
    path:
        The file the model came from, if any.
    """

    def __init__(self, message: str, key: str | None = None, path: str | None = None):
        self.key = key
        self.path = path
        where = f"{path}: " if path else ""
        what = f"key '{key}': " if key else ""
        super().__init__(f"{where}{what}{message}")


class CalibrationError(HandPostureError):
    """A camera calibration file is missing, does not parse, or has a bad key or shape."""

    def __init__(self, message: str, key: str | None = None, path: str | None = None):
        self.key = key
        self.path = path
        where = f"{path}: " if path else ""
        what = f"key '{key}': " if key else ""
        super().__init__(f"{where}{what}{message}")


class KinematicsError(HandPostureError):
    """Inputs to forward or inverse kinematics have the wrong shape or an unknown finger name."""


class TrackFileError(HandPostureError):
    """A posture track (JSON Lines) is missing or has a malformed line."""


class VideoInputError(HandPostureError):
    """A glove video or image folder cannot be read, or does not match its calibration."""


class TrackingError(HandPostureError):
    """Tracking cannot go on (for instance the hand model's colours cannot be segmented)."""
