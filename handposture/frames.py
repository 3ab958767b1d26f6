"""Reading glove image sequences: a video file or a folder of PNG/JPEG images, streamed.

:func:`open_frames` returns a :class:`FrameSource` that yields :class:`InputFrame` one at a time
(memory does not grow with the sequence's length). A frame that cannot be decoded is yielded with
``image`` None and a ``reason`` so that the track goes on, also through a corrupt stretch of a video
(up to :data:`MAX_DECODE_FAILURES` frames in a row; FFmpeg's own log lines are silenced, see
``handposture/__init__.py``); an unreadable video, an empty folder or a
frame size that does not match the calibration raise :class:`VideoInputError` naming the problem.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from .errors import VideoInputError

#: Image suffixes read from a folder, in name order.
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")

#: Frame rate of a folder of images (io-formats.md).
DEFAULT_FPS = 30.0

#: Undecodable video frames in a row after which reading stops (10 s at 30 frames/s); a shorter
#: corrupt stretch is reported frame by frame and reading goes on after it.
MAX_DECODE_FAILURES = 300


@dataclass(frozen=True)
class InputFrame:
    """One input frame: index, time, BGR image (or None with a reason)."""

    index: int
    time_s: float
    image: np.ndarray | None
    reason: str | None = None


class FrameSource:
    """Frames of a video file or image folder; iterate to stream them.

    Parameters
    ----------
    path:
        Video file or folder of images.
    fps:
        Frame rate for a folder (default 30) or to override a video's.
    expected_size:
        ``(width, height)`` frames must have (the calibration's); a mismatch raises.
    """

    def __init__(self, path: str | os.PathLike, fps: float | None = None,
                 expected_size: tuple[int, int] | None = None):
        self.path = Path(path)
        self.expected_size = expected_size
        #: Frames yielded without an image because they could not be decoded (counted while iterating).
        self.undecodable = 0
        #: Why a video's reading stopped before its end (None if it did not), set while iterating.
        self.stopped_early: str | None = None
        if not self.path.exists():
            raise VideoInputError(f"{self.path}: no such video file or image folder")
        if self.path.is_dir():
            self.files = sorted(p for p in self.path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
            if not self.files:
                raise VideoInputError(f"{self.path}: folder holds no PNG or JPEG images")
            self.fps = DEFAULT_FPS if fps is None else float(fps)
            self.count = len(self.files)
        else:
            self.files = None
            cap = cv2.VideoCapture(str(self.path))
            if not cap.isOpened():
                raise VideoInputError(f"{self.path}: OpenCV cannot open this as a video; pass a video "
                                      "file (e.g. MP4) or a folder of PNG/JPEG images")
            ok, first = cap.read()
            video_fps = cap.get(cv2.CAP_PROP_FPS)
            n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
            cap.release()
            if not ok or first is None:
                raise VideoInputError(f"{self.path}: the video has no decodable frame")
            if fps is None:
                fps = video_fps if video_fps and video_fps > 0 else DEFAULT_FPS
            self.fps = float(fps)
            self.count = n if n > 0 else None
            self._check_size(first, 0)
        if not 0 < self.fps < float("inf"):
            raise VideoInputError(f"frame rate must be a positive number of frames per second, got "
                                  f"{self.fps:g}; pass --fps with a positive value (e.g. 30)")

    def _check_size(self, image: np.ndarray, index: int) -> None:
        if self.expected_size is None:
            return
        w, h = self.expected_size
        if image.shape[1] != w or image.shape[0] != h:
            raise VideoInputError(
                f"{self.path}: frame {index} is {image.shape[1]}x{image.shape[0]} pixels but the "
                f"calibration is for {w}x{h}; pass the calibration of the camera that took this video")

    def __len__(self) -> int:
        return self.count or 0

    def __iter__(self) -> Iterator[InputFrame]:
        if self.files is not None:
            for i, f in enumerate(self.files):
                image = cv2.imread(str(f), cv2.IMREAD_COLOR)
                if image is None:
                    self.undecodable += 1
                    yield InputFrame(i, i / self.fps, None, f"cannot decode image {f.name}")
                    continue
                if i == 0:
                    self._check_size(image, i)
                elif self.expected_size is not None and \
                        (image.shape[1], image.shape[0]) != tuple(self.expected_size):
                    yield InputFrame(i, i / self.fps, None,
                                     f"image {f.name} is {image.shape[1]}x{image.shape[0]}, not "
                                     f"{self.expected_size[0]}x{self.expected_size[1]}")
                    continue
                yield InputFrame(i, i / self.fps, image)
            return
        yield from self._video_frames()

    def _video_frames(self) -> Iterator[InputFrame]:
        """The frames of a video. A run of undecodable frames is yielded as frames with a reason when
        good frames follow it (or the container's frame count says they are frames), and reading goes
        on past it unless it is longer than :data:`MAX_DECODE_FAILURES`; then :attr:`stopped_early`
        says where and why."""
        self.undecodable, self.stopped_early = 0, None
        cap = cv2.VideoCapture(str(self.path))
        try:
            i = 0
            failed: list[int] = []  # the current run of undecodable frames, not yet yielded
            while self.count is None or i < self.count:
                ok, image = cap.read()
                if ok and image is not None:
                    yield from self._undecodable(failed)
                    yield InputFrame(i, i / self.fps, image)
                elif len(failed) >= MAX_DECODE_FAILURES:
                    if self.count is not None:  # else: the end of the stream, or no way to tell
                        self._stop_early(i - len(failed))
                    break
                else:
                    failed.append(i)
                i += 1
            if self.count is not None:  # frames the container counts are frames, even at the end
                yield from self._undecodable(failed)
        finally:
            cap.release()

    def _undecodable(self, failed: list[int]) -> Iterator[InputFrame]:
        for k in failed:
            self.undecodable += 1
            yield InputFrame(k, k / self.fps, None, "video frame could not be decoded")
        failed.clear()

    def _stop_early(self, first_bad: int) -> None:
        of = f" of the {self.count} the video holds" if self.count is not None else ""
        self.stopped_early = (f"{self.path}: no frame could be decoded from frame {first_bad} on "
                              f"({MAX_DECODE_FAILURES} failures in a row); read stopped there, {first_bad} "
                              f"frames read{of}")


def open_frames(path: str | os.PathLike, fps: float | None = None,
                expected_size: tuple[int, int] | None = None) -> FrameSource:
    """Open a video file or image folder for streaming (see :class:`FrameSource`)."""
    return FrameSource(path, fps, expected_size)
