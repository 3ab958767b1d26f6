"""``handservo render OUT --kind KIND --frames N --seed S [--hand FILE] [--calib FILE] [--fps F]``.

Renders a synthetic glove sequence (handposture.render, handposture.sequences) into a folder: PNG
frames, MP4, calibration, hand model and ground-truth track. A thin layer: every argument is checked
(by the library) before the first frame is drawn, and the folder appears only when complete.
"""

from __future__ import annotations

import sys

from tqdm import tqdm

from handposture.camera import load_calibration
from handposture.model import load_hand_model
from handposture.render import RenderOptions, default_camera, render_sequence
from handposture.sequences import SEQUENCE_KINDS, make_sequence
from handposture.video import check_output_folder, read_hand_text, write_sequence_folder

from ..errors import UsageError

#: The longest sequence ``render`` writes unless told otherwise (--max-frames): 20 minutes at 30 fps.
MAX_RENDER_FRAMES = 36_000

#: Rough size of one 640x480 PNG frame of a glove sequence, for the message of the frame limit.
PNG_BYTES_PER_FRAME = 550_000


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


def render_to_folder(out: str, kind: str, frames: int, seed: int, hand: str | None = None,
                     calib: str | None = None, fps: float = 30.0, clean: bool = False,
                     overwrite: bool = False, progress: bool = True, max_frames: int = MAX_RENDER_FRAMES):
    """Check everything, then render and write; returns the :class:`~handposture.video.WrittenSequence`."""
    if kind not in SEQUENCE_KINDS:
        raise UsageError(f"--kind: unknown kind '{kind}'; choose one of {', '.join(SEQUENCE_KINDS)}")
    if frames < 1:
        raise UsageError(f"--frames: must be at least 1, got {frames}")
    if frames > max_frames:
        raise UsageError(f"--frames: {frames} is more than the {max_frames}-frame limit (about "
                         f"{max_frames * PNG_BYTES_PER_FRAME / 1e9:.0f} GB of PNG frames); render fewer "
                         "frames, or raise the limit with --max-frames")
    if seed < 0:
        raise UsageError(f"--seed: must be a non-negative integer, got {seed}")
    if not 0 < fps < float("inf"):
        raise UsageError(f"--fps: must be a positive number of frames per second, got {fps}")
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


def run(args) -> int:
    written = render_to_folder(args.out, args.kind, args.frames, args.seed, args.hand, args.calib,
                               args.fps, clean=args.clean, overwrite=args.overwrite,
                               max_frames=args.max_frames)
    print(written.describe())
    return 0
