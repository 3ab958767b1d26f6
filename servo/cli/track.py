"""``handservo track VIDEO_OR_FOLDER [--calib FILE] [--hand FILE] [--out track.jsonl]``.

Tracks the gloved hand frame by frame and streams the posture track (io-formats.md), one line per
input frame, to a temporary file renamed onto ``--out`` only when every frame has been processed.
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
from handposture.track import TrackWriter
from handposture.tracker import HandTracker

from ..errors import UsageError
from ..outputs import check_output_file


def register(sub) -> None:
    p = sub.add_parser("track", help="track the gloved hand in a video/image folder into a posture track")
    p.add_argument("input", metavar="VIDEO_OR_FOLDER", help="video file or folder of PNG/JPEG frames")
    p.add_argument("--calib", default=None,
                   help="camera calibration YAML (default: calibration.yaml beside/inside the input)")
    p.add_argument("--hand", default=None,
                   help="hand model TOML (default: hand.toml beside/inside the input, else the default)")
    p.add_argument("--out", default="track.jsonl", help="output posture track (default: track.jsonl)")
    p.add_argument("--fps", type=float, default=None, help="frame rate of an image folder (default 30)")
    p.add_argument("--raw", action="store_true", help="write the unsmoothed per-frame fit")
    p.set_defaults(func=run)


def _beside(input_path: Path, name: str) -> Path | None:
    for folder in ((input_path,) if input_path.is_dir() else ()) + (input_path.parent,):
        if (folder / name).is_file():
            return folder / name
    return None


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
        raise UsageError(f"{src}: no such video file or image folder")
    check_output_file(out, "--out")
    calib_path = calib or _beside(src, "calibration.yaml")
    if calib_path is None:
        raise CalibrationError("no calibration given and no calibration.yaml beside the input; "
                               "pass --calib FILE")
    camera = load_calibration(calib_path)
    hand_path = hand or _beside(src, "hand.toml")
    model = load_hand_model(hand_path)
    cue_colors(model, str(hand_path) if hand_path else "<default hand model>")  # names the file
    tracker = HandTracker(model, camera, smoothing=smoothing)
    frames = open_frames(src, fps, camera.image_size)
    if not Path(out).parent.exists() and str(Path(out).parent):
        raise UsageError(f"--out {out}: folder {Path(out).parent} does not exist; create it first")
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


def run(args) -> int:
    counts = track_to_file(args.input, args.out, args.calib, args.hand, args.fps, smoothing=not args.raw,
                           progress=True)
    if counts["stopped_early"]:
        print(f"handservo track: warning: {counts['stopped_early']}", file=sys.stderr)
    lost = f", {counts['undecodable']} could not be decoded" if counts["undecodable"] else ""
    print(f"track: {counts['ok']} of {counts['frames']} frames tracked{lost}; wrote {args.out}")
    if counts["undecodable"]:
        print(f"handservo track: warning: {counts['undecodable']} frames of {args.input} could not be "
              "decoded; they are in the track as ok: false with the reason", file=sys.stderr)
    return 0
