"""Glove sequence files: render a synthetic sequence into a folder, track a video into a posture track.

The library calls behind ``handservo render``, ``handservo track`` and ``handservo demo``; every
argument is checked before the first frame is drawn or read, and the outputs appear only when complete.
"""

from __future__ import annotations

import sys
from pathlib import Path

from tqdm import tqdm

from handposture.camera import load_calibration
from handposture.color_model import cue_colors
from handposture.errors import CalibrationError
from handposture.frames import open_frames
from handposture.model import load_hand_model
from handposture.render import RenderOptions, default_camera, render_sequence
from handposture.sequences import SEQUENCE_KINDS, make_sequence
from handposture.track import TrackWriter
from handposture.tracker import HandTracker
from handposture.video import check_output_folder, read_hand_text, write_sequence_folder

from ..errors import GloveSequenceError
from ..outputs import check_output_file

#: The longest sequence ``render`` writes unless told otherwise (--max-frames): 20 minutes at 30 fps.
MAX_RENDER_FRAMES = 36_000

#: Rough size of one 640x480 PNG frame of a glove sequence, for the message of the frame limit.
PNG_BYTES_PER_FRAME = 550_000


def render_to_folder(out: str, kind: str, frames: int, seed: int, hand: str | None = None,
                     calib: str | None = None, fps: float = 30.0, clean: bool = False,
                     overwrite: bool = False, progress: bool = True, max_frames: int = MAX_RENDER_FRAMES):
    """Check everything, then render and write; returns the :class:`~handposture.video.WrittenSequence`."""
    if kind not in SEQUENCE_KINDS:
        raise GloveSequenceError(f"--kind: unknown kind '{kind}'; choose one of {', '.join(SEQUENCE_KINDS)}")
    if frames < 1:
        raise GloveSequenceError(f"--frames: must be at least 1, got {frames}")
    if frames > max_frames:
        raise GloveSequenceError(f"--frames: {frames} is more than the {max_frames}-frame limit (about "
                         f"{max_frames * PNG_BYTES_PER_FRAME / 1e9:.0f} GB of PNG frames); render fewer "
                         "frames, or raise the limit with --max-frames")
    if seed < 0:
        raise GloveSequenceError(f"--seed: must be a non-negative integer, got {seed}")
    if not 0 < fps < float("inf"):
        raise GloveSequenceError(f"--fps: must be a positive number of frames per second, got {fps}")
    model = load_hand_model(hand)
    camera = load_calibration(calib) if calib is not None else default_camera()
    check_output_folder(out, overwrite)
    sequence = make_sequence(kind, model, camera, frames, seed=seed, fps=fps)
    options = RenderOptions.clean() if clean else RenderOptions()
    stream = render_sequence(sequence, model, camera, options, seed=seed)
    if progress:
        stream = tqdm(stream, total=frames, desc=f"render {kind}", unit="frame", file=sys.stderr,
                      leave=False)
    return write_sequence_folder(out, stream, camera, model, read_hand_text(hand), fps=fps,
                                 overwrite=overwrite)


def beside(input_path: Path | None, name: str) -> Path | None:
    """The file ``name`` inside ``input_path`` (a folder) or beside it (a file), or None."""
    if input_path is None:
        return None
    for folder in ((input_path,) if input_path.is_dir() else ()) + (input_path.parent,):
        if (folder / name).is_file():
            return folder / name
    return None


_IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")


def sequence_frames(src: Path) -> Path:
    """The frames of ``src``: ``src`` itself, unless it is a sequence folder (as ``handservo render``
    writes it, or a shared sample) with no images of its own, whose ``frames/`` (else ``glove.mp4``)
    is taken; its ``calibration.yaml`` and ``hand.toml`` are found inside it all the same."""
    if not src.is_dir() or any(p.suffix.lower() in _IMAGE_SUFFIXES for p in src.iterdir()):
        return src
    if (src / "frames").is_dir():
        return src / "frames"
    if (src / "glove.mp4").is_file():
        return src / "glove.mp4"
    return src


def track_to_file(input_path: str, out: str, calib: str | None = None, hand: str | None = None,
                  fps: float | None = None, smoothing: bool = True, progress: bool = True) -> dict:
    """Track ``input_path`` into ``out``.

    Returns
    -------
    dict
        ``{"frames", "ok", "undecodable", "stopped_early"}``: frames written, frames tracked, frames
        that could not be decoded (written as ``ok: false`` with the reason) and, when a video's
        reading stopped before its end, why (else None).
    """
    src = Path(input_path)
    if not src.exists():
        raise GloveSequenceError(f"{src}: no such video file or image folder")
    check_output_file(out, "--out")
    calib_path = calib or beside(src, "calibration.yaml")
    if calib_path is None:
        raise CalibrationError("no calibration given and no calibration.yaml beside the input; "
                               "pass --calib FILE")
    camera = load_calibration(calib_path)
    hand_path = hand or beside(src, "hand.toml")
    model = load_hand_model(hand_path)
    cue_colors(model, str(hand_path) if hand_path else "<default hand model>")  # names the file
    tracker = HandTracker(model, camera, smoothing=smoothing)
    frames = open_frames(sequence_frames(src), fps, camera.image_size)
    ok = 0
    n = 0
    with TrackWriter(out, model) as writer:
        for item in tqdm(frames, total=len(frames) or None, desc="track", unit="frame", file=sys.stderr,
                         disable=None if progress else True, leave=False):  # None: off unless a terminal
            if item.image is None:
                record = tracker.lost(item.index, item.time_s, item.reason)
            else:
                record = tracker.track(item.image, item.index, item.time_s)
            writer.write(record)
            ok += record.ok
            n += 1
    return {"frames": n, "ok": ok, "undecodable": frames.undecodable, "stopped_early": frames.stopped_early}
