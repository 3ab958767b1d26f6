"""Exceptions of the :mod:`handposture` package.

Every error raised on bad user input derives from :class:`HandPostureError`, so a caller (the command
line, a trial runner) can catch one class and report the message, which always says what is wrong and
how to fix it.
"""

from __future__ import annotations


class HandPostureError(Exception):
    """Root of every error raised by :mod:`handposture`."""


def keyed_message(message: str, key: str | None = None, path: str | None = None) -> str:
    """``"PATH: key 'KEY': MESSAGE"``, leaving out the parts that are None (for file errors)."""
    where = f"{path}: " if path else ""
    what = f"key '{key}': " if key else ""
    return f"{where}{what}{message}"


class KeyedFileError(HandPostureError):
    """A file the user gave is missing, does not parse, or has a bad key.

    Parameters
    ----------
    message:
        What is wrong.
    key:
        Dotted name of the offending key (for instance ``fingers.index.lengths``), if any.
    path:
        The file, if any.
    """

    def __init__(self, message: str, key: str | None = None, path: str | None = None):
        self.key = key
        self.path = path
        super().__init__(keyed_message(message, key, path))


class ModelFileError(KeyedFileError):
    """A hand model file is missing, does not parse, or has a bad key."""


class CalibrationError(KeyedFileError):
    """A camera calibration file is missing, does not parse, or has a bad key or shape."""


class KinematicsError(HandPostureError):
    """Inputs to forward or inverse kinematics have the wrong shape or an unknown finger name."""


class TrackFileError(HandPostureError):
    """A posture track (JSON Lines) is missing or has a malformed line."""


class VideoInputError(HandPostureError):
    """A glove video or image folder cannot be read, or does not match its calibration."""


class TrackingError(HandPostureError):
    """Tracking cannot go on (for instance the hand model's colours cannot be segmented)."""
