"""``handservo live``: a recorded pinch played in real time, a slow tracker, a source that stops,
SIGINT, a camera that does not open."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from handposture.camera import load_calibration
from handposture.model import load_hand_model
from handposture.render import render_sequence
from handposture.track import load_track
from handposture.tracker import HandTracker
from handposture.video import read_hand_text, write_sequence_folder
from robots.arm import load_arm
from robots.scene import default_scene
from servo.cli import main
from servo.experiments.trial_config import TrialConfig
from servo.experiments.trials import trial_grasp
from servo.live.session import LiveSession
from servo.live.source import FolderReader
from servo.teleop.demonstration import DemonstrationPlan, make_demonstration
from servo.teleop.mapping import load_setup

PLAN = DemonstrationPlan(reach_s=0.8, pause_s=0.2, close_s=0.3, hold_s=0.2)


@pytest.fixture(scope="module")
def sample(tmp_path_factory) -> Path:
    """A short rendered pinch demonstration (the trials' glove camera), 45 frames at 30 fps: the
    planned operator and an unturned object, so the hand is tracked from its first frame."""
    config = TrialConfig(operator=None, object_yaw_deg=(0.0, 0.0))
    model = load_hand_model()
    rng, _obj, G, aperture = trial_grasp(0, config)
    demo = make_demonstration(model, config.glove_camera, load_setup(None), G, aperture, rng, PLAN)
    frames = render_sequence(demo.sequence, model, config.glove_camera, config.render_options, 0)
    out = tmp_path_factory.mktemp("live") / "pinch"
    write_sequence_folder(out, frames, config.glove_camera, model, read_hand_text(None), fps=PLAN.fps)
    return out


def _session(sample: Path, **kw) -> LiveSession:
    arm = load_arm("panda")
    return LiveSession(arm, default_scene("panda"), "3", load_hand_model(sample / "hand.toml"),
                       load_setup(None), load_calibration(sample / "calibration.yaml"), **kw)


def _tracker(session: LiveSession) -> HandTracker:
    return HandTracker(session.model, session.camera)


def test_realtime_sample_runs_end_to_end(sample, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["live", str(sample), "--realtime", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["end_reason"] == "end of the video"
    # A loaded machine may drop a frame or two (newest frame only); none is lost otherwise.
    assert summary["frames"] + summary["frames_dropped"] == summary["frames_published"] == 45
    assert summary["frames_dropped"] <= 5 and summary["ok_frames"] >= 0.85 * summary["frames"]
    assert summary["latency_ms"]["n"] >= 35 and summary["latency_ms"]["p50"] < 100   # loose: shared machine
    assert summary["control_steps"] >= 120          # 1.5 s at 100 Hz
    assert summary["servo"]["fov_violations"] == 0 and summary["servo"]["joint_limit_violations"] == 0
    assert len(load_track(out / "track.jsonl")) == summary["frames"]
    log = np.load(out / "log.npz")
    assert log["q"].shape[1] == 7 and np.all(np.diff(log["time_s"]) > 0)
    assert "latency p50" in capsys.readouterr().out


def test_slow_tracker_drops_frames_and_keeps_latency_bounded(sample):
    session = _session(sample, tracker_delay_s=0.05)
    result = session.run(session.open(sample, realtime=True), _tracker(session))
    m = result.measures
    assert m["frames_dropped"] >= 10                       # 30 fps in, at most 20 taken a second
    assert m["frames_taken"] + m["frames_dropped"] == m["frames_published"]
    assert m["tracker_ms"]["p50"] >= 49
    # Newest frame only: a frame waits at most one tracker time before it is taken, then is tracked
    # (50 ms), then waits at most a control period (a queue would grow by 17 ms a frame: > 0.5 s).
    assert m["latency_ms"]["max"] < 50 + 50 + 10 + 90


class StoppingReader(FolderReader):
    """A folder whose reads fail after ``n`` frames (an unplugged camera)."""

    paced = False

    def __init__(self, path, n):
        super().__init__(path)
        self.n = n

    def read(self):
        if self._i >= self.n:
            return None, self._i / self.fps
        return super().read()


def test_source_that_stops_holds_the_arm_and_ends(sample, tmp_path):
    session = _session(sample, timeout_s=1.0)
    events = []
    start = time.perf_counter()
    # Not paced: every frame is taken (none dropped), then the reads fail.
    result = session.run(session.open(StoppingReader(sample / "frames", 20), realtime=False),
                         _tracker(session), progress=events.append)
    assert time.perf_counter() - start < 5
    assert "delivered no frame for 1 s" in result.end_reason
    assert result.hold_events == 1 and any("the arm holds" in e for e in events)
    log = result.log
    held = log.status == "held"
    assert held[-20:].all() and np.all(log.q_dot[held] == 0)
    assert np.allclose(log.q[-1], log.q[-20])               # standing still
    out = session.write(result, session.summary(result, "stopping", True), tmp_path / "out")
    assert {p.name for p in out.iterdir()} == {"track.jsonl", "log.npz", "summary.json"}
    assert len(load_track(out / "track.jsonl")) == 20


def _looped(sample: Path, folder: Path, times: int) -> Path:
    """``sample`` played ``times`` over: its files, and its frames linked again in sequence."""
    folder.mkdir()
    for p in sample.iterdir():
        if p.is_file() and p.suffix != ".mp4":
            shutil.copy(p, folder / p.name)
    frames = sorted((sample / "frames").iterdir())
    (folder / "frames").mkdir()
    for k in range(times * len(frames)):
        (folder / "frames" / f"frame_{k:06d}.png").symlink_to(frames[k % len(frames)])
    return folder


def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)


@pytest.mark.parametrize("inherited", ["default", "ignored"])
def test_sigint_writes_complete_outputs(sample, tmp_path, inherited):
    """Also when started with SIGINT ignored, as a shell without job control starts a background job."""
    # Six seconds of video: SIGINT comes long before its end, however loaded the machine.
    source = _looped(sample, tmp_path / "long", 4)
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "servo.cli", "live", str(source), "--realtime",
                             "--out", str(out)], stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                            env=dict(os.environ),
                            preexec_fn=_ignore_sigint if inherited == "ignored" else None)
    try:
        for line in proc.stderr:
            if "the arm follows the hand" in line:
                break
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=30)
    finally:
        proc.kill()
    assert proc.returncode == 0, stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] and summary["end_reason"] == "interrupted", (summary["end_reason"], stderr)
    assert 0 < summary["frames"] < 180
    assert len(load_track(out / "track.jsonl")) == summary["frames"]
    assert np.load(out / "log.npz")["time_s"].size == summary["control_steps"]
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


def test_camera_that_does_not_open_is_one_line_exit_2(sample):
    proc = subprocess.run([sys.executable, "-m", "servo.cli", "live", "--camera", "97",
                           "--calib", str(sample / "calibration.yaml")], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "camera 97 does not open" in lines[0], proc.stderr
    assert "Traceback" not in proc.stderr


def test_a_recording_from_any_glove_camera_drives_the_arm_through_the_clutch(data_dir, tmp_path, capsys):
    """By default the live loop ties the first tracked hand pose to the arm's rest TCP pose (as
    ``handservo servo`` does): a sample recorded with another camera runs; a bad anchor is one line."""
    video = data_dir / "sample_pinch" / "glove.mp4"
    out = tmp_path / "live"
    assert main(["live", str(video), "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["ok_frames"] > 0 and summary["control_steps"] > 0
    assert main(["live", str(video), "--anchor", "1,2", "--out", str(tmp_path / "bad")]) == 2
    assert "--anchor" in capsys.readouterr().err
