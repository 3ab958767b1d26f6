"""Live frame sources: a camera index, a video file or an image folder, read by a capture thread
that keeps only the newest frame.

A :class:`FrameReader` gives frames one after the other (``read() -> (image or None, media time)``);
:func:`open_reader` makes one from a camera index (``cv2.VideoCapture(N)``), a video file or a folder
of PNG/JPEG images. :class:`LatestFrame` runs a reader in a daemon thread and publishes each frame
into a one-frame mailbox:

* a frame published while the previous one has not been taken replaces it; the replaced frame is
  *dropped* and counted (:attr:`LatestFrame.dropped`), never queued;
* with ``realtime`` (always for a camera, which paces itself) a file plays at its own frame rate:
  frame ``i`` is decoded ahead and published at ``t_0 + i / fps`` (perf_counter clock); without it
  a file is published as fast as the consumer takes the frames (no drops);
* each published frame carries its *capture time* (perf_counter, when it became available), from
  which the loop measures glass-to-command latency;
* a reader that fails (a camera unplugged: ``read()`` returns None) is retried; the consumer sees
  no new frame and decides, with :meth:`LatestFrame.seconds_since_frame`, when the source has
  stopped. A file's end is :attr:`LatestFrame.ended`.
"""

from __future__ import annotations

import os
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from ..errors import ServoError
from .priority import lower_priority

#: Image suffixes read from a folder, in name order.
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")

#: Frame rate of an image folder (and of a video or camera that does not say), frames per second.
DEFAULT_FPS = 30.0

#: A paced file's frame is decoded this long before it is due (not at once after the previous one,
#: so that its decoding does not compete with the tracker working on the previous frame), seconds.
READ_AHEAD_S = 0.012

#: Seconds between attempts to read again from a reader that failed.
RETRY_S = 0.01


class SourceError(ServoError):
    """A live source cannot be opened: a camera index that does not open, a missing or empty input."""


@dataclass(frozen=True)
class LiveFrame:
    """A frame as the capture thread published it.

    Attributes
    ----------
    index:
        Position in the source (0, 1, ...; frames dropped leave gaps).
    media_time_s:
        The frame's time in its file (``index / fps``), or since the first frame for a camera.
    capture_time_s:
        ``time.perf_counter()`` when the frame became available (the glass time of the latency).
    image:
        BGR uint8 image.
    """

    index: int
    media_time_s: float
    capture_time_s: float
    image: np.ndarray


class FrameReader:
    """Base of the readers: ``read()`` returns ``(image, media_time_s)``, ``(None, t)`` on a failed
    read (retried), and raises :class:`StopIteration` at the end of a file.

    Attributes
    ----------
    fps:
        Frame rate, frames per second.
    paced:
        True when ``read`` itself waits for the next frame (a camera): no pacing is added.
    name:
        What to call the source in messages.
    """

    fps: float = DEFAULT_FPS
    paced: bool = False
    name: str = "source"

    def read(self) -> tuple[np.ndarray | None, float]:
        raise NotImplementedError

    def close(self) -> None:
        """Release the device or file."""


class CameraReader(FrameReader):
    """Frames of ``cv2.VideoCapture(index)``; media time is the time since the first read."""

    paced = True

    def __init__(self, index: int):
        cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)
        self.name = f"camera {index}"
        self._cap = cv2.VideoCapture(int(index))
        if not self._cap.isOpened():
            self._cap.release()
            raise SourceError(f"camera {index} does not open; check that it is plugged in and not in use "
                              "by another program, or pass a video file or image folder instead")
        fps = self._cap.get(cv2.CAP_PROP_FPS)
        self.fps = float(fps) if fps and 0 < fps < 1000 else DEFAULT_FPS
        self._t0: float | None = None

    def read(self) -> tuple[np.ndarray | None, float]:
        ok, image = self._cap.read()
        now = time.perf_counter()
        self._t0 = now if self._t0 is None else self._t0
        return (image if ok else None), now - self._t0

    def close(self) -> None:
        self._cap.release()


class VideoReader(FrameReader):
    """Frames of a video file, at the container's frame rate (or ``fps``)."""

    def __init__(self, path: Path, fps: float | None = None):
        self.name = str(path)
        self._cap = cv2.VideoCapture(str(path))
        if not self._cap.isOpened():
            raise SourceError(f"{path}: OpenCV cannot open this as a video; pass a video file (e.g. MP4) "
                              "or a folder of PNG/JPEG images")
        rate = self._cap.get(cv2.CAP_PROP_FPS)
        self.fps = float(fps or (rate if rate and rate > 0 else DEFAULT_FPS))
        self._i = 0

    def read(self) -> tuple[np.ndarray | None, float]:
        ok, image = self._cap.read()
        if not ok or image is None:
            raise StopIteration
        t = self._i / self.fps
        self._i += 1
        return image, t

    def close(self) -> None:
        self._cap.release()


class FolderReader(FrameReader):
    """Images of a folder in name order; one that cannot be decoded is skipped."""

    def __init__(self, path: Path, fps: float | None = None):
        self.name = str(path)
        self.files = sorted(p for p in path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
        if not self.files:
            raise SourceError(f"{path}: folder holds no PNG or JPEG images")
        self.fps = float(fps or DEFAULT_FPS)
        self._i = 0

    def read(self) -> tuple[np.ndarray | None, float]:
        while self._i < len(self.files):
            image = cv2.imread(str(self.files[self._i]), cv2.IMREAD_COLOR)
            t = self._i / self.fps
            self._i += 1
            if image is not None:
                return image, t
        raise StopIteration


def open_reader(source: str | int | os.PathLike, fps: float | None = None) -> FrameReader:
    """A reader for a camera index (an ``int``), a video file or an image folder.

    A folder holding a ``frames/`` subfolder (a ``handservo render`` output) is read from it.

    Raises
    ------
    SourceError
        The camera does not open, the path does not exist, the folder has no image, OpenCV cannot
        open the video; or ``fps`` is not positive.
    """
    if fps is not None and not 0 < fps < float("inf"):
        raise SourceError(f"frame rate must be a positive number of frames per second, got {fps:g}")
    if isinstance(source, int):
        return CameraReader(source)
    path = Path(source)
    if not path.exists():
        raise SourceError(f"{path}: no such video file or image folder")
    if path.is_dir():
        return FolderReader(path / "frames" if (path / "frames").is_dir() else path, fps)
    return VideoReader(path, fps)


class LatestFrame:
    """The capture thread and its one-frame mailbox (see the module docstring).

    Parameters
    ----------
    reader:
        Where frames come from.
    realtime:
        Pace a file at its frame rate (a camera paces itself); else publish a frame only once the
        previous one was taken.
    max_frames:
        Stop after this many frames (None: all).
    """

    def __init__(self, reader: FrameReader, realtime: bool = True, max_frames: int | None = None):
        self.reader = reader
        self.realtime = bool(realtime) or reader.paced
        self.max_frames = max_frames
        self.published = 0
        self.dropped = 0
        self.read_failures = 0
        self.ended = False
        self.error: str | None = None
        self.start_time_s: float | None = None
        self.last_publish_s: float | None = None
        self._slot: LiveFrame | None = None
        self._cond = threading.Condition()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="capture", daemon=True)

    def start(self) -> LatestFrame:
        self.start_time_s = time.perf_counter()
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop the thread and release the reader."""
        self._stop.set()
        with self._cond:
            self._cond.notify_all()
        self._thread.join(timeout=2.0)
        self.reader.close()

    def _run(self) -> None:
        index = 0
        lower_priority()  # decoding yields to the control thread and the tracker
        try:
            while not self._stop.is_set() and (self.max_frames is None or index < self.max_frames):
                if self.realtime and not self.reader.paced:
                    self._wait_until(self.start_time_s + index / self.reader.fps - READ_AHEAD_S)
                try:
                    image, media_t = self.reader.read()
                except StopIteration:
                    break
                if image is None:
                    self.read_failures += 1
                    self._stop.wait(RETRY_S)
                    continue
                self._publish(index, media_t, image)
                index += 1
        except Exception as exc:  # noqa: BLE001 - a reader's failure ends the source; the loop reports it
            self.error = f"{type(exc).__name__}: {exc}"
        finally:
            with self._cond:
                self.ended = True
                self._cond.notify_all()

    def _wait_until(self, t_s: float) -> None:
        while not self._stop.is_set() and (wait := t_s - time.perf_counter()) > 0:
            self._stop.wait(wait)

    def _publish(self, index: int, media_t: float, image: np.ndarray) -> None:
        if self.realtime and not self.reader.paced:
            self._wait_until(self.start_time_s + media_t)
        with self._cond:
            if not self.realtime:
                while self._slot is not None and not self._stop.is_set():
                    self._cond.wait(0.1)
            if self._slot is not None:
                self.dropped += 1
            now = time.perf_counter()
            self._slot = LiveFrame(index, media_t, now, image)
            self.published += 1
            self.last_publish_s = now
            self._cond.notify_all()

    def take(self, timeout_s: float) -> LiveFrame | None:
        """The newest frame not yet taken, waiting up to ``timeout_s``; None if none came (or ended)."""
        with self._cond:
            if self._slot is None and not self.ended:
                self._cond.wait(timeout_s)
            frame, self._slot = self._slot, None
            if frame is not None:
                self._cond.notify_all()
            return frame

    def seconds_since_frame(self, now_s: float | None = None) -> float:
        """Seconds since the last frame was published (since the start before the first)."""
        now = time.perf_counter() if now_s is None else now_s
        last = self.last_publish_s if self.last_publish_s is not None else self.start_time_s
        return now - (last if last is not None else now)

    @property
    def exhausted(self) -> bool:
        """The source ended and its last frame was taken."""
        with self._cond:
            return self.ended and self._slot is None
