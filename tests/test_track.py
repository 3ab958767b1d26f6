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


def _sample_lines(data_dir, count=3):
    return [json.loads(line) for line in (data_dir / "sample_wave" / "truth.jsonl").read_text().splitlines()
            [:count]]


def _write(path, objects):
    path.write_text("".join(json.dumps(o) + "\n" for o in objects))
    return path


@pytest.mark.parametrize("field, value, words", [
    ("ok", "false", "bad 'ok' field: expected true or false, got 'false'"),
    ("ok", 1, "bad 'ok' field"),
    ("time", "soon", "bad 'time' field"),
    ("time", float("inf"), "bad 'time' field"),
    ("frame", "2", "bad 'frame' field"),
])
def test_bad_frame_ok_and_time_fields_are_named(tmp_path, data_dir, field, value, words):
    """Issue 14: "ok": "false" counted as ok; a bad time was reported as a bad 'frame'/'ok' field."""
    lines = _sample_lines(data_dir)
    lines[1][field] = value
    with pytest.raises(TrackFileError, match=":2: ") as info:
        load_track(_write(tmp_path / "t.jsonl", lines))
    assert words in str(info.value)
    assert field != "time" or "'frame'" not in str(info.value)


@pytest.mark.parametrize("where", ["wrist.t", "points.index", "wrist.R", "angles_deg.ring", "palm_markers"])
def test_non_finite_poses_and_points_are_refused(tmp_path, data_dir, where):
    """Issue 14: one NaN in a wrist translation or one Infinity in a tip crashed view --html."""
    lines = _sample_lines(data_dir)
    target = {"wrist.t": lambda o: o["wrist"]["t"], "wrist.R": lambda o: o["wrist"]["R"][1],
              "points.index": lambda o: o["points"]["index"][3],
              "angles_deg.ring": lambda o: o["angles_deg"]["ring"],
              "palm_markers": lambda o: o["palm_markers"][2]}[where](lines[1])
    target[0] = float("nan") if where == "wrist.t" else float("inf")
    with pytest.raises(TrackFileError, match=rf"t.jsonl:2: '{where}' holds a non-finite number"):
        load_track(_write(tmp_path / "t.jsonl", lines))


def test_a_track_that_is_not_utf8_is_a_track_error(tmp_path, data_dir):
    """Issue 14: UnicodeDecodeError from read_track (handservo servo had a traceback)."""
    text = "".join(json.dumps(o) + "\n" for o in _sample_lines(data_dir))
    path = tmp_path / "utf16.jsonl"
    path.write_text(text, encoding="utf-16")
    with pytest.raises(TrackFileError, match=r"utf16.jsonl:1: not UTF-8 text"):
        load_track(path)
    path = tmp_path / "binary.jsonl"
    path.write_bytes(bytes(range(128, 256)) * 8)
    with pytest.raises(TrackFileError, match=r"binary.jsonl:1: not UTF-8"):
        load_track(path)


def test_tip_sigma_round_trips_and_is_checked(model, tmp_path):
    """The optional per-tip uncertainty (along, across the line of sight) survives the JSON round trip
    and a non-finite value is refused with its field named."""
    import json

    import numpy as np

    from handposture.posture import HandPosture, WristPose
    from handposture.track import TrackFileError, TrackFrame, load_track

    sigma = np.column_stack([np.linspace(0.002, 0.03, 5), np.full(5, 0.0004)])
    frame = TrackFrame(frame=0, time_s=0.0, ok=True,
                       posture=HandPosture(WristPose(np.eye(3), [0.0, 0.0, 0.5]), model.rest_rad),
                       tip_sigma_m=sigma)
    obj = frame.to_json(model)
    assert obj["tip_sigma_m"]["thumb"] == sigma[0].tolist()
    path = tmp_path / "t.jsonl"
    path.write_text(json.dumps(obj) + "\n")
    assert np.array_equal(load_track(path)[0].tip_sigma_m, sigma)
    obj["tip_sigma_m"]["index"] = [float("nan"), 0.001]
    path.write_text(json.dumps(obj) + "\n")
    with pytest.raises(TrackFileError, match="tip_sigma_m.index"):
        load_track(path)


def test_tip_mean_round_trips_and_is_checked(model, tmp_path):
    """The optional posterior means: computed fingers written, the others read back as NaN rows; a
    non-finite value or a value that is not an object is refused with the field named."""
    import json

    import numpy as np

    from handposture.posture import HandPosture, WristPose
    from handposture.track import TrackFileError, TrackFrame, load_track

    mean = np.full((5, 3), np.nan)
    mean[0] = [0.01, -0.02, 0.55]
    mean[3] = [0.03, 0.01, 0.6]
    frame = TrackFrame(frame=0, time_s=0.0, ok=True,
                       posture=HandPosture(WristPose(np.eye(3), [0.0, 0.0, 0.5]), model.rest_rad),
                       tip_mean_camera_m=mean)
    obj = frame.to_json(model)
    assert sorted(obj["tip_mean_m"]) == ["ring", "thumb"]
    path = tmp_path / "t.jsonl"
    path.write_text(json.dumps(obj) + "\n")
    back = load_track(path)[0].tip_mean_camera_m
    assert np.array_equal(np.isnan(back), np.isnan(mean)) and np.allclose(back[[0, 3]], mean[[0, 3]])
    for bad, field in (({"thumb": [0.0, float("nan"), 0.5]}, "tip_mean_m.thumb"), ([1, 2, 3], "tip_mean_m")):
        obj["tip_mean_m"] = bad
        path.write_text(json.dumps(obj) + "\n")
        with pytest.raises(TrackFileError, match=field):
            load_track(path)
