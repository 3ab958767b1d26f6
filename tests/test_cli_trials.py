"""The trials, compare and servo commands: outputs written, bad input a clear message and exit 2."""

import json

import numpy as np
import pytest

from servo.cli import main


def test_compare_writes_the_report(tmp_path, capsys):
    out = tmp_path / "cmp"
    assert main(["compare", "--n", "2", "--vision", "truth", "--out", str(out)]) == 0
    report = json.loads((out / "report.json").read_text())
    for fs in ("2", "3"):
        figures = report["feature_sets"][fs]
        for key in ("success_rate", "feature_error_px_rms", "orientation_error_deg_rms",
                    "orientation_error_deg_max", "position_error_mm_rms", "joint_limit_violations",
                    "fov_violations", "step_time_us_median", "trials"):
            assert key in figures
        assert figures["trials"] == 2
    # The free rotation of the two-point set shows in the orientation error.
    assert report["feature_sets"]["2"]["orientation_error_deg_rms"] > \
        3 * report["feature_sets"]["3"]["orientation_error_deg_rms"]
    for name in ("report.md", "image_trajectories.png", "errors_over_time.png", "success_rate.png",
                 "step_times.png"):
        assert (out / name).stat().st_size > 500
    assert (out / report["pages"]["3"]).read_text().lstrip().startswith("<")
    assert "| success rate |" in (out / "report.md").read_text()


def test_trials_json_and_bad_options(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)  # the default results file
    path = tmp_path / "t.json"
    assert main(["trials", "--n", "1", "--features", "3", "--vision", "truth", "--json", str(path)]) == 0
    data = json.loads(path.read_text())
    assert len(data["trials"]) == 1 and data["trials"][0]["feature_set"] == "3"
    capsys.readouterr()
    assert main(["trials", "--n", "1", "--features", "5"]) == 2
    assert "no feature point set '5'" in capsys.readouterr().err
    assert main(["trials", "--n", "1", "--solver", "nosuch"]) == 2
    assert "nosuch" in capsys.readouterr().err
    assert main(["trials", "--n", "1", "--robot", "r2d2"]) == 2
    assert "r2d2" in capsys.readouterr().err
    assert main(["trials", "--n", "0"]) == 2
    bad = tmp_path / "setup.toml"
    bad.write_text("[mapping]\nscale = 0\n")
    assert main(["trials", "--n", "1", "--setup", str(bad)]) == 2
    assert "mapping.scale" in capsys.readouterr().err


def test_servo_on_a_track_and_bad_tracks(tmp_path, capsys, data_dir):
    front = tmp_path / "front.toml"
    front.write_text("[hand_camera]\nposition_m = [-0.5, 0.0, -0.4]\nlook_at_m = [0.0, 0.0, -0.4]\n"
                     "up = [0.0, 0.0, 1.0]\n")
    out = tmp_path / "sv"
    track = data_dir / "sample_pinch" / "truth.jsonl"
    assert main(["servo", str(track), "--setup", str(front), "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["frames"] == 90 and summary["fov_violations"] == 0
    from servo.control.log_file import load_playback

    playback = load_playback(out / "log.npz")
    assert playback.point_set == "3" and np.all(np.isfinite(playback.q))
    capsys.readouterr()
    broken = tmp_path / "broken.jsonl"
    broken.write_text(track.read_text().splitlines()[0] + "\n{not json\n")
    assert main(["servo", str(broken), "--out", str(tmp_path / "x")]) == 2
    assert "broken.jsonl:2" in capsys.readouterr().err
    none_ok = tmp_path / "none.jsonl"
    lines = [json.dumps({"frame": k, "time": k / 30, "ok": False, "reason": "no palm"}) for k in range(3)]
    none_ok.write_text("\n".join(lines) + "\n")
    assert main(["servo", str(none_ok), "--out", str(tmp_path / "y")]) == 2
    assert "no frame of the track has a usable hand posture" in capsys.readouterr().err
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()


@pytest.mark.parametrize("scheduler", ["tcp://127.0.0.1:1"])
def test_unreachable_scheduler_is_a_clear_error(scheduler, capsys):
    pytest.importorskip("dask.distributed")
    assert main(["trials", "--n", "1", "--vision", "truth", "--scheduler", scheduler]) == 2
    assert "cannot reach the Dask scheduler" in capsys.readouterr().err
