"""The clutched mapping: the first tracked sample lands on the anchor, the hand's displacements and
turns since then are kept; and `handservo servo` runs with the defaults on a recording whose glove
camera the setup does not know, which the absolute mapping cannot reach."""

from __future__ import annotations

import json

import numpy as np
import pytest

from handposture.sequences import rotation_from_vector
from servo.cli import main
from servo.errors import DesiredTrajectoryError
from servo.teleop.clutch import clutch_index, clutched
from servo.teleop.desired import DesiredTrajectory


def _trajectory(rng, n=6, first="bridged"):
    R = np.array([rotation_from_vector(rng.normal(size=3)) for _ in range(n)])
    sources = (first,) + ("tracked",) * (n - 1)
    return DesiredTrajectory(np.arange(n) * 0.1, rng.normal(size=(n, 3)), R, np.full(n, 0.05), sources)


def test_clutch_ties_the_first_tracked_sample_to_the_anchor():
    rng = np.random.default_rng(2)
    d = _trajectory(rng)
    A = np.eye(4)
    A[:3, :3] = rotation_from_vector(np.array([0.3, -0.2, 1.0]))
    A[:3, 3] = [0.5, 0.1, 0.3]
    c = clutched(d, A)
    k = clutch_index(d)
    assert k == 1
    np.testing.assert_allclose(c.positions_m[k], A[:3, 3], atol=1e-12)
    np.testing.assert_allclose(c.rotations[k], A[:3, :3], atol=1e-12)
    # Displacements and relative rotations (in the world frame) between any two samples are kept.
    np.testing.assert_allclose(c.positions_m[4] - c.positions_m[2], d.positions_m[4] - d.positions_m[2])
    np.testing.assert_allclose(c.rotations[4] @ c.rotations[2].T, d.rotations[4] @ d.rotations[2].T,
                               atol=1e-12)
    assert c.sources == d.sources and np.array_equal(c.apertures_m, d.apertures_m)
    with pytest.raises(DesiredTrajectoryError):
        clutched(d, np.full((4, 4), np.nan))


@pytest.fixture(scope="module")
def far_track(tmp_path_factory, model):
    """A rendered pinch whose glove camera the setup does not describe (no camera_pose)."""
    from handposture.render import render_kind

    path = tmp_path_factory.mktemp("clutch") / "truth.jsonl"
    frames = [truth for _, truth in render_kind("pinch", 45, seed=3, model=model)]
    path.write_text("".join(json.dumps(f.to_json(model)) + "\n" for f in frames))
    return path


def test_servo_defaults_run_a_recording_the_absolute_mapping_cannot(far_track, tmp_path, capsys):
    assert main(["servo", str(far_track), "--mapping", "absolute", "--out", str(tmp_path / "a")]) == 2
    assert "cannot reach" in capsys.readouterr().err
    assert main(["servo", str(far_track), "--out", str(tmp_path / "r")]) == 0
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert summary["joint_limit_violations"] == 0 and summary["fov_violations"] == 0
    assert summary["feature_error_px_rms"] < 5.0


def test_bad_anchor_is_refused(far_track, tmp_path, capsys):
    assert main(["servo", str(far_track), "--anchor", "1,2", "--out", str(tmp_path / "x")]) == 2
    assert "--anchor" in capsys.readouterr().err


def test_servo_takes_the_camera_imperfections(far_track, tmp_path, capsys):
    out = tmp_path / "noisy"
    assert main(["servo", str(far_track), "--noise-px", "1.0", "--drops", "0.1", "--latency-s", "0.04",
                 "--depth-error", "0.2", "--out", str(out)]) == 0
    assert "1 px noise, 10% frame drops, 40 ms latency" in capsys.readouterr().out
    assert main(["servo", str(far_track), "--drops", "1.5", "--out", str(tmp_path / "bad")]) == 2
    assert "--drops" in capsys.readouterr().err
