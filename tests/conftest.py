"""Fixtures. The hand-model spec files are kept in ``tests/data/spec`` (a copy of ``../shared/spec``,
checked against it when that is present), and when ``../shared/data`` is absent its sample sequences
are rendered once per session by the project's renderer into a folder of the same layout, so a bare
clone runs every test but those marked ``needs_shared(folder)`` (the comparison with ``../shared/spec``
and the regression test of one shared sample's frames): without ``../shared/<folder>`` these are
deselected, not skipped, and the report header says so."""

from pathlib import Path

import pytest

SHARED = Path(__file__).resolve().parents[2] / "shared"
SPEC = Path(__file__).resolve().parent / "data" / "spec"
DATA = SHARED / "data"

#: The shared samples and how a bare clone renders a stand-in: (kind, seed, hand file, camera effects
#: as CameraEffects keyword arguments, focal length, image size, k1).
STAND_INS = {
    "sample_wave": ("wave", 1, "hand_default.toml", {}, 800.0, (640, 480), 0.0),
    "sample_open_close": ("fist", 2, "hand_default.toml", {}, 800.0, (640, 480), 0.0),
    "sample_pinch": ("pinch", 3, "hand_default.toml", {}, 800.0, (640, 480), 0.0),
    "sample_wander": ("wander", 4, "hand_default.toml", {}, 800.0, (640, 480), 0.0),
    "sample_webcam_pinch": ("pinch", 5, "hand_default.toml",
                            {"cast_bgr": (0.95, 1.0, 1.05), "noise_sigma": 3.0, "jpeg_quality": 80},
                            1000.0, (1280, 720), -0.25),
    "sample_dim_wave": ("wave", 6, "hand_large.toml", {"exposure": 0.6, "noise_sigma": 4.0}, 650.0,
                        (640, 480), 0.0),
    "sample_large_wander": ("wander", 7, "hand_large.toml", {}, 800.0, (640, 480), 0.0),
}


def _needs_absent_shared(item) -> bool:
    marker = item.get_closest_marker("needs_shared")
    return marker is not None and not (SHARED / marker.args[0]).is_dir()


def pytest_collection_modifyitems(config, items):
    """Deselect the tests marked ``needs_shared(folder)`` whose ``../shared/<folder>`` is absent."""
    unrunnable = [item for item in items if _needs_absent_shared(item)]
    if unrunnable:
        config.hook.pytest_deselected(items=unrunnable)
        items[:] = [item for item in items if not _needs_absent_shared(item)]


def pytest_report_header(config):
    absent = [name for name in ("spec", "data") if not (SHARED / name).is_dir()]
    if absent:
        folders = ", ".join(str(SHARED / name) for name in absent)
        return f"no {folders}: the tests that compare with it are deselected"
    return None


@pytest.fixture(scope="session")
def model():
    from handposture.model import load_hand_model

    return load_hand_model()


@pytest.fixture(scope="session")
def spec_dir() -> Path:
    return SPEC


def _render_stand_in(folder: Path, kind, seed, hand, effects, focal, size, k1) -> None:
    import numpy as np

    from handposture.camera import PinholeCamera
    from handposture.camera_effects import CameraEffects, mpeg4_round_trip
    from handposture.model import load_hand_model
    from handposture.render import render_kind
    from handposture.video import write_sequence_folder

    w, h = size
    camera = PinholeCamera(np.array([[focal, 0, (w - 1) / 2], [0, focal, (h - 1) / 2], [0, 0, 1.0]]),
                           np.array([k1, 0.0, 0.0, 0.0, 0.0]), w, h)
    model = load_hand_model(SPEC / hand)
    pairs = list(render_kind(kind, 90, seed=seed, model=model, camera=camera))
    rng = np.random.default_rng(seed)
    images = mpeg4_round_trip([CameraEffects(**effects).apply(img, rng) for img, _ in pairs])
    frames = [(img, tr) for img, (_, tr) in zip(images, pairs, strict=True)]
    write_sequence_folder(folder, frames, camera, model, (SPEC / hand).read_text())


@pytest.fixture(scope="session")
def shared_data_dir() -> Path:
    """``../shared/data`` itself, for the regression tests of a particular sample's frames (mark them
    ``needs_shared``; this fails, rather than skips, if one is not)."""
    if not DATA.is_dir():
        pytest.fail(f"this test checks a particular frame of {DATA}, which is not present; mark it "
                    "needs_shared")
    return DATA


@pytest.fixture(scope="session")
def data_dir(tmp_path_factory) -> Path:
    """``../shared/data``, or stand-ins rendered once per session in the same layout."""
    if DATA.is_dir():
        return DATA
    root = tmp_path_factory.mktemp("data")
    for name, args in STAND_INS.items():
        _render_stand_in(root / name, *args)
    return root
