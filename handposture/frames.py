"""Reading glove image sequences: a video file or a folder of PNG/JPEG images, streamed.

:func:`open_frames` returns a :class:`FrameSource` that yields :class:`InputFrame` one at a time
(memory does not grow with the sequence's length). A frame that cannot be decoded is yielded with
``image`` None and a ``reason`` so that the track goes on; an unreadable video, an empty folder or a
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
        cap = cv2.VideoCapture(str(self.path))
        try:
            i = 0
            failures = 0
            while True:
                ok, image = cap.read()
                if not ok or image is None:
                    # A corrupt frame inside the stream: report it and go on while frames remain.
                    if self.count is not None and i < self.count and failures < 5:
                        failures += 1
                        yield InputFrame(i, i / self.fps, None, "video frame could not be decoded")
                        i += 1
                        continue
                    break
                failures = 0
                yield InputFrame(i, i / self.fps, image)
                i += 1
        finally:
            cap.release()


def open_frames(path: str | os.PathLike, fps: float | None = None,
                expected_size: tuple[int, int] | None = None) -> FrameSource:
    """Open a video file or image folder for streaming (see :class:`FrameSource`)."""
    return FrameSource(path, fps, expected_size)
