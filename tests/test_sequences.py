"""Sequences: joint limits, smoothness, view, determinism, and the geometry each kind promises."""

import cv2
import numpy as np
import pytest

from handposture.errors import HandPostureError
from handposture.kinematics import hand_points_camera
from handposture.posture import rotation_angle_deg
from handposture.render import default_camera
from handposture.sequences import SEQUENCE_KINDS, make_sequence, rotation_from_vector

FRAMES = 90


@pytest.fixture(scope="module")
def camera():
    return default_camera()


@pytest.fixture(scope="module")
def sequences(model, camera):
    return {(k, s): make_sequence(k, model, camera, FRAMES, seed=s) for k in SEQUENCE_KINDS for s in (0, 7)}


@pytest.mark.parametrize("kind", SEQUENCE_KINDS)
@pytest.mark.parametrize("seed", [0, 7])
def test_within_limits_smooth_and_in_view(model, camera, sequences, kind, seed):
    seq = sequences[(kind, seed)]
    assert len(seq) == FRAMES
    q = seq.angles_rad
    assert np.all(q >= model.lower_rad - 1e-12) and np.all(q <= model.upper_rad + 1e-12)
    # Smooth at 30 frames/s: bounded second differences of angles, translations and rotation speed.
    assert np.abs(np.diff(q, 2, axis=0)).max() < 0.03  # rad / frame^2
    assert np.abs(np.diff(seq.translations_m, 2, axis=0)).max() < 1e-3  # m / frame^2
    step_deg = rotation_angle_deg(seq.rotations[1:], seq.rotations[:-1])
    assert step_deg.max() < 8.0
    assert np.abs(np.diff(step_deg)).max() < 1.0
    R = seq.rotations
    assert np.allclose(R @ np.swapaxes(R, 1, 2), np.eye(3), atol=1e-9)
    assert np.allclose(np.linalg.det(R), 1.0)
    fingers, markers = seq.points_camera(model)
    pts = np.concatenate([fingers.reshape(FRAMES, -1, 3), markers], axis=1)
    assert np.all(pts[..., 2] > 0.2)
    assert np.all(camera.in_image(camera.project(pts), margin_px=5))
    # The hand fills a good part of the frame: its extent is at least a fifth of the image height.
    uv = camera.project(pts)
    extent = np.max(uv.max(axis=1) - uv.min(axis=1), axis=1)
    assert np.all(extent > camera.height_px / 5)


def test_same_seed_same_sequence_other_seed_differs(model, camera):
    a = make_sequence("wander", model, camera, 30, seed=3)
    b = make_sequence("wander", model, camera, 30, seed=3)
    c = make_sequence("wander", model, camera, 30, seed=4)
    for name in ("rotations", "translations_m", "angles_rad"):
        assert np.array_equal(getattr(a, name), getattr(b, name))
    assert not np.allclose(a.angles_rad, c.angles_rad)


def test_pinch_tips_touch_then_part(model, sequences):
    for seed in (0, 7):
        fingers, _ = sequences[("pinch", seed)].points_camera(model)
        gap = np.linalg.norm(fingers[:, 0, 3] - fingers[:, 1, 3], axis=-1)
        assert abs(gap.min() - 2 * model.tip_radius_m) < 1e-3  # spheres touch
        assert gap.max() > 0.03


def test_wave_turns_about_the_middle_finger_axis(model, sequences):
    seq = sequences[("wave", 0)]
    fingers, _ = seq.points_camera(model)
    # Points on the axis (wrist centre C = t, middle knuckle O) do not move in the camera.
    assert np.allclose(seq.translations_m, seq.translations_m[0], atol=1e-12)
    assert np.allclose(fingers[:, 2, 0], fingers[0, 2, 0], atol=1e-9)
    # ... while the hand turns a lot: the back normal swings by more than 90 degrees.
    back = -seq.rotations[:, :, 1]
    swing = np.degrees(np.arccos(np.clip(back @ back.T, -1, 1))).max()
    assert swing > 90.0


def test_fist_closes_and_opens(model, sequences):
    q1 = np.degrees(sequences[("fist", 0)].angles_rad[:, 1:, 1])
    assert q1.min() < 15.0 and q1.max() > 70.0
    assert q1[0].max() < 15.0  # starts open


def test_rotation_from_vector_matches_opencv_rodrigues():
    rng = np.random.default_rng(1)
    w = rng.normal(size=(20, 3)) * 1.5
    ours = rotation_from_vector(w)
    ref = np.stack([cv2.Rodrigues(v)[0] for v in w])
    assert np.allclose(ours, ref, atol=1e-12)
    assert np.allclose(rotation_from_vector(np.zeros(3)), np.eye(3))


@pytest.mark.parametrize("kwargs, words", [
    ({"kind": "jazz"}, "unknown sequence kind 'jazz'"),
    ({"frames": 0}, "positive integer"),
    ({"frames": 2.5}, "positive integer"),
    ({"fps": 0.0}, "fps"),
])
def test_bad_arguments_raise_clear_errors(model, camera, kwargs, words):
    args = {"kind": "fist", "frames": 10, "fps": 30.0} | kwargs
    with pytest.raises(HandPostureError, match=words):
        make_sequence(args["kind"], model, camera, args["frames"], seed=0, fps=args["fps"])


def test_points_camera_is_forward_kinematics(model, sequences):
    seq = sequences[("wander", 7)]
    f, m = seq.points_camera(model)
    f2, m2 = hand_points_camera(model, seq.rotations[5], seq.translations_m[5], seq.angles_rad[5])
    assert np.allclose(f[5], f2) and np.allclose(m[5], m2)
