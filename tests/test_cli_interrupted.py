"""SIGTERM mid-run: multi-file outputs are swapped in as a whole (the old set or the new, never a mix; a
new folder does not appear) and no hidden temporary is left behind."""

from __future__ import annotations

import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest


def _terminated_when(argv, folder: Path, appears, cwd=None, timeout_s=60.0) -> subprocess.CompletedProcess:
    """Run ``handservo argv``, SIGTERM it as soon as ``appears(folder)`` is true; return the result."""
    proc = subprocess.Popen([sys.executable, "-m", "servo.cli", *argv], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=cwd)
    deadline = time.monotonic() + timeout_s
    try:
        while proc.poll() is None and time.monotonic() < deadline and not appears(folder):
            time.sleep(0.01)
        assert proc.poll() is None, "the run ended before it could be interrupted"
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    return subprocess.CompletedProcess(argv, proc.returncode, out, err)


def _hidden(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))


def _temp_with_files(prefix: str, count: int = 1):
    def appears(folder: Path) -> bool:
        for p in folder.iterdir():
            if p.name.startswith(prefix) and p.is_dir() and sum(1 for _ in p.iterdir()) >= count:
                return True
        return False

    return appears


@pytest.mark.parametrize("existing", [False, True])
def test_compare_interrupted_leaves_the_old_report_or_nothing(tmp_path, existing):
    out = tmp_path / "cmp"
    if existing:
        out.mkdir()
        (out / "report.json").write_text("{}\n")
        (out / "report.md").write_text("old\n")
    argv = ["compare", "--n", "30", "--vision", "truth", "--no-ablation", "--out", str(out)]
    run = _terminated_when(argv, tmp_path, lambda f: any(p.name.startswith(".cmp.") for p in f.iterdir()))
    assert run.returncode == 143, run.stderr
    assert _hidden(tmp_path) == []
    if existing:
        assert sorted(p.name for p in out.iterdir()) == ["report.json", "report.md"]
        assert (out / "report.md").read_text() == "old\n"
    else:
        assert not out.exists()


def test_track_and_render_terminated_leave_no_temporaries(tmp_path, data_dir):
    run = _terminated_when(["render", str(tmp_path / "seq"), "--kind", "wave", "--frames", "600"], tmp_path,
                           lambda f: any(p.name.startswith(".seq.") and (p / "frames").is_dir()
                                         and any((p / "frames").iterdir()) for p in f.iterdir()))
    assert run.returncode == 143, run.stderr
    assert list(tmp_path.iterdir()) == []
    src = data_dir / "sample_wave"
    for name in ("glove.mp4", "calibration.yaml", "hand.toml"):
        shutil.copy(src / name, tmp_path / name)
    argv = ["track", str(tmp_path / "glove.mp4"), "--out", str(tmp_path / "t.jsonl")]
    run = _terminated_when(argv, tmp_path, lambda f: any(
        p.name.startswith(".t.jsonl.") and p.stat().st_size > 0 for p in f.iterdir()))
    assert run.returncode == 143, run.stderr
    assert _hidden(tmp_path) == [] and not (tmp_path / "t.jsonl").exists()
