"""``handservo live [--camera N | VIDEO_OR_FOLDER] [--realtime] [--features 2|3|4]
[--mapping relative|absolute] [--anchor X,Y,Z] [--setup FILE] [--out DIR] [--view]``: the arm follows
the glove in real time (:mod:`servo.live`), by default through the clutch of :mod:`servo.teleop.clutch`
(as ``handservo servo``), so that a camera anywhere, or any recording, drives the arm from its rest pose.

Ctrl-C (or SIGTERM, or the video's end, or a source silent for ``--timeout`` s) stops the arm and
writes the posture track, the servo log and a summary to ``--out``, atomically.
"""

from __future__ import annotations

import sys
from pathlib import Path

from ..errors import UsageError
from ..experiments.glove_files import beside


def register(sub) -> None:
    p = sub.add_parser("live", help="the arm follows the glove live: camera or video -> tracker -> servo")
    p.add_argument("input", nargs="?", default=None, metavar="VIDEO_OR_FOLDER",
                   help="video file or folder of PNG/JPEG frames (or --camera N)")
    p.add_argument("--camera", type=int, default=None, metavar="N", help="camera index (cv2.VideoCapture)")
    p.add_argument("--realtime", action="store_true",
                   help="play a file at its frame rate, as a camera delivers it (default: as fast as taken)")
    p.add_argument("--features", default="3", help="gripper point set: 2, 3 or 4 (default 3)")
    p.add_argument("--setup", default=None, metavar="FILE", help="master-slave setup TOML")
    p.add_argument("--mapping", default="relative", choices=("relative", "absolute"),
                   help="relative (default): the first tracked hand pose is tied to the anchor and only the "
                        "hand's motion drives the gripper (a clutch); absolute: the setup's fixed mapping")
    p.add_argument("--anchor", default=None, metavar="X,Y,Z",
                   help="relative mapping: where the first hand pose puts the TCP, metres in the robot's "
                        "world (default: the arm's rest TCP pose)")
    p.add_argument("--calib", default=None, metavar="FILE",
                   help="glove camera calibration (default: calibration.yaml beside/inside the input)")
    p.add_argument("--hand", default=None, metavar="FILE",
                   help="hand model TOML (default: hand.toml beside/inside the input, else packaged)")
    p.add_argument("--out", default="live-out", metavar="DIR", help="output folder (default live-out)")
    p.add_argument("--view", action="store_true", help="serve a live meshcat view on 127.0.0.1")
    p.add_argument("--port", type=int, default=None, help="web port of --view (default: a free one)")
    p.add_argument("--robot", default="panda")
    p.add_argument("--solver", default="osqp")
    p.add_argument("--rate", type=float, default=100.0, metavar="HZ", help="control rate (default 100)")
    p.add_argument("--fps", type=float, default=None, help="frame rate of an image folder (default 30)")
    p.add_argument("--timeout", type=float, default=3.0, metavar="S",
                   help="end when the source delivers no frame for S seconds (default 3; the arm holds "
                        "after 0.25 s)")
    p.add_argument("--tracker-delay-ms", type=float, default=0.0, metavar="MS",
                   help="slow the tracker to MS milliseconds a frame (to test frame dropping)")
    p.add_argument("--no-spin", action="store_true",
                   help="let the tracker's process sleep between frames (default: it polls for them, "
                        "keeping a core busy for about 1 ms less latency a frame)")
    p.set_defaults(func=run)


def _source(args):
    if (args.input is None) == (args.camera is None):
        raise UsageError("give either a video file or image folder, or --camera N (one of them)")
    if args.camera is not None and args.camera < 0:
        raise UsageError(f"--camera {args.camera}: a camera index is 0 or more")
    if args.input is not None and not Path(args.input).exists():
        raise UsageError(f"{args.input}: no such video file or image folder")
    calib = args.calib or beside(None if args.input is None else Path(args.input), "calibration.yaml")
    if calib is None:
        raise UsageError("no calibration given and no calibration.yaml beside the input; pass --calib FILE "
                         "(the glove camera's calibration)")
    hand = args.hand or beside(None if args.input is None else Path(args.input), "hand.toml")
    return (args.camera if args.camera is not None else args.input), calib, hand


def run(args) -> int:
    from handposture.camera import load_calibration
    from handposture.model import load_hand_model
    from handposture.tracker import HandTracker
    from robots.arm import load_arm
    from robots.scene import default_scene

    from ..live.outputs import check_out_folder
    from ..live.session import LiveSession
    from ..teleop.clutch import anchor_pose
    from ..teleop.mapping import load_setup

    source, calib, hand = _source(args)
    check_out_folder(args.out)
    camera = load_calibration(calib)
    model = load_hand_model(hand)
    arm = load_arm(args.robot)
    point_set = arm.point_set(args.features).name
    anchor = anchor_pose(arm, args.anchor) if args.mapping == "relative" else None
    session = LiveSession(arm=arm, scene=default_scene(args.robot), point_set=point_set, model=model,
                          setup=load_setup(args.setup), camera=camera, solver=args.solver,
                          rate_hz=args.rate, timeout_s=args.timeout,
                          tracker_delay_s=args.tracker_delay_ms / 1000.0, mapping=args.mapping,
                          anchor=anchor, tracker_spin=not args.no_spin)
    capture = session.open(source, realtime=args.realtime, fps=args.fps)
    tracker = HandTracker(model, camera)
    say = lambda message: print(f"live: {message}", file=sys.stderr, flush=True)  # noqa: E731
    running = (f"running on {capture.reader.name} ({'real time' if capture.realtime else 'as fast as taken'})"
               "; Ctrl-C stops the arm and writes the outputs")
    if args.view:
        from ..viewer.server import MeshcatServer

        with MeshcatServer(port=args.port) as server:
            say(f"meshcat view at {server.web_url}")
            say(running)
            result = session.run(capture, tracker, progress=say, vis=server.visualizer())
    else:
        say(running)
        result = session.run(capture, tracker, progress=say)
    summary = session.summary(result, str(source), args.realtime)
    session.write(result, summary, args.out)
    say(f"{result.end_reason}; the arm is stopped")
    print(f"live: {summary['describe']}")
    print(f"wrote {args.out}/track.jsonl, {'log.npz, ' if result.log is not None else ''}summary.json")
    return 0
