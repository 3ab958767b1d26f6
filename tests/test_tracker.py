"""The tracker on short sequences: stated accuracy, loss and re-acquisition."""

import json

import cv2
import numpy as np
import pytest

from handposture.camera import load_calibration
from handposture.model import load_hand_model
from handposture.posture import rotation_angle_deg
from handposture.track import read_track
from handposture.tracker import HandTracker


@pytest.fixture(scope="module")
def pinch(data_dir):
    folder = data_dir / "sample_pinch"
    cap = cv2.VideoCapture(str(folder / "glove.mp4"))
    frames = [cap.read()[1] for _ in range(30)]
    truths = list(read_track(folder / "truth.jsonl"))[:30]
    camera = load_calibration(folder / "calibration.yaml")
    return frames, truths, camera, load_hand_model(folder / "hand.toml")


def test_sample_sequence_accuracy(pinch):
    frames, truths, camera, model = pinch
    tracker = HandTracker(model, camera)
    rot, trans, cue = [], [], []
    for i, (img, tr) in enumerate(zip(frames, truths, strict=True)):
        out = tracker.track(img, i, tr.time_s)
        if not out.ok:
            continue
        rot.append(rotation_angle_deg(out.posture.wrist.rotation, tr.posture.wrist.rotation))
        trans.append(np.linalg.norm(out.posture.wrist.translation_m - tr.posture.wrist.translation_m))
        cue.extend(np.linalg.norm(out.palm_cues_px - tr.palm_cues_px, axis=1))
    assert len(rot) >= 27
    assert np.median(rot) < 2.0
    assert np.median(trans) < 0.005
    assert np.median(cue) < 1.0


def test_rendered_sequence_and_reacquisition():
    from handposture.render import default_camera, render_kind

    model = load_hand_model()
    camera = default_camera()
    pairs = list(render_kind("pinch", 12, seed=3, model=model, camera=camera))
    tracker = HandTracker(model, camera)
    blank = np.full_like(pairs[0][0], 128)
    outs = []
    for i, (img, _) in enumerate(pairs):
        outs.append(tracker.track(blank if 4 <= i < 8 else img, i, i / 30))
    assert not any(o.ok for o in outs[4:8])
    assert all("palm" in o.reason for o in outs[4:8])
    for o, (_, tr) in zip(outs[8:], pairs[8:], strict=True):  # picked up again
        assert o.ok
        assert rotation_angle_deg(o.posture.wrist.rotation, tr.posture.wrist.rotation) < 3.0
    json.dumps(outs[5].to_json(model))


def test_all_finger_fk_matches_kinematics(model):
    """The tracker's one-shot FK of the five fingers equals handposture.kinematics per finger."""
    from handposture.hand_points_fk import HandPointsFK
    from handposture.kinematics import hand_points_camera

    fk = HandPointsFK(model)
    rng = np.random.default_rng(11)
    for _ in range(20):
        q = model.lower_rad + rng.uniform(0, 1, (5, 3)) * (model.upper_rad - model.lower_rad)
        R = cv2.Rodrigues(rng.normal(size=3))[0]
        t = rng.normal(size=3)
        fingers, markers = hand_points_camera(model, R, t, q)
        f2, m2 = fk(R, t, q)
        assert np.allclose(fingers, f2, atol=1e-13) and np.allclose(markers, m2, atol=1e-13)
