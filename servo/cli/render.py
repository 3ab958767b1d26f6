"""``handservo render OUT --kind KIND --frames N --seed S [--hand FILE] [--calib FILE] [--fps F]``.

Renders a synthetic glove sequence (handposture.render, handposture.sequences) into a folder: PNG
frames, MP4, calibration, hand model and ground-truth track. A thin layer: every argument is checked
(by the library) before the first frame is drawn, and the folder appears only when complete.
"""

from __future__ import annotations

from handposture.sequences import SEQUENCE_KINDS

from ..experiments.glove_files import MAX_RENDER_FRAMES, render_to_folder


def register(sub) -> None:
    p = sub.add_parser("render", help="render a synthetic glove sequence with its ground truth",
                       description="Render a synthetic glove sequence: OUT/frames/*.png, OUT/glove.mp4, "
                                   "OUT/calibration.yaml, OUT/hand.toml and OUT/truth.jsonl.")
    p.add_argument("out", metavar="OUT", help="output folder (must not exist, unless --overwrite)")
    p.add_argument("--kind", default="wander", help=f"motion: {', '.join(SEQUENCE_KINDS)} (default: wander)")
    p.add_argument("--frames", type=int, default=90, help="number of frames (default: 90)")
    p.add_argument("--max-frames", type=int, default=MAX_RENDER_FRAMES,
                   help=f"refuse more frames than this (default: {MAX_RENDER_FRAMES})")
    p.add_argument("--seed", type=int, default=0, help="seed of the motion and the scene (default: 0)")
    p.add_argument("--hand", default=None, metavar="FILE", help="hand model TOML (default: packaged)")
    p.add_argument("--calib", default=None, metavar="FILE",
                   help="camera calibration YAML (default: 640x480, f = 620 px, mild distortion)")
    p.add_argument("--fps", type=float, default=30.0, help="frames per second (default: 30)")
    p.add_argument("--clean", action="store_true", help="no noise, blur, clutter or lighting change")
    p.add_argument("--overwrite", action="store_true", help="replace OUT if it exists")
    p.set_defaults(func=run)


def run(args) -> int:
    written = render_to_folder(args.out, args.kind, args.frames, args.seed, args.hand, args.calib,
                               args.fps, clean=args.clean, overwrite=args.overwrite,
                               max_frames=args.max_frames)
    print(written.describe())
    return 0
