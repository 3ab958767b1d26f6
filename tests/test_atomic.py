"""Atomic outputs (issue 14): the user's normal file mode, long names, no temporary names in errors."""

from __future__ import annotations

import errno
import os
import stat

import pytest

from handposture.atomic import atomic_open, atomic_path, make_temp_folder
from servo.cli import main


@pytest.fixture
def umask_027():
    old = os.umask(0o027)
    yield 0o027
    os.umask(old)


def _mode(path) -> int:
    return stat.S_IMODE(os.stat(path).st_mode)


def test_new_file_gets_0666_minus_umask(tmp_path, umask_027):
    with atomic_open(tmp_path / "out.json") as handle:
        handle.write("{}")
    assert _mode(tmp_path / "out.json") == 0o640  # not mkstemp's 0600


def test_replacing_a_file_keeps_its_mode(tmp_path):
    target = tmp_path / "out.txt"
    target.write_text("old")
    os.chmod(target, 0o644)
    with atomic_open(target) as handle:
        handle.write("new")
    assert target.read_text() == "new" and _mode(target) == 0o644


def test_temp_folder_gets_0777_minus_umask(tmp_path, umask_027):
    folder = make_temp_folder(tmp_path / "seq")
    assert _mode(folder) == 0o750 and folder.parent == tmp_path and folder.name.startswith(".seq.")


@pytest.mark.parametrize("length", [240, 250, 255])
def test_long_legal_names_can_be_written(tmp_path, length):
    name = "n" * (length - 5) + ".json"
    with atomic_open(tmp_path / name) as handle:
        handle.write("{}")
    assert [p.name for p in tmp_path.iterdir()] == [name]


def test_errors_name_the_target_not_the_temporary_file(tmp_path):
    target = tmp_path / "result.npz"
    with pytest.raises(OSError) as info, atomic_path(target) as tmp:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(tmp))
    assert str(target) in str(info.value) and ".tmp" not in str(info.value)
    assert list(tmp_path.iterdir()) == []


def test_render_folder_and_files_have_the_usual_modes(tmp_path, umask_027):
    out = tmp_path / ("s" * 250)
    assert main(["render", str(out), "--frames", "2", "--clean"]) == 0
    assert _mode(out) == 0o750 and _mode(out / "frames") == 0o750
    for name in ("truth.jsonl", "calibration.yaml", "hand.toml", "glove.mp4", "frames/frame_000000.png"):
        assert _mode(out / name) == 0o640, name
    assert [p.name for p in tmp_path.iterdir()] == [out.name]


def test_render_errors_name_the_output_folder_not_the_temporary_one(tmp_path, monkeypatch, capsys):
    import handposture.video as video

    def full_disk(self, *args, **kwargs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(self))

    monkeypatch.setattr(video.Path, "write_text", full_disk)
    out = tmp_path / "seq"
    assert main(["render", str(out), "--frames", "2", "--clean"]) == 2
    err = capsys.readouterr().err
    assert f"{out}/hand.toml" in err and ".tmp" not in err
    assert list(tmp_path.iterdir()) == []
