"""``handservo track VIDEO_OR_FOLDER [--calib FILE] [--hand FILE] [--out track.jsonl]``.

Tracks the gloved hand frame by frame and streams the posture track (io-formats.md), one line per
input frame, to a temporary file renamed onto ``--out`` only when every frame has been processed.
"""

from __future__ import annotations

import sys

from ..experiments.glove_files import track_to_file


def register(sub) -> None:
    p = sub.add_parser("track", help="track the gloved hand in a video/image folder into a posture track")
    p.add_argument("input", metavar="VIDEO_OR_FOLDER",
                   help="video file, folder of PNG/JPEG frames, or a sequence folder (handservo render's "
                        "output, a sample: its frames/ or glove.mp4, with its calibration and hand)")
    p.add_argument("--calib", default=None,
                   help="camera calibration YAML (default: calibration.yaml beside/inside the input)")
    p.add_argument("--hand", default=None,
                   help="hand model TOML (default: hand.toml beside/inside the input, else the default)")
    p.add_argument("--out", default="track.jsonl", help="output posture track (default: track.jsonl)")
    p.add_argument("--fps", type=float, default=None, help="frame rate of an image folder (default 30)")
    p.add_argument("--raw", action="store_true", help="write the unsmoothed per-frame fit")
    p.set_defaults(func=run)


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
