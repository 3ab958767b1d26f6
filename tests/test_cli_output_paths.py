"""An output file path that is a folder is refused before the work, with one clear line and exit 2."""

from __future__ import annotations

import shutil
import time

import pytest

from servo.cli import main


def _refused_at_once(capsys, argv, option, path):
    start = time.monotonic()
    assert main(argv) == 2
    assert time.monotonic() - start < 5  # before the work (a bench or a sweep takes far longer)
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith(f"handservo {argv[0]}: error: {option} {path}: is a folder"), err


def test_track_out_a_folder(tmp_path, data_dir, capsys):
    src = data_dir / "sample_wave"
    shutil.copy(src / "calibration.yaml", tmp_path / "calibration.yaml")
    shutil.copy(src / "glove.mp4", tmp_path / "glove.mp4")
    argv = ["track", str(tmp_path / "glove.mp4"), "--out", str(tmp_path)]
    _refused_at_once(capsys, argv, "--out", tmp_path)


def test_view_html_a_folder(tmp_path, data_dir, capsys):
    _refused_at_once(capsys, ["view", str(data_dir / "sample_wave" / "truth.jsonl"), "--html", str(tmp_path)],
                     "--html", tmp_path)


@pytest.mark.parametrize("argv", [["trials", "--n", "50", "--no-results"], ["bench", "--quick"]])
def test_json_a_folder(argv, tmp_path, capsys):
    _refused_at_once(capsys, argv + ["--json", str(tmp_path)], "--json", tmp_path)


def test_trials_results_a_folder(tmp_path, capsys):
    _refused_at_once(capsys, ["trials", "--n", "50", "--results", str(tmp_path)], "--results", tmp_path)


def test_bench_plots_checked_before_the_work_and_made_when_missing(tmp_path, capsys):
    """``--plots`` in a folder that does not exist is refused at once (it used to fail after the whole
    bench had run); a missing plots folder whose parent exists is made."""
    start = time.monotonic()
    missing = tmp_path / "no" / "plots"
    assert main(["bench", "--quick", "--plots", str(missing)]) == 2
    assert time.monotonic() - start < 5
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--plots" in err[0] and "does not exist" in err[0], err
    plots = tmp_path / "plots"
    assert main(["bench", "--only", "servo", "--quick", "--plots", str(plots)]) == 0
    assert plots.is_dir()
