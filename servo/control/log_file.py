"""What the viewer plays of a servo run, and the file it is kept in.

:class:`ServoPlayback` holds the parts of a :class:`servo.control.simulation.SimulationLog` the viewer draws:
time, joints, gripper pose and aperture, features ``s`` and ``s*``, the desired gripper pose, and which
robot and feature point set the run used. The file is a NumPy ``.npz`` archive (no pickles) with
those arrays under the same names plus ``robot`` and ``point_set`` as 0-d strings::

    time_s (K,)  q (K, nq)  transform_tcp_to_world (K, 4, 4)  aperture_m (K,)
    s_px (K, 2n)  s_star_px (K, 2n)  desired_transform_tcp_to_world (K, 4, 4) [optional]
    robot ()  point_set ()  format ()  = "handservo-servo-log/1"
"""

from __future__ import annotations

import os
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from handposture.atomic import atomic_path
from handposture.values import frozen_array

from ..errors import ServoError

FORMAT = "handservo-servo-log/1"


class LogFileError(ServoError):
    """A servo log file is missing, is not a servo log, or has an array of the wrong shape."""


@dataclass(frozen=True)
class ServoPlayback:
    """A servo run to play back (K steps).

    Attributes
    ----------
    time_s:
        (K,) increasing step times, seconds.
    q:
        (K, nq) arm joints.
    transform_tcp_to_world:
        (K, 4, 4) gripper (TCP) pose.
    aperture_m:
        (K,) gripper aperture.
    s_px, s_star_px:
        (K, 2n) features and desired features, ``(u_0, v_0, u_1, v_1, ...)``.
    desired_transform_tcp_to_world:
        (K, 4, 4) the desired gripper pose, or None.
    robot:
        Robot name (:func:`robots.arm.load_arm`).
    point_set:
        Feature point set name (``"2"``, ``"3"``, ...).
    """

    time_s: np.ndarray
    q: np.ndarray
    transform_tcp_to_world: np.ndarray
    aperture_m: np.ndarray
    s_px: np.ndarray
    s_star_px: np.ndarray
    desired_transform_tcp_to_world: np.ndarray | None
    robot: str
    point_set: str

    def __post_init__(self):
        K = np.asarray(self.time_s).shape[0] if np.ndim(self.time_s) == 1 else -1
        if K < 1:
            raise LogFileError("servo log: time_s must be a non-empty 1-D array")
        q = np.asarray(self.q, dtype=float)
        n2 = np.asarray(self.s_px).shape[-1] if np.ndim(self.s_px) == 2 else -1
        shapes = {"time_s": (K,), "q": (K, q.shape[-1] if q.ndim == 2 else -1),
                  "transform_tcp_to_world": (K, 4, 4), "aperture_m": (K,), "s_px": (K, n2),
                  "s_star_px": (K, n2)}
        if self.desired_transform_tcp_to_world is not None:
            shapes["desired_transform_tcp_to_world"] = (K, 4, 4)
        for name, shape in shapes.items():
            a = frozen_array(getattr(self, name))
            if a.shape != shape or -1 in shape:
                raise LogFileError(f"servo log: '{name}' has shape {a.shape}, expected {shape} "
                                   f"(K = {K} steps)")
            object.__setattr__(self, name, a)
        if K > 1 and np.any(np.diff(self.time_s) <= 0):
            raise LogFileError("servo log: time_s does not increase")
        object.__setattr__(self, "robot", str(self.robot))
        object.__setattr__(self, "point_set", str(self.point_set))

    @classmethod
    def from_log(cls, log, robot: str, point_set: str) -> ServoPlayback:
        """From a :class:`servo.control.simulation.SimulationLog` of ``robot`` with feature set
        ``point_set``."""
        return cls(log.time_s, log.q, log.transform_tcp_to_world, log.aperture_m, log.s_px, log.s_star_px,
                   log.desired_transform_tcp_to_world, robot, point_set)

    @property
    def steps(self) -> int:
        return int(self.time_s.shape[0])


def save_playback(playback: ServoPlayback, path: str | os.PathLike) -> Path:
    """Write a servo log file (the module docstring), atomically; returns the path."""
    path = Path(path)
    arrays = {name: getattr(playback, name) for name in
              ("time_s", "q", "transform_tcp_to_world", "aperture_m", "s_px", "s_star_px")}
    if playback.desired_transform_tcp_to_world is not None:
        arrays["desired_transform_tcp_to_world"] = playback.desired_transform_tcp_to_world
    with atomic_path(path) as tmp, open(tmp, "wb") as handle:
        np.savez_compressed(handle, robot=np.array(playback.robot), point_set=np.array(playback.point_set),
                            format=np.array(FORMAT), **arrays)
    return path


def load_playback(path: str | os.PathLike) -> ServoPlayback:
    """Read a servo log file.

    Raises
    ------
    LogFileError
        The file is missing, is not an ``.npz`` servo log, or an array is missing or misshapen.
    """
    path = Path(path)
    if not path.is_file():
        raise LogFileError(f"{path}: servo log not found; pass a servo log (.npz) "
                           "or a posture track (.jsonl)")
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise LogFileError(f"{path}: not a servo log .npz archive ({exc}); write one with "
                           "servo.viewer.save_playback") from None
    fmt = str(arrays.get("format", ""))
    if fmt != FORMAT:
        raise LogFileError(f"{path}: not a handservo servo log (format {fmt!r}, expected {FORMAT!r})")
    required = ("time_s", "q", "transform_tcp_to_world", "aperture_m", "s_px", "s_star_px", "robot",
                "point_set")
    missing = [k for k in required if k not in arrays]
    if missing:
        raise LogFileError(f"{path}: servo log lacks {missing}")
    try:
        return ServoPlayback(arrays["time_s"], arrays["q"], arrays["transform_tcp_to_world"],
                             arrays["aperture_m"], arrays["s_px"], arrays["s_star_px"],
                             arrays.get("desired_transform_tcp_to_world"), str(arrays["robot"]),
                             str(arrays["point_set"]))
    except LogFileError as exc:
        raise LogFileError(f"{path}: {exc}") from None
