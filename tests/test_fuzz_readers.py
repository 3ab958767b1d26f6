"""Fuzzing the readers of the project's input files (issue 14, item 6).

Any byte string, and any mutation of a valid file (bytes flipped, the end cut off, garbage inserted,
numbers replaced by NaN, infinities, huge, negative or non-numeric values, keys renamed away, lines
deleted), must give either a clean result or the project's own error (``HandPostureError``,
``ServoError``, ``RobotsError``), never another exception.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from handposture.camera import load_calibration, save_calibration
from handposture.errors import HandPostureError
from handposture.model import load_hand_model
from handposture.render import default_camera
from handposture.sequences import make_sequence
from handposture.track import TrackFrame, TrackWriter, load_track
from robots.errors import RobotsError
from servo.errors import ServoError
from servo.teleop.mapping import load_setup

OWN_ERRORS = (HandPostureError, ServoError, RobotsError)
SETTINGS = settings(max_examples=150, deadline=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
HAND_TOML = Path(__file__).resolve().parents[1] / "handposture" / "data" / "hand_default.toml"
SETUP_TOML = Path(__file__).resolve().parents[1] / "servo" / "data" / "setup_default.toml"

# Replacements for a number: non-finite in each file format's spelling, huge, negative, zero, other types.
NUMBER_SUBSTITUTES = [b"NaN", b"nan", b".nan", b"Infinity", b"-Infinity", b"inf", b"-inf", b".inf",
                      b"1e999", b"-1e308", b"1e308", b"-1", b"-0.5", b"0", b"1e-320", b"true", b"null",
                      b'"x"', b"[]", b"{}", b"99999999999999999999999", b"-7"]
NUMBER = re.compile(rb"-?\d+(\.\d+)?([eE][-+]?\d+)?")
KEY = re.compile(rb'"?[A-Za-z_][A-Za-z_0-9]*"?\s*[:=]')


# ---------------------------------------------------------------------- valid files
def _valid_track(tmp: Path) -> bytes:
    model = load_hand_model()
    sequence = make_sequence("pinch", model, default_camera(), 3, seed=0)
    points, markers = sequence.points_camera(model)
    frames = [TrackFrame(frame=i, time_s=sequence.time_s(i), ok=True, posture=sequence.posture(i),
                         points_camera_m=points[i], markers_camera_m=markers[i],
                         palm_cues_px=np.full((3, 2), 100.0 + i), tip_cues_px=np.full((5, 2), 200.0),
                         occluded=("ring",), warnings=("w",), visible={"thumb": 0.5})
              for i in range(2)]
    frames.append(TrackFrame(frame=2, time_s=sequence.time_s(2), ok=False, reason="no palm"))
    path = tmp / "valid.jsonl"
    with TrackWriter(path, model) as writer:
        for frame in frames:
            writer.write(frame)
    return path.read_bytes()


def _valid_calibration(tmp: Path) -> bytes:
    camera = default_camera()
    T = np.eye(4)
    T[:3, 3] = [0.1, -0.2, 0.5]
    from handposture.camera import PinholeCamera

    posed = PinholeCamera(camera.camera_matrix, np.array([-0.05, 0.01, 0.001, 0.0, 0.0]),
                          camera.width_px, camera.height_px, T)
    path = tmp / "valid.yaml"
    save_calibration(posed, path)
    return path.read_bytes()


@pytest.fixture(scope="module")
def valid_files(tmp_path_factory) -> dict[str, bytes]:
    tmp = tmp_path_factory.mktemp("valid")
    return {"track": _valid_track(tmp), "calibration": _valid_calibration(tmp),
            "hand": HAND_TOML.read_bytes(), "setup": SETUP_TOML.read_bytes()}


READERS = {
    "track": (load_track, ".jsonl"),
    "calibration": (load_calibration, ".yaml"),
    "hand": (load_hand_model, ".toml"),
    "setup": (load_setup, ".toml"),
}


def _read(kind: str, data: bytes, folder: Path):
    reader, suffix = READERS[kind]
    path = folder / f"input{suffix}"
    path.write_bytes(data)
    try:
        return reader(path)
    except OWN_ERRORS:
        return None


def test_valid_files_read_cleanly(valid_files, tmp_path):
    for kind, data in valid_files.items():
        assert _read(kind, data, tmp_path) is not None, kind


# ---------------------------------------------------------------------- mutations
def _flip(data: bytes, draw) -> bytes:
    if not data:
        return data
    i = draw(st.integers(0, len(data) - 1))
    return data[:i] + bytes([data[i] ^ draw(st.integers(1, 255))]) + data[i + 1:]


def _truncate(data: bytes, draw) -> bytes:
    return data[:draw(st.integers(0, len(data)))]


def _insert(data: bytes, draw) -> bytes:
    i = draw(st.integers(0, len(data)))
    garbage = draw(st.one_of(st.binary(min_size=1, max_size=12),
                             st.sampled_from([b"\n", b"[", b"{", b"]]", b'"', b"\x00", b"\xff\xfe",
                                              b"=", b":", b"- ", b"%YAML:1.0\n", b"\\"])))
    return data[:i] + garbage + data[i:]


def _replace_number(data: bytes, draw) -> bytes:
    spans = [m.span() for m in NUMBER.finditer(data)]
    if not spans:
        return data
    a, b = draw(st.sampled_from(spans))
    return data[:a] + draw(st.sampled_from(NUMBER_SUBSTITUTES)) + data[b:]


def _delete_key(data: bytes, draw) -> bytes:
    spans = [m.span() for m in KEY.finditer(data)]
    if not spans:
        return data
    a, b = draw(st.sampled_from(spans))
    return data[:a] + data[a:b].replace(data[a:b].strip(b'"=: \t')[:1], b"zz", 1) + data[b:]


def _delete_line(data: bytes, draw) -> bytes:
    lines = data.split(b"\n")
    i = draw(st.integers(0, len(lines) - 1))
    return b"\n".join(lines[:i] + lines[i + 1:])


MUTATIONS = [_flip, _truncate, _insert, _replace_number, _replace_number, _delete_key, _delete_line]


@st.composite
def mutated(draw, kind: str, valid: dict[str, bytes]) -> bytes:
    data = valid[kind]
    for _ in range(draw(st.integers(1, 4))):
        data = draw(st.sampled_from(MUTATIONS))(data, draw)
    return data


def _fuzz_case(kind: str):
    @SETTINGS
    @given(data=st.data())
    def case(valid_files, tmp_path, data):
        raw = data.draw(st.one_of(st.binary(max_size=300), mutated(kind, valid_files),
                                  mutated(kind, valid_files)), label="input")
        _read(kind, raw, tmp_path)

    return case


test_fuzz_track_reader = _fuzz_case("track")
test_fuzz_calibration_reader = _fuzz_case("calibration")
test_fuzz_hand_model_reader = _fuzz_case("hand")
test_fuzz_setup_reader = _fuzz_case("setup")


# ---------------------------------------------------------------------- regressions found by the fuzzing
@pytest.mark.parametrize("value", [".nan", ".inf", "-.inf", "0", "-3", "640.5"])
def test_calibration_image_size_that_is_not_a_positive_whole_number_is_refused(valid_files, tmp_path, value):
    # image_width: .nan raised ValueError (int(nan)), .inf OverflowError; 640.5 was cut to 640.
    path = tmp_path / "calib.yaml"
    text = valid_files["calibration"].replace(b"image_width: 640", f"image_width: {value}".encode())
    path.write_bytes(text)
    with pytest.raises(HandPostureError, match="image_width"):
        load_calibration(path)


@pytest.mark.parametrize("text", [b"%YAML 1.2\n-", b"%YAML:1.0\n- 1\n- 2\n", b"%YAML 1.2\n---\n42\n"])
def test_calibration_whose_top_level_is_not_a_mapping_is_refused(tmp_path, text):
    # A top-level list raised cv2.error (isMap() assertion) from FileStorage.getNode.
    path = tmp_path / "calib.yaml"
    path.write_bytes(text)
    with pytest.raises(HandPostureError):
        load_calibration(path)


@pytest.mark.parametrize("value", [".nan", ".inf", "-.inf"])
def test_calibration_matrix_rows_that_are_not_finite_are_refused(valid_files, tmp_path, value):
    # rows: .nan raised ValueError (int(nan)) in the size check.
    path = tmp_path / "calib.yaml"
    path.write_bytes(valid_files["calibration"].replace(b"rows: 3", f"rows: {value}".encode(), 1))
    with pytest.raises(HandPostureError, match="rows must be a positive integer"):
        load_calibration(path)
