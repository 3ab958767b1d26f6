"""Issue 14: bad inputs to the command line exit 2 with one clear line, never a traceback or exit 0."""

from __future__ import annotations

import json

import pytest

from servo.cli import main


def _sample_lines(data_dir, count=4):
    text = (data_dir / "sample_wave" / "truth.jsonl").read_text()
    return [json.loads(line) for line in text.splitlines()[:count]]


def _write(path, objects, encoding="utf-8"):
    path.write_text("".join(json.dumps(o) + "\n" for o in objects), encoding=encoding)
    return path


def _one_error_line(capsys, *words):
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    for word in words:
        assert word in lines[0]
    return lines[0]


def test_servo_on_a_utf16_track_exits_2(tmp_path, data_dir, capsys):
    track = _write(tmp_path / "t.jsonl", _sample_lines(data_dir), encoding="utf-16")
    assert main(["servo", str(track), "--out", str(tmp_path / "out")]) == 2
    _one_error_line(capsys, "t.jsonl:1", "not UTF-8")
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("where", ["wrist", "tip"])
def test_view_html_on_a_non_finite_track_exits_2(tmp_path, data_dir, capsys, where):
    lines = _sample_lines(data_dir)
    if where == "wrist":
        lines[2]["wrist"]["t"][1] = float("nan")
    else:
        lines[2]["points"]["thumb"][3][0] = float("inf")
    track = _write(tmp_path / "t.jsonl", lines)
    page = tmp_path / "page.html"
    assert main(["view", str(track), "--html", str(page)]) == 2
    _one_error_line(capsys, "t.jsonl:3", "non-finite")
    assert not page.exists()


def test_servo_refuses_a_string_ok(tmp_path, data_dir, capsys):
    lines = _sample_lines(data_dir)
    lines[1]["ok"] = "false"
    track = _write(tmp_path / "t.jsonl", lines)
    assert main(["servo", str(track), "--out", str(tmp_path / "out")]) == 2
    _one_error_line(capsys, "t.jsonl:2", "'ok'", "true or false")


@pytest.mark.parametrize("scheduler, words", [
    ("notanaddress", "not an address"),
    ("http://127.0.0.1:1", "'http' is not a Dask scheduler scheme"),
    ("tcp://127.0.0.1:99999", "port number"),
    ("tcp://:8786", "host"),
])
def test_trials_refuses_a_bad_scheduler_address(scheduler, words, capsys):
    pytest.importorskip("dask.distributed")
    assert main(["trials", "--n", "1", "--scheduler", scheduler]) == 2
    _one_error_line(capsys, "--scheduler", words)


def test_trials_refuses_a_feature_set_given_twice(capsys):
    assert main(["trials", "--n", "1", "--features", "2,2"]) == 2
    _one_error_line(capsys, "--features 2,2", "more than once")
    assert main(["compare", "--n", "1", "--features", "3, 2,3", "--out", "unused"]) == 2
    _one_error_line(capsys, "point set 3")


@pytest.mark.parametrize("trials", ["0", "-1"])
def test_demo_refuses_no_or_negative_trials(tmp_path, capsys, trials):
    out = tmp_path / "demo"
    assert main(["demo", "--trials", trials, "--out", str(out)]) == 2
    _one_error_line(capsys, "--trials", "at least 1")
    assert not out.exists()


@pytest.mark.parametrize("args, words", [
    (["--seed", "-1"], "--seed: must be a non-negative integer"),
    (["--frames", "1000000000"], "more than the 36000-frame limit"),
    (["--frames", "5", "--max-frames", "4"], "more than the 4-frame limit"),
    (["--fps", "0"], "--fps"),
    (["--fps", "inf"], "--fps"),
])
def test_render_refuses_up_front(tmp_path, capsys, args, words):
    out = tmp_path / "seq"
    assert main(["render", str(out)] + args) == 2
    _one_error_line(capsys, words)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("fps", ["0", "-5"])
def test_track_refuses_a_zero_or_negative_fps(tmp_path, data_dir, capsys, fps):
    """Issue 14: --fps 0 became 30 silently while --fps -5 was refused."""
    sample = data_dir / "sample_wave"
    out = tmp_path / "t.jsonl"
    assert main(["track", str(sample / "glove.mp4"), "--calib", str(sample / "calibration.yaml"),
                 "--out", str(out), "--fps", fps]) == 2
    _one_error_line(capsys, "frame rate must be a positive number", f"got {fps}")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("kind, words", [("jump", "more than the 3600 s limit"),
                                         ("milliseconds", "look like milliseconds")])
def test_servo_refuses_a_track_with_absurd_timing(tmp_path, data_dir, capsys, kind, words):
    """Issue 14: a +1e6 s jump grew servo to 24 GB; times in milliseconds ran 1000x longer."""
    lines = _sample_lines(data_dir, count=60)
    for i, line in enumerate(lines):
        if kind == "milliseconds":
            line["time"] *= 1000.0
        elif i >= 45:
            line["time"] += 1e6
    track = _write(tmp_path / "t.jsonl", lines)
    assert main(["servo", str(track), "--out", str(tmp_path / "out")]) == 2
    _one_error_line(capsys, words, "--allow-long-track")
    assert not (tmp_path / "out").exists()


def test_track_colour_errors_name_the_hand_file(tmp_path, data_dir, capsys):
    from handposture.video import read_hand_text

    hand = tmp_path / "hand.toml"
    text = read_hand_text(None)
    assert "tip_color = [30, 200, 60]" in text
    hand.write_text(text.replace("tip_color = [30, 200, 60]", "tip_color = [250, 140, 5]"))
    sample = data_dir / "sample_wave"
    assert main(["track", str(sample / "glove.mp4"), "--calib", str(sample / "calibration.yaml"),
                 "--hand", str(hand), "--out", str(tmp_path / "t.jsonl")]) == 2
    _one_error_line(capsys, f"{hand}: ", "fingers.ring.tip_color")
    assert not (tmp_path / "t.jsonl").exists()
