"""Writing a rendered glove sequence to disk: PNG folder, MP4, calibration, hand model and truth.

The layout of a sequence folder (the same as the sample data's, plus the PNG frames)::

    OUT/frames/frame_000000.png ...   every frame, lossless
    OUT/glove.mp4                      the same frames, MPEG-4 part 2 (OpenCV's ``mp4v``)
    OUT/calibration.yaml               the camera (io-formats.md)
    OUT/hand.toml                      the hand model used
    OUT/truth.jsonl                    the ground-truth posture track, with per-cue ``visible``

Everything is written into a hidden temporary folder beside ``OUT`` and renamed onto ``OUT`` only when
the last file is complete, so an error or an interruption leaves nothing half-written.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from .atomic import make_temp_folder, replace_folder, signals_deferred
from .camera import PinholeCamera, save_calibration
from .errors import HandPostureError
from .model import HandModel
from .track import TrackFrame, TrackWriter

FRAMES_DIR = "frames"
VIDEO_NAME = "glove.mp4"
CALIBRATION_NAME = "calibration.yaml"
HAND_NAME = "hand.toml"
TRUTH_NAME = "truth.jsonl"


@dataclass(frozen=True)
class WrittenSequence:
    """What :func:`write_sequence_folder` wrote (final paths)."""

    folder: Path
    frames: int
    frames_dir: Path
    video: Path
    calibration: Path
    hand: Path
    truth: Path

    def describe(self) -> str:
        """A few lines for people: what is where."""
        rows = [(f"{FRAMES_DIR}/", f"{self.frames} PNG frames"),
                (VIDEO_NAME, "the same frames as MP4 (mp4v)"),
                (CALIBRATION_NAME, "the camera"),
                (HAND_NAME, "the hand model"),
                (TRUTH_NAME, "ground-truth posture track with per-cue visibility")]
        return "\n".join([f"wrote {self.folder}/"] + [f"  {a:<18}{b}" for a, b in rows])


def check_output_folder(out_dir: str | os.PathLike, overwrite: bool = False) -> Path:
    """Check that ``out_dir`` can be written: its parent exists, and it does not unless ``overwrite``.

    Raises
    ------
    HandPostureError
        Saying what to do.
    """
    out = Path(out_dir)
    parent = out.parent if str(out.parent) else Path(".")
    if not parent.is_dir():
        raise HandPostureError(f"cannot write {out}: folder {parent} does not exist; create it first")
    if out.exists() and not out.is_dir():
        raise HandPostureError(f"cannot write {out}: it exists and is not a folder; choose another name")
    if out.exists() and not overwrite and any(out.iterdir()):
        raise HandPostureError(f"{out} already exists and is not empty; remove it, choose another "
                               "folder or overwrite it (--overwrite)")
    return out


def write_sequence_folder(out_dir: str | os.PathLike, frames: Iterable[tuple[np.ndarray, TrackFrame]],
                          camera: PinholeCamera, model: HandModel, hand_toml_text: str,
                          fps: float = 30.0, overwrite: bool = False) -> WrittenSequence:
    """Write rendered frames and their truth as a sequence folder, atomically.

    Parameters
    ----------
    out_dir:
        The folder to create. Its parent must exist.
    frames:
        Iterable of ``(image_bgr, truth)``, for instance :func:`handposture.render.render_sequence`
        (wrap it in a progress bar if wanted).
    camera, model:
        Written as ``calibration.yaml``; ``model`` is used for the track's ``angles_deg``.
    hand_toml_text:
        The text of the hand model file, written as ``hand.toml``.
    fps:
        Frame rate of the MP4.
    overwrite:
        Replace an existing ``out_dir`` (only once the new folder is complete).

    Raises
    ------
    HandPostureError
        If the folder cannot be written, a frame does not match the camera size, or no frame comes.
    """
    out = check_output_folder(out_dir, overwrite)
    tmp = None
    writer = None
    try:
        with signals_deferred():  # created inside the try, signals held back (see handposture.atomic)
            tmp = make_temp_folder(out)
        (tmp / FRAMES_DIR).mkdir()
        count = 0
        size = camera.image_size
        with TrackWriter(tmp / TRUTH_NAME, model) as track:
            for image, truth in frames:
                if image.shape[:2] != (size[1], size[0]):
                    raise HandPostureError(f"frame {count} is {image.shape[1]}x{image.shape[0]} but the "
                                           f"camera is {size[0]}x{size[1]}")
                if writer is None:
                    writer = _open_video_writer(tmp / VIDEO_NAME, fps, size)
                _write_png(tmp, out, f"frame_{count:06d}.png", image)
                writer.write(image)
                track.write(truth)
                count += 1
        if count == 0:
            raise HandPostureError("no frame to write")
        writer.release()
        writer = None
        save_calibration(camera, tmp / CALIBRATION_NAME)
        (tmp / HAND_NAME).write_text(hand_toml_text, encoding="utf-8")
        _replace_folder(tmp, out, overwrite)
    except BaseException as exc:
        if writer is not None:
            writer.release()
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
        if isinstance(exc, OSError) and tmp is not None:
            _name_final_paths(exc, tmp, out)
        raise
    return WrittenSequence(out, count, out / FRAMES_DIR, out / VIDEO_NAME, out / CALIBRATION_NAME,
                           out / HAND_NAME, out / TRUTH_NAME)


def _open_video_writer(path: Path, fps: float, size: tuple[int, int]) -> cv2.VideoWriter:
    """An MP4 (mp4v) writer of frames of ``size`` (width, height) at ``fps``."""
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), float(fps), size)
    if not writer.isOpened():
        raise HandPostureError("OpenCV cannot open an MP4 (mp4v) video writer; check that "
                               "opencv-python-headless is installed with its video backend")
    return writer


def _write_png(tmp: Path, out: Path, name: str, image: np.ndarray) -> None:
    """Write ``image`` as ``tmp/frames/name`` (the error names its final place under ``out``)."""
    if not cv2.imwrite(str(tmp / FRAMES_DIR / name), image, [cv2.IMWRITE_PNG_COMPRESSION, 1]):
        raise HandPostureError(f"cannot write {out / FRAMES_DIR / name}; check the free disk "
                               "space and the folder's permissions")


def _name_final_paths(exc: OSError, tmp: Path, out: Path) -> None:
    """Make an OSError about a file in the temporary folder ``tmp`` name it inside ``out`` instead."""
    for attr in ("filename", "filename2"):
        name = getattr(exc, attr)
        if name is not None and Path(name).is_relative_to(tmp):
            setattr(exc, attr, str(out / Path(name).relative_to(tmp)))


def _replace_folder(new: Path, out: Path, overwrite: bool) -> None:
    """Rename ``new`` onto ``out`` (:func:`handposture.atomic.replace_folder`), unless an ``out`` that
    was empty or absent when the render began has gained files meanwhile and ``overwrite`` is off."""
    if out.exists() and not overwrite and any(out.iterdir()):
        raise HandPostureError(f"{out} appeared while rendering; remove it or choose another folder")
    replace_folder(new, out)


def read_hand_text(path: str | os.PathLike | None) -> str:
    """The text of a hand model file, or of the packaged default model for ``None``."""
    if path is None:
        from importlib import resources

        return resources.files("handposture").joinpath("data/hand_default.toml").read_text("utf-8")
    try:
        return Path(path).read_text("utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise HandPostureError(f"{path}: cannot read the hand model file ({exc})") from None
