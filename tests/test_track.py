"""Posture tracks: the sample truth files read, round trip, and malformed lines are named."""

import json

import numpy as np
import pytest

from handposture.errors import TrackFileError
from handposture.track import TrackWriter, load_track


def test_sample_truth_reads_and_is_consistent_with_fk(model, data_dir):
    frames = load_track(data_dir / "sample_pinch" / "truth.jsonl")
    assert len(frames) == 90 and all(f.ok for f in frames)
    for f in frames[::15]:
        pts, markers = f.posture.points_camera(model)
        np.testing.assert_allclose(pts, f.points_camera_m, atol=1e-9)
        np.testing.assert_allclose(markers, f.markers_camera_m, atol=1e-9)


def test_round_trip_and_atomic_write(tmp_path, model, data_dir):
    frames = load_track(data_dir / "sample_wave" / "truth.jsonl")
    out = tmp_path / "t.jsonl"
    with TrackWriter(out, model) as w:
        for f in frames:
            w.write(f)
    back = load_track(out)
    assert [b.frame for b in back] == [f.frame for f in frames]
    np.testing.assert_allclose(back[7].points_camera_m, frames[7].points_camera_m)
    np.testing.assert_allclose(back[7].palm_cues_px, frames[7].palm_cues_px)
    assert back[7].occluded == frames[7].occluded
    # A failure inside the writer leaves nothing behind.
    out2 = tmp_path / "t2.jsonl"
    with pytest.raises(RuntimeError), TrackWriter(out2, model) as w:
        w.write(frames[0])
        raise RuntimeError("boom")
    assert not out2.exists() and list(tmp_path.iterdir()) == [out]


def test_malformed_lines_are_named(tmp_path):
    path = tmp_path / "bad.jsonl"
    path.write_text('{"frame": 0, "ok": false, "reason": "no palm"}\nnot json\n')
    with pytest.raises(TrackFileError, match=r"bad.jsonl:2: not valid JSON"):
        load_track(path)
    path.write_text(json.dumps({"frame": 0, "ok": True}) + "\n")
    with pytest.raises(TrackFileError, match=r":1: an ok frame has no"):
        load_track(path)
    path.write_text(json.dumps({"frame": 0, "ok": True, "wrist": {"R": [[1, 0], [0, 1]], "t": [0, 0, 0]},
                                "angles_deg": {}}) + "\n")
    with pytest.raises(TrackFileError, match=r":1: bad 'wrist'"):
        load_track(path)
    with pytest.raises(TrackFileError, match="not found"):
        load_track(tmp_path / "nothing.jsonl")
