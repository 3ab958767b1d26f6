"""``handservo demo``: the whole chain once, on built-in defaults.

1. renders a short synthetic glove sequence (``OUT/glove``: PNG frames, MP4, calibration, hand model,
   ground truth);
2. tracks its video into ``OUT/track.jsonl`` and prints the accuracy against the truth;
3. runs a few grasp trials comparing the 2- and 3-point gripper features (each trial renders and
   tracks its own demonstration) and writes the comparison report into ``OUT/report``.
"""

from __future__ import annotations

import sys
from pathlib import Path

from handposture.accuracy import track_accuracy
from handposture.track import load_track

from ..errors import UsageError
from ..experiments.compare import compare
from ..experiments.glove_files import render_to_folder, track_to_file
from ..experiments.progress import progress_bar
from ..experiments.trial_config import TrialConfig

#: The default demonstration: a short random wandering of the hand.
DEMO_KIND = "wander"
DEMO_FRAMES = 60
DEMO_SEED = 0
DEMO_TRIALS = 4


def register(sub) -> None:
    p = sub.add_parser("demo", help="run the whole chain once on built-in defaults")
    p.add_argument("--out", default="handservo-demo", help="output folder (default: handservo-demo)")
    p.add_argument("--trials", type=int, default=DEMO_TRIALS,
                   help=f"grasp trials per feature set in the report (default {DEMO_TRIALS})")
    p.set_defaults(func=run)


def _fmt(value, unit: str, scale: float = 1.0, digits: int = 1) -> str:
    return "n/a" if value is None else f"{value * scale:.{digits}f} {unit}".rstrip()


def run(args) -> int:
    if args.trials < 1:
        raise UsageError(f"--trials: must be at least 1, got {args.trials}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    written = render_to_folder(str(out / "glove"), DEMO_KIND, DEMO_FRAMES, DEMO_SEED, overwrite=True)
    print(f"demo: 1/3 rendered a {DEMO_FRAMES}-frame '{DEMO_KIND}' glove sequence (seed {DEMO_SEED})")
    print(written.describe())
    track_path = out / "track.jsonl"
    glove = out / "glove"
    counts = track_to_file(str(glove / "glove.mp4"), str(track_path), calib=str(glove / "calibration.yaml"),
                           hand=str(glove / "hand.toml"), progress=sys.stderr.isatty())
    acc = track_accuracy(load_track(track_path), load_track(glove / "truth.jsonl"))
    print(f"demo: 2/3 tracked {counts['ok']} of {counts['frames']} frames into {track_path}")
    print(f"  medians against the renderer's truth: wrist rotation "
          f"{_fmt(acc['wrist_rot_deg_median'], 'deg', digits=2)}, translation "
          f"{_fmt(acc['wrist_trans_mm_median'], 'mm')}, visible tips "
          f"{_fmt(acc['visible_tip_mm_median'], 'mm')}, "
          f"occluded tips {_fmt(acc['occluded_tip_mm_median'], 'mm')}, cues "
          f"{_fmt(acc['cue_px_median'], 'px', digits=2)}")
    report = compare(args.trials, TrialConfig(), out / "report", progress=progress_bar(args.trials, "trials"))
    print(f"demo: 3/3 ran {args.trials} grasp trials per feature set (render, track, servo)")
    for fs, s in report["feature_sets"].items():
        lo, hi = s["success_rate_ci95"]
        print(f"  {fs} points: success {s['success_rate']:.0%} [{lo:.0%}, {hi:.0%}], feature error "
              f"{s['feature_error_px_rms']:.2f} px RMS, gripper orientation error "
              f"{s['orientation_error_deg_rms']:.2f} deg RMS, {s['failed']} failed")
    print(f"wrote {out / 'report' / 'report.md'} (with plots and meshcat pages)")
    return 0
