"""Posture tracks: JSON Lines, one object per frame (io-formats.md), streamed in and out.

A :class:`TrackFrame` is one line. :func:`read_track` yields frames one by one and names the line of
any malformed record; :class:`TrackWriter` streams frames into a temporary file renamed onto the
target only when the writer is closed without error, so no half-written track is ever left behind.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .atomic import atomic_path
from .errors import TrackFileError
from .model import FINGER_NAMES, HandModel
from .posture import HandPosture, WristPose

#: Cue names: ``palm`` (three markers) and the five fingertips.
CUE_NAMES: tuple[str, ...] = ("palm",) + FINGER_NAMES


@dataclass(frozen=True)
class TrackFrame:
    """One frame of a posture track.

    Attributes
    ----------
    frame, time_s:
        Frame index and time stamp (seconds).
    ok:
        Whether a posture was recovered; if not, ``reason`` says why and ``posture`` may be None.
    posture:
        The wrist pose and angles.
    points_camera_m:
        Finger points O, J1, J2, M in the camera frame, shape (5, 4, 3), or None.
    markers_camera_m:
        Palm markers in the camera frame, shape (3, 3), or None.
    palm_cues_px:
        Shape (3, 2), NaN rows where a marker was not seen.
    tip_cues_px:
        Shape (5, 2), NaN rows where a tip was not seen (thumb to little).
    occluded:
        Fingers whose tip was not seen and whose posture was inferred.
    warnings:
        Free text.
    visible:
        Optional ground-truth visibility fraction per cue name (``palm0..palm2``, fingers).
    tip_sigma_m:
        Optional (5, 2): per fingertip, the standard deviation of its position along its line of
        sight and across it, metres (JSON ``tip_sigma_m``: ``{finger: [along, across]}``).
    tip_mean_camera_m:
        Optional (5, 3): per seen fingertip, the mean of its position over the finger postures that
        reach its line of sight (the mean of the distribution ``tip_sigma_m`` is the spread of, where
        the posture's tip is one member chosen by a rule), in the camera frame, metres; NaN rows where
        not computed (JSON ``tip_mean_m``: ``{finger: [x, y, z]}``, computed fingers only).
    """

    frame: int
    time_s: float
    ok: bool
    posture: HandPosture | None = None
    points_camera_m: np.ndarray | None = None
    markers_camera_m: np.ndarray | None = None
    palm_cues_px: np.ndarray = field(default_factory=lambda: np.full((3, 2), np.nan))
    tip_cues_px: np.ndarray = field(default_factory=lambda: np.full((5, 2), np.nan))
    occluded: tuple[str, ...] = ()
    warnings: tuple[str, ...] = ()
    reason: str | None = None
    visible: dict[str, float] | None = None
    tip_sigma_m: np.ndarray | None = None
    tip_mean_camera_m: np.ndarray | None = None

    def __post_init__(self):
        for name, shape in (("palm_cues_px", (3, 2)), ("tip_cues_px", (5, 2))):
            value = np.array(getattr(self, name), dtype=float)
            if value.shape != shape:
                raise TrackFileError(f"{name} must have shape {shape}, got {value.shape}")
            object.__setattr__(self, name, value)
        for name, shape in (("points_camera_m", (5, 4, 3)), ("markers_camera_m", (3, 3)),
                            ("tip_sigma_m", (5, 2)), ("tip_mean_camera_m", (5, 3))):
            value = getattr(self, name)
            if value is not None:
                value = np.array(value, dtype=float)
                if value.shape != shape:
                    raise TrackFileError(f"{name} must have shape {shape}, got {value.shape}")
                object.__setattr__(self, name, value)
        if self.ok and self.posture is None:
            raise TrackFileError("an ok frame needs a posture")

    @property
    def tips_camera_m(self) -> np.ndarray | None:
        """Fingertips M (5, 3) in the camera frame, or None."""
        return None if self.points_camera_m is None else self.points_camera_m[:, 3]

    # ------------------------------------------------------------------ JSON
    def to_json(self, model: HandModel | None = None) -> dict:
        """The JSON object of io-formats.md. ``model`` is needed to write ``angles_deg`` with q3."""
        out: dict = {"frame": int(self.frame), "time": float(self.time_s), "ok": bool(self.ok)}
        if self.reason is not None:
            out["reason"] = self.reason
        if self.posture is not None:
            out["wrist"] = {"R": self.posture.wrist.rotation.tolist(),
                            "t": self.posture.wrist.translation_m.tolist()}
            if model is not None:
                out["angles_deg"] = self.posture.angles_deg_dict(model)
            else:
                q = np.degrees(self.posture.angles_rad)
                out["angles_deg"] = {n: q[i].tolist() for i, n in enumerate(FINGER_NAMES)}
        if self.points_camera_m is not None:
            out["points"] = {n: self.points_camera_m[i].tolist() for i, n in enumerate(FINGER_NAMES)}
        if self.markers_camera_m is not None:
            out["palm_markers"] = self.markers_camera_m.tolist()
        cues: dict = {"palm": [_uv_or_none(uv) for uv in self.palm_cues_px]}
        for i, name in enumerate(FINGER_NAMES):
            cues[name] = _uv_or_none(self.tip_cues_px[i])
        out["cues"] = cues
        out["occluded"] = list(self.occluded)
        out["warnings"] = list(self.warnings)
        if self.visible is not None:
            out["visible"] = {k: float(v) for k, v in self.visible.items()}
        if self.tip_sigma_m is not None:
            out["tip_sigma_m"] = {n: self.tip_sigma_m[i].tolist() for i, n in enumerate(FINGER_NAMES)}
        if self.tip_mean_camera_m is not None:
            out["tip_mean_m"] = {n: self.tip_mean_camera_m[i].tolist() for i, n in enumerate(FINGER_NAMES)
                                 if np.all(np.isfinite(self.tip_mean_camera_m[i]))}
        return out

    @staticmethod
    def from_json(obj: dict, where: str = "") -> TrackFrame:
        """Parse one JSON object; raises :class:`TrackFileError` naming ``where`` and the field."""
        def bad(msg: str) -> TrackFileError:
            return TrackFileError(f"{where}{msg}")

        if not isinstance(obj, dict):
            raise bad("expected a JSON object")
        frame, time_s, ok = _frame_time_ok(obj, bad)
        posture = _posture_from(obj, bad)
        if ok and posture is None:
            raise bad("an ok frame has no 'wrist'/'angles_deg'")
        try:
            points = obj.get("points")
            points = None if points is None else np.array(
                [_finite(points[n], f"points.{n}", bad) for n in FINGER_NAMES], float)
            markers = obj.get("palm_markers")
            markers = None if markers is None else _finite(markers, "palm_markers", bad)
            cues = obj.get("cues") or {}
            palm = cues.get("palm") or [None, None, None]
            palm_px = np.array([_uv_from(uv) for uv in palm], float)
            tips_px = np.array([_uv_from(cues.get(n)) for n in FINGER_NAMES], float)
            sigma = obj.get("tip_sigma_m")
            sigma = None if sigma is None else np.array(
                [_finite(sigma[n], f"tip_sigma_m.{n}", bad) for n in FINGER_NAMES], float)
            mean = obj.get("tip_mean_m")
            if mean is not None and not isinstance(mean, dict):
                raise bad(f"'tip_mean_m' must be an object {{finger: [x, y, z]}}, got {type(mean).__name__}")
            mean = None if mean is None else np.array(
                [_finite(mean[n], f"tip_mean_m.{n}", bad) if n in mean else [math.nan] * 3
                 for n in FINGER_NAMES], float)
            return TrackFrame(
                frame=frame, time_s=time_s, ok=ok, posture=posture, points_camera_m=points,
                markers_camera_m=markers, palm_cues_px=palm_px, tip_cues_px=tips_px,
                occluded=tuple(obj.get("occluded") or ()), warnings=tuple(obj.get("warnings") or ()),
                reason=obj.get("reason"), visible=obj.get("visible"), tip_sigma_m=sigma,
                tip_mean_camera_m=mean,
            )
        except TrackFileError as exc:
            if str(exc).startswith(where):  # already names the line
                raise
            raise bad(str(exc)) from None
        except Exception as exc:  # noqa: BLE001
            raise bad(f"bad 'points', 'palm_markers', 'cues', 'tip_sigma_m' or 'tip_mean_m' "
                      f"({type(exc).__name__}: {exc})") from None


def _frame_time_ok(obj: dict, bad) -> tuple[int, float, bool]:
    """The ``frame`` (integer), ``time`` (finite seconds, NaN when absent) and ``ok`` fields."""
    frame = obj.get("frame")
    if isinstance(frame, bool) or not isinstance(frame, int):
        raise bad(f"missing or bad 'frame' field: expected an integer, got {frame!r}")
    time_s = obj.get("time", math.nan)
    if time_s is None:
        time_s = math.nan
    if isinstance(time_s, bool) or not isinstance(time_s, int | float) or math.isinf(time_s):
        raise bad(f"bad 'time' field: expected a finite number of seconds, got {time_s!r}")
    ok = obj.get("ok")
    if not isinstance(ok, bool):
        raise bad(f"missing or bad 'ok' field: expected true or false, got {ok!r}")
    return frame, float(time_s), ok


def _posture_from(obj: dict, bad) -> HandPosture | None:
    """The posture of the ``wrist`` and ``angles_deg`` fields (degrees, q0..q2 of each finger), or
    None without a ``wrist``."""
    try:
        if "wrist" in obj and obj["wrist"] is not None:
            wrist = WristPose(_finite(obj["wrist"]["R"], "wrist.R", bad),
                              _finite(obj["wrist"]["t"], "wrist.t", bad))
            ang = obj.get("angles_deg")
            if ang is None:
                raise bad("'wrist' given without 'angles_deg'")
            q = np.radians([_finite(ang[n], f"angles_deg.{n}", bad)[:3] for n in FINGER_NAMES])
            return HandPosture(wrist, q)
    except TrackFileError:
        raise
    except Exception as exc:  # noqa: BLE001 - any shape or key problem becomes a clear message
        raise bad(f"bad 'wrist' or 'angles_deg' ({type(exc).__name__}: {exc})") from None
    return None


def _finite(value, name: str, bad) -> np.ndarray:
    """``value`` as a float array; raises ``bad(...)`` naming the field if a number is NaN or infinite."""
    array = np.array(value, float)
    if not np.all(np.isfinite(array)):
        raise bad(f"'{name}' holds a non-finite number (NaN or Infinity); a track's poses and points must "
                  "be finite (write the frame as \"ok\": false if it has no posture)")
    return array


def _uv_or_none(uv: np.ndarray):
    return None if not np.all(np.isfinite(uv)) else [float(uv[0]), float(uv[1])]


def _uv_from(value):
    if value is None:
        return [math.nan, math.nan]
    if len(value) != 2:
        raise TrackFileError(f"a cue must be [u, v] or null, got {value!r}")
    return [float(value[0]), float(value[1])]


def read_track(path: str | os.PathLike) -> Iterator[TrackFrame]:
    """Yield the frames of a posture track one by one (streaming).

    Raises
    ------
    TrackFileError
        If the file is missing, or a line is not JSON or not a frame (the line number is named).
    """
    path = Path(path)
    if not path.is_file():
        raise TrackFileError(f"{path}: track file not found; pass a posture track (.jsonl)")
    with open(path, "rb") as handle:
        for number, raw in enumerate(handle, start=1):
            try:
                line = raw.decode("utf-8")
            except UnicodeDecodeError:
                raise TrackFileError(f"{path}:{number}: not UTF-8 text; a posture track is JSON Lines in "
                                     "UTF-8 (handservo track writes one)") from None
            if not line.strip():
                continue
            try:
                obj = json.loads(line)
            except json.JSONDecodeError as exc:
                raise TrackFileError(f"{path}:{number}: not valid JSON ({exc.msg})") from None
            except RecursionError:
                raise TrackFileError(f"{path}:{number}: not valid JSON (nested too deeply)") from None
            yield TrackFrame.from_json(obj, where=f"{path}:{number}: ")


def load_track(path: str | os.PathLike) -> list[TrackFrame]:
    """Read a whole posture track into a list."""
    return list(read_track(path))


class TrackWriter:
    """Stream frames to a JSON Lines track, atomically.

    Use as a context manager; the file appears at ``path`` only when the block exits without error::

        with TrackWriter("track.jsonl", model) as writer:
            for frame in frames:
                writer.write(frame)
    """

    def __init__(self, path: str | os.PathLike, model: HandModel | None = None):
        self.path = Path(path)
        self.model = model
        self._ctx = None
        self._handle = None
        self.count = 0

    def __enter__(self) -> TrackWriter:
        self._ctx = atomic_path(self.path)
        tmp = self._ctx.__enter__()
        self._handle = open(tmp, "w", encoding="utf-8")
        return self

    def write(self, frame: TrackFrame) -> None:
        self._handle.write(json.dumps(frame.to_json(self.model)) + "\n")
        self.count += 1

    def __exit__(self, exc_type, exc, tb):
        self._handle.close()
        return self._ctx.__exit__(exc_type, exc, tb)
