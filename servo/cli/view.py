"""``handservo view TRACK_OR_LOG``: inspect a posture track or a servo log in meshcat.

Live (default): starts a meshcat server on loopback, prints its address and serves until interrupted
(or for ``--seconds``). With ``--html FILE``: writes a self-contained page that plays the animation
offline (atomically), and exits.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import NamedTuple

from ..errors import UsageError
from ..outputs import check_output_file


def register(sub) -> None:
    p = sub.add_parser("view", help="show a posture track or a servo log in meshcat (live or as a page)",
                       description=__doc__)
    p.add_argument("input", metavar="TRACK_OR_LOG",
                   help="a posture track (.jsonl) or a servo log (.npz, servo.viewer.save_playback)")
    p.add_argument("--html", metavar="FILE", help="write a self-contained HTML page instead of serving")
    p.add_argument("--port", type=int, default=None,
                   help="web port of the live server on 127.0.0.1 (default: the first free from 7000)")
    p.add_argument("--host", default="127.0.0.1",
                   help="address the live server binds (default 127.0.0.1; another address exposes an "
                   "unauthenticated server to the network, with a warning)")
    p.add_argument("--truth", metavar="TRACK", help="ground-truth track drawn semi-transparent beside it")
    p.add_argument("--track", metavar="TRACK", help="with a servo log: the posture track that guided it")
    p.add_argument("--model", metavar="TOML",
                   help="hand model (default: hand.toml beside the track if there is one, else the built-in)")
    p.add_argument("--seconds", type=float, default=None,
                   help="live: stop serving after this many seconds (default: until Ctrl-C)")
    p.add_argument("--fps", type=float, default=30.0, help="animation keys per second (default 30)")
    p.set_defaults(func=run)


def _is_npz(path: Path) -> bool:
    try:
        with open(path, "rb") as handle:
            return handle.read(4) == b"PK\x03\x04"
    except OSError:
        return False


def _hand_model(args, track_path: Path):
    from handposture.model import load_hand_model

    if args.model:
        return load_hand_model(args.model)
    beside = track_path.parent / "hand.toml"
    return load_hand_model(beside if beside.is_file() else None)


class _Inputs(NamedTuple):
    """What the viewer shows: a servo log with its arm and scene, a posture track, a truth track."""

    playback: object | None
    track: list | None
    truth: list | None
    model: object | None
    arm: object | None
    scene: object | None
    transform: object | None


def run(args) -> int:
    path = Path(args.input)
    _check_options(args, path)
    inputs = _load_inputs(args, path)
    if args.html:
        from servo.viewer import write_page

        out = write_page(args.html, track=inputs.track, truth=inputs.truth, hand_model=inputs.model,
                         playback=inputs.playback, arm=inputs.arm, scene=inputs.scene,
                         transform_handcam_to_display=inputs.transform, title=f"handservo: {path.name}",
                         fps=args.fps)
        print(f"wrote {out}")
        return 0
    if args.host != "127.0.0.1":
        print(f"handservo view: warning: serving on {args.host}, not loopback: anyone who can reach it "
              "can see and change the scene", file=sys.stderr)
    _serve(args, path, inputs)
    return 0


def _check_options(args, path: Path) -> None:
    """Refuse a missing input, a bad port or duration, an unwritable page path."""
    if not path.exists():
        raise UsageError(f"{path}: no such file; pass a posture track (.jsonl) or a servo log (.npz)")
    if args.port is not None and not 0 < args.port < 65536:
        raise UsageError(f"--port {args.port}: not a TCP port; give a number between 1 and 65535")
    if args.seconds is not None and args.seconds < 0:
        raise UsageError("--seconds must not be negative")
    if args.html:
        check_output_file(args.html, "--html")


def _load_inputs(args, path: Path) -> _Inputs:
    """The servo log or posture track of ``path``, the ``--track`` and ``--truth`` beside it."""
    from servo.control.log_file import load_playback

    playback = track = truth = model = arm = scene = None
    if _is_npz(path):
        playback = load_playback(path)
        if args.track:
            track = _load_track(args.track)
            model = _hand_model(args, Path(args.track))
    else:
        if args.track:
            raise UsageError("--track goes with a servo log; the input is already a posture track")
        track = _load_track(path)
        model = _hand_model(args, path)
    if args.truth:
        truth = _load_track(args.truth)
        model = model or _hand_model(args, Path(args.truth))
    if playback is not None:
        from robots.arm import load_arm
        from robots.scene import default_scene

        arm, scene = load_arm(playback.robot), default_scene(playback.robot)
    transform = None
    if playback is not None and (track is not None or truth is not None):
        from servo.viewer.page import beside_scene

        transform = beside_scene(scene)
    return _Inputs(playback, track, truth, model, arm, scene, transform)


def _serve(args, path: Path, inputs: _Inputs) -> None:
    """Serve the inputs on a meshcat server until Ctrl-C, SIGTERM or ``--seconds``."""
    from servo.viewer import MeshcatServer
    from servo.viewer.animation import Inspection

    with MeshcatServer(port=args.port, host=args.host) as server:
        insp = Inspection(server.visualizer(), fps=args.fps)
        if inputs.track is not None:
            insp.add_track(inputs.track, inputs.model, transform_camera_to_display=inputs.transform)
        if inputs.truth is not None:
            insp.add_track(inputs.truth, inputs.model, truth=True,
                           transform_camera_to_display=inputs.transform)
        if inputs.playback is not None:
            insp.add_servo(inputs.playback, inputs.arm, inputs.scene)
        insp.finish(play=True)
        try:  # from the address on, Ctrl-C and SIGTERM end the serving normally
            print(f"meshcat viewer of {path.name}: {server.web_url}", flush=True)
            print("open it in a browser; Ctrl-C stops the server", file=sys.stderr, flush=True)
            _wait(server, args.seconds)
        except KeyboardInterrupt:
            pass
        if server.process.poll() is not None:
            raise UsageError("the meshcat server stopped unexpectedly; start 'handservo view' again")


def _wait(server, seconds: float | None) -> None:
    """Until the server stops, or for ``seconds`` (``None``: for ever)."""
    if seconds is None:
        while server.process.poll() is None:
            time.sleep(0.5)
        return
    end = time.monotonic() + seconds
    while time.monotonic() < end and server.process.poll() is None:
        time.sleep(min(0.2, max(0.0, end - time.monotonic())))


def _load_track(path):
    from handposture.track import load_track

    try:
        return load_track(path)
    except UnicodeDecodeError:
        raise UsageError(f"{path}: neither a posture track (JSON Lines text) "
                         "nor a servo log (.npz)") from None
