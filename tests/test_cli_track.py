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
