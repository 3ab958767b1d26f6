"""`handservo track`: output format, streaming atomic output, clear errors on bad input."""

import json
import shutil

import cv2
import numpy as np
import pytest

from servo.cli import main


@pytest.fixture()
def folder(tmp_path, data_dir):
    src = data_dir / "sample_wave"
    cap = cv2.VideoCapture(str(src / "glove.mp4"))
    frames = tmp_path / "frames"
    frames.mkdir()
    for i in range(6):
        cv2.imwrite(str(frames / f"f{i:03d}.png"), cap.read()[1])
    (frames / "f002.png").write_bytes(b"not a png")  # one corrupt frame
    shutil.copy(src / "calibration.yaml", tmp_path / "calibration.yaml")
    return frames


def test_track_folder_with_corrupt_frame(folder, tmp_path, capsys):
    out = tmp_path / "track.jsonl"
    assert main(["track", str(folder), "--calib", str(tmp_path / "calibration.yaml"), "--out", str(out)]) == 0
    lines = [json.loads(x) for x in out.read_text().splitlines()]
    assert [x["frame"] for x in lines] == list(range(6))
    assert lines[2]["ok"] is False and "decode" in lines[2]["reason"]
    assert sum(x["ok"] for x in lines) >= 4
    good = next(x for x in lines if x["ok"])
    assert set(good["points"]) == {"thumb", "index", "middle", "ring", "little"}
    assert len(good["angles_deg"]["index"]) == 4 and len(good["cues"]["palm"]) == 3


def test_bad_inputs_clear_errors(tmp_path, folder, capsys):
    out = tmp_path / "t.jsonl"
    calib = tmp_path / "calibration.yaml"
    # Unreadable video.
    bad = tmp_path / "bad.mp4"
    bad.write_bytes(b"garbage")
    assert main(["track", str(bad), "--calib", str(calib), "--out", str(out)]) == 2
    assert "cannot open" in capsys.readouterr().err
    # Empty folder.
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["track", str(empty), "--calib", str(calib), "--out", str(out)]) == 2
    assert "no PNG or JPEG" in capsys.readouterr().err
    # Calibration size mismatch.
    fs = cv2.FileStorage(str(tmp_path / "small.yaml"), cv2.FILE_STORAGE_WRITE)
    fs.write("image_width", 320)
    fs.write("image_height", 240)
    fs.write("camera_matrix", np.array([[400.0, 0, 160], [0, 400, 120], [0, 0, 1]]))
    fs.release()
    assert main(["track", str(folder), "--calib", str(tmp_path / "small.yaml"), "--out", str(out)]) == 2
    assert "320x240" in capsys.readouterr().err
    # Hand file with wrong colours (two tips the same orange).
    from importlib import resources

    text = resources.files("handposture").joinpath("data/hand_default.toml").read_text()
    hand = tmp_path / "hand.toml"
    hand.write_text(text.replace("tip_color = [30, 200, 60]", "tip_color = [255, 140, 0]"))
    assert main(["track", str(folder), "--calib", str(calib), "--hand", str(hand), "--out", str(out)]) == 2
    assert "tip_color" in capsys.readouterr().err
    assert not out.exists()  # nothing half-written
    assert not list(tmp_path.glob(".t.jsonl.*"))


def _corrupt_mp4(data_dir, tmp_path, frames=55):
    """The sample wave's first frames as an MP4 with a stretch of its bytes overwritten: a dozen or so
    frames in the middle that FFmpeg cannot decode, then good ones."""
    src = data_dir / "sample_wave"
    cap = cv2.VideoCapture(str(src / "glove.mp4"))
    images = [cap.read()[1] for _ in range(frames)]
    video = tmp_path / "corrupt.mp4"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"mp4v"), 30.0, (640, 480))
    for image in images:
        writer.write(image)
    writer.release()
    data = bytearray(video.read_bytes())
    a, b = int(0.3 * len(data)), int(0.55 * len(data))
    data[a:b] = np.random.default_rng(1).integers(0, 256, b - a, dtype=np.uint8).tobytes()
    video.write_bytes(bytes(data))
    shutil.copy(src / "calibration.yaml", tmp_path / "calibration.yaml")
    return video


def test_a_corrupt_stretch_of_a_video_is_reported_and_read_past(data_dir, tmp_path, capfd):
    video = _corrupt_mp4(data_dir, tmp_path)
    out = tmp_path / "track.jsonl"
    assert main(["track", str(video), "--out", str(out)]) == 0
    lines = [json.loads(x) for x in out.read_text().splitlines()]
    assert [x["frame"] for x in lines] == list(range(55))  # nothing after the stretch is lost
    bad = [x["frame"] for x in lines if not x["ok"] and "could not be decoded" in x.get("reason", "")]
    assert len(bad) > 5 and bad == list(range(bad[0], bad[0] + len(bad)))
    assert sum(x["ok"] for x in lines if x["frame"] > bad[-1]) >= 10
    captured = capfd.readouterr()
    assert f"{len(bad)} could not be decoded" in captured.out
    warning = (f"handservo track: warning: {len(bad)} frames of {video} could not be decoded; they are "
               "in the track as ok: false with the reason")
    assert captured.err.count(warning) == 1, captured.err


def test_ffmpeg_adds_no_stderr_lines(data_dir, tmp_path):
    import os
    import subprocess
    import sys

    video = _corrupt_mp4(data_dir, tmp_path)
    env = {k: v for k, v in os.environ.items() if not k.startswith("OPENCV_")}
    run = subprocess.run([sys.executable, "-m", "servo.cli", "track", str(video), "--out",
                          str(tmp_path / "t.jsonl")], capture_output=True, text=True, env=env, timeout=120)
    assert run.returncode == 0, run.stderr
    # Only the project's warning, none of FFmpeg's ("[mpeg4 @ 0x...] header damaged").
    lines = [line for line in run.stderr.splitlines() if line.strip()]
    import re

    assert len(lines) == 1 and re.match(r"handservo track: warning: \d+ frames", lines[0]), run.stderr


def test_reading_stops_after_too_many_undecodable_frames_and_says_so(data_dir, tmp_path, monkeypatch):
    from handposture import frames

    monkeypatch.setattr(frames, "MAX_DECODE_FAILURES", 4)
    source = frames.open_frames(_corrupt_mp4(data_dir, tmp_path))
    items = list(source)
    assert source.stopped_early and "no frame could be decoded from frame" in source.stopped_early
    assert source.undecodable == 4 and [f.index for f in items] == list(range(len(items)))


def test_a_render_output_folder_is_tracked_as_it_is(tmp_path, capsys):
    """``handservo track OUT`` on ``handservo render OUT``: its frames/ with its calibration and hand,
    the same track as naming frames/ and the files one by one."""
    out = tmp_path / "seq"
    assert main(["render", "--kind", "pinch", "--frames", "6", str(out)]) == 0
    assert main(["track", str(out), "--out", str(tmp_path / "a.jsonl")]) == 0
    assert main(["track", str(out / "frames"), "--calib", str(out / "calibration.yaml"), "--hand",
                 str(out / "hand.toml"), "--out", str(tmp_path / "b.jsonl")]) == 0
    a = (tmp_path / "a.jsonl").read_text()
    assert a == (tmp_path / "b.jsonl").read_text() and len(a.splitlines()) == 6
    assert "6 of 6 frames tracked" in capsys.readouterr().out
