"""Exceptions of the :mod:`servo` package; every one derives from :class:`ServoError`."""

from __future__ import annotations

from handposture.errors import keyed_message


class ServoError(Exception):
    """Root of every error raised by :mod:`servo`."""


class UsageError(ServoError):
    """A command-line argument or option is invalid (the message says which and how to fix it)."""


class FeatureVisibilityError(ServoError):
    """A gripper feature point is behind the robot camera or outside its image; the camera must see it."""


class DesiredFeatureError(ServoError):
    """A desired feature trajectory is malformed, or puts a feature outside the image or behind the camera."""


class UnknownSolverError(ServoError):
    """A QP solver name that qpsolvers does not know or that is not installed."""


class ControllerConfigError(ServoError):
    """A controller, task or limit parameter is invalid (gain, weight, time step, margin)."""


class SetupFileError(ServoError):
    """A master-slave setup file is missing, does not parse, or has a bad key."""

    def __init__(self, message: str, key: str | None = None, path: str | None = None):
        self.key = key
        self.path = path
        super().__init__(keyed_message(message, key, path))


class DesiredTrajectoryError(ServoError):
    """A desired gripper trajectory cannot be made (no ok frame, hand out of reach or view, ...)."""


class TrialConfigError(ServoError):
    """A grasp-trial configuration is invalid (vision mode, controller, feature sets, ranges, counts)."""


class TrialStoreError(ServoError):
    """A trial results file cannot be used (a folder, a missing folder, unreadable)."""


class ExecutorError(ServoError):
    """Trials cannot run where asked: a bad worker count, a scheduler address that is wrong, does not
    answer as a Dask scheduler or has no worker, or Dask not installed."""


class OutputPathError(ServoError):
    """An output file path is a folder, or its folder does not exist."""


class GloveSequenceError(ServoError):
    """A glove sequence cannot be rendered or tracked as asked (unknown kind, bad frame count, seed or
    rate, missing input)."""


class BenchError(ServoError):
    """A bench run asked for something that does not exist (an unknown section)."""
