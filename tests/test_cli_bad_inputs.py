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
