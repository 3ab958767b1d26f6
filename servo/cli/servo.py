"""``handservo servo TRACK.jsonl [--features 2|3|4] [--setup FILE] [--out DIR]``: run the arm on a track."""

from __future__ import annotations

import json
import math
from pathlib import Path

from handposture.atomic import atomic_folder, atomic_open
from handposture.camera import load_calibration
from handposture.model import load_hand_model
from handposture.track import load_track
from robots.arm import load_arm
from robots.scene import default_scene

from ..errors import UsageError
from ..experiments.report import json_safe, plot_errors_over_time, plot_image_trajectories
from ..experiments.trial_config import TrialConfig
from ..experiments.trials import log_figures, servo_desired
from ..teleop.clutch import anchor_pose, clutched
from ..teleop.desired import MAX_MEDIAN_FRAME_INTERVAL_S, MAX_TRACK_DURATION_S, desired_from_track
from ..teleop.mapping import load_setup


def register(sub) -> None:
    p = sub.add_parser("servo", help="servo the arm on a posture track; write its log and plots")
    p.add_argument("track", metavar="TRACK.jsonl", help="posture track (handservo track, or a truth file)")
    p.add_argument("--features", default="3", help="gripper point set: 2, 3 or 4 (default 3)")
    p.add_argument("--setup", default=None, metavar="FILE", help="master-slave setup TOML")
    p.add_argument("--calib", default=None, metavar="FILE",
                   help="the glove camera's calibration (its camera_pose places it in the operator's world)")
    p.add_argument("--hand", default=None, metavar="FILE", help="hand model TOML (default: packaged)")
    p.add_argument("--robot", default="panda")
    p.add_argument("--robot-calib", default=None, metavar="FILE",
                   help="robot camera calibration with camera_pose (default: the scene's camera)")
    p.add_argument("--solver", default="osqp")
    p.add_argument("--controller", default="qp", choices=("qp", "ibvs"))
    p.add_argument("--allow-long-track", action="store_true",
                   help=f"accept a track longer than {MAX_TRACK_DURATION_S:g} s or slower than one frame "
                        f"per {MAX_MEDIAN_FRAME_INTERVAL_S:g} s (memory grows with the duration)")
    p.add_argument("--mapping", default="relative", choices=("relative", "absolute"),
                   help="relative (default): the track's first tracked hand pose is tied to the anchor and "
                        "only the hand's motion drives the gripper (a clutch); absolute: the setup's mapping "
                        "of the operator's world to the robot's, as the trials use it")
    p.add_argument("--anchor", default=None, metavar="X,Y,Z",
                   help="relative mapping: where the first hand pose puts the TCP, metres in the robot's "
                        "world (default: the TCP at the arm's rest configuration, in its orientation)")
    defaults = TrialConfig()
    p.add_argument("--noise-px", type=float, default=defaults.noise_px,
                   help=f"simulated robot camera: feature noise, pixels (default {defaults.noise_px:g})")
    p.add_argument("--drops", type=float, default=defaults.drop_probability,
                   help="simulated robot camera: probability a frame is lost "
                        f"(default {defaults.drop_probability:g})")
    p.add_argument("--latency-s", type=float, default=defaults.latency_s,
                   help="simulated robot camera: measurement latency, seconds "
                        f"(default {defaults.latency_s:g})")
    p.add_argument("--depth-error", type=float, default=defaults.depth_error,
                   help="relative error of the depths in the interaction matrix, e.g. 0.2 for +20 %% "
                        f"(default {defaults.depth_error:g})")
    p.add_argument("--out", default="servo-out", metavar="DIR", help="output folder (default servo-out)")
    p.set_defaults(func=run)


def run(args) -> int:
    model = load_hand_model(args.hand)
    setup = load_setup(args.setup)
    hand_camera = load_calibration(args.calib) if args.calib else None
    arm = load_arm(args.robot)
    point_set = arm.point_set(args.features).name
    scene = default_scene(args.robot, args.robot_calib)
    frames = load_track(args.track)
    aperture_range = (arm.gripper.aperture_min_m, arm.gripper.aperture_max_m)
    desired = desired_from_track(frames, model, setup, aperture_range, hand_camera,
                                 check_timing=not args.allow_long_track)
    if args.mapping == "relative":
        desired = clutched(desired, anchor_pose(arm, args.anchor))
    config = TrialConfig(robot=args.robot, feature_sets=(point_set,), solver=args.solver,
                         controller=args.controller, **_camera_imperfections(args))
    out = Path(args.out)
    with atomic_folder(out, marker="summary.json") as tmp:  # swapped in as a whole: old set or new set
        log, figures, bridged, summary = _servo_into(tmp, args, frames, desired, arm, scene, point_set,
                                                     config)
    _print_done(out, log, frames, figures, bridged, summary, point_set, config)
    return 0


def _camera_imperfections(args) -> dict:
    """The simulated robot camera's imperfections from the options, checked."""
    checks = (("noise_px", args.noise_px, "--noise-px", 0.0, 50.0),
              ("drop_probability", args.drops, "--drops", 0.0, 0.95),
              ("latency_s", args.latency_s, "--latency-s", 0.0, 1.0),
              ("depth_error", args.depth_error, "--depth-error", -0.9, 10.0))
    out = {}
    for key, value, flag, lo, hi in checks:
        if not (math.isfinite(value) and lo <= value <= hi):
            raise UsageError(f"{flag} {value!r}: expected a number from {lo:g} to {hi:g}")
        out[key] = float(value)
    return out


def _servo_into(out: Path, args, frames, desired, arm, scene, point_set: str, config: TrialConfig):
    """Servo and write the log, summary and plots into the folder ``out``."""
    from ..control.log_file import ServoPlayback, save_playback

    log = servo_desired(desired, arm, scene, point_set, config)
    save_playback(ServoPlayback.from_log(log, args.robot, point_set), out / "log.npz")
    figures = log_figures(log)
    bridged = sum(s != "tracked" for s in desired.sources)
    summary = {"track": str(args.track), "frames": len(frames), "ok_frames": int(sum(f.ok for f in frames)),
               "bridged_or_held_frames": bridged, "feature_set": point_set, "robot": args.robot, **figures}
    with atomic_open(out / "summary.json") as handle:
        json.dump(json_safe(summary), handle, indent=1, allow_nan=False)
    plot_image_trajectories({point_set: log}, out / "image_trajectories.png",
                            (scene.camera.width_px, scene.camera.height_px),
                            titles={point_set: f"{point_set} points, {Path(args.track).name}"})
    plot_errors_over_time({point_set: log}, out / "errors_over_time.png")
    return log, figures, bridged, summary


def _print_done(out: Path, log, frames, figures: dict, bridged: int, summary: dict, point_set: str,
                config: TrialConfig) -> None:
    """The two lines for people after a servo run."""
    print(f"servoed {len(log.time_s)} steps on {len(frames)} frames ({summary['ok_frames']} ok, {bridged} "
          f"bridged or held) with {point_set} points: feature error {figures['feature_error_px_rms']:.2f} px "
          f"RMS, orientation {figures['orientation_error_deg_rms']:.2f} deg RMS, position "
          f"{figures['position_error_mm_rms']:.1f} mm RMS, {figures['fov_violations']} field-of-view and "
          f"{figures['joint_limit_violations']} joint-limit violations (simulated robot camera: "
          f"{config.noise_px:g} px noise, {config.drop_probability:.0%} frame drops, "
          f"{1000 * config.latency_s:g} ms latency, {config.depth_error:+.0%} depth error)")
    print(f"wrote {out}/log.npz (handservo view {out}/log.npz), summary.json, image_trajectories.png, "
          "errors_over_time.png")
