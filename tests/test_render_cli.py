"""``handservo render`` / ``handservo demo``: the folder written, and clean failures."""

import cv2
import numpy as np
import pytest

from handposture.camera import load_calibration
from handposture.model import load_hand_model
from handposture.render import RenderOptions, default_camera, render_sequence
from handposture.sequences import make_sequence
from handposture.track import load_track
from handposture.video import read_hand_text
from servo.cli import main


def leftovers(folder):
    return sorted(p.name for p in folder.iterdir())


def test_render_writes_the_whole_folder(tmp_path, model):
    out = tmp_path / "seq"
    assert main(["render", str(out), "--kind", "pinch", "--frames", "4", "--seed", "3", "--clean"]) == 0
    assert leftovers(tmp_path) == ["seq"]  # no temporary folder left
    assert leftovers(out) == ["calibration.yaml", "frames", "glove.mp4", "hand.toml", "truth.jsonl"]
    pngs = sorted((out / "frames").glob("*.png"))
    assert len(pngs) == 4
    track = load_track(out / "truth.jsonl")
    assert [f.frame for f in track] == [0, 1, 2, 3]
    camera = load_calibration(out / "calibration.yaml")
    ref = default_camera()
    assert np.allclose(camera.camera_matrix, ref.camera_matrix)
    assert np.allclose(camera.distortion, ref.distortion)
    assert load_hand_model(out / "hand.toml").lengths_m == pytest.approx(model.lengths_m)
    # The PNGs are exactly the in-memory render of the same sequence and seed.
    seq = make_sequence("pinch", model, ref, 4, seed=3)
    for png, (image, truth), written in zip(pngs, render_sequence(seq, model, ref, RenderOptions.clean(),
                                                                  seed=3), track, strict=True):
        assert np.array_equal(cv2.imread(str(png)), image)
        assert np.allclose(written.tip_cues_px, truth.tip_cues_px)
        assert written.visible == pytest.approx(truth.visible, abs=1e-12)
    cap = cv2.VideoCapture(str(out / "glove.mp4"))
    count = 0
    while cap.read()[0]:
        count += 1
    assert count == 4


@pytest.mark.parametrize("args, words", [
    (["--kind", "salute"], "unknown kind 'salute'"),
    (["--frames", "0"], "--frames"),
    (["--fps", "-3"], "--fps"),
    (["--hand", "MISSING.toml"], "file not found"),
    (["--calib", "MISSING.yaml"], "file not found"),
])
def test_bad_arguments_exit_2_and_write_nothing(tmp_path, capsys, args, words):
    out = tmp_path / "seq"
    assert main(["render", str(out), "--frames", "3"] + args) == 2
    assert words in capsys.readouterr().err
    assert leftovers(tmp_path) == []


def test_bad_hand_and_calibration_files(tmp_path, capsys):
    bad_hand = tmp_path / "bad.toml"
    default_text = read_hand_text(None)
    assert "abduction = [-22.0, 0.0]" in default_text
    bad_hand.write_text(default_text.replace("abduction = [-22.0, 0.0]", "abduction = [0.0, -22.0]"))
    bad_calib = tmp_path / "bad.yaml"
    bad_calib.write_text("%YAML:1.0\n---\nimage_width: 640\n")
    cases = ((["--hand", str(bad_hand)], "fingers.index.abduction"),
             (["--calib", str(bad_calib)], "image_height"))
    for args, words in cases:
        assert main(["render", str(tmp_path / "seq"), "--frames", "2"] + args) == 2
        assert words in capsys.readouterr().err
    assert leftovers(tmp_path) == ["bad.toml", "bad.yaml"]


def test_existing_folder_is_kept_unless_overwrite(tmp_path, capsys):
    out = tmp_path / "seq"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    assert main(["render", str(out), "--frames", "2"]) == 2
    assert "already exists" in capsys.readouterr().err
    assert leftovers(out) == ["keep.txt"]
    assert main(["render", str(out), "--frames", "2", "--overwrite"]) == 0
    assert "keep.txt" not in leftovers(out) and "truth.jsonl" in leftovers(out)
    assert leftovers(tmp_path) == ["seq"]


def test_demo_renders_and_says_what_it_wrote(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out)]) == 0
    said = capsys.readouterr().out
    assert str(out / "glove") in said and "truth.jsonl" in said
    pngs = list((out / "glove" / "frames").glob("*.png"))
    assert len(load_track(out / "glove" / "truth.jsonl")) == len(pngs) > 0
    assert main(["demo", "--out", str(out)]) == 0  # runs again over its own output
