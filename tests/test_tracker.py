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


def test_tip_means_lie_on_the_cue_lines_of_sight_within_the_family():
    """Each seen tip's posterior mean (``tip_mean_camera_m``) is a point of its cue's line of sight
    (without smoothing the posture's wrist is the one the mean was computed with), at a distance
    within a few standard deviations of the posture's tip, and the JSON round trip keeps it."""
    from handposture.render import default_camera, render_kind
    from handposture.track import TrackFrame

    model = load_hand_model()
    camera = default_camera()
    tracker = HandTracker(model, camera, smoothing=False)
    checked = 0
    for i, (img, _) in enumerate(render_kind("pinch", 15, seed=5, model=model, camera=camera)):
        out = tracker.track(img, i, i / 30)
        assert out.ok and out.tip_mean_camera_m.shape == (5, 3)
        seen = np.all(np.isfinite(out.tip_cues_px), axis=1)
        has_mean = np.all(np.isfinite(out.tip_mean_camera_m), axis=1)
        assert not np.any(has_mean & ~seen)          # a mean only where a cue was seen
        rays = camera.lines_of_sight(np.nan_to_num(out.tip_cues_px))
        for k in np.nonzero(has_mean)[0]:
            m = out.tip_mean_camera_m[k]
            assert np.linalg.norm(np.cross(m / np.linalg.norm(m), rays[k])) < 1e-9
            along = abs(np.linalg.norm(m) - np.linalg.norm(out.points_camera_m[k, 3]))
            assert along <= 4 * out.tip_sigma_m[k, 0] + 1e-3
            checked += 1
        back = TrackFrame.from_json(json.loads(json.dumps(out.to_json(model))))
        assert np.array_equal(np.isnan(back.tip_mean_camera_m), np.isnan(out.tip_mean_camera_m))
        assert np.allclose(np.nan_to_num(back.tip_mean_camera_m), np.nan_to_num(out.tip_mean_camera_m))
    assert checked >= 30


def test_deferred_colour_updates_give_the_same_track():
    """``track(..., defer=True)`` leaves a confident frame's colour update to :meth:`settle` (or the
    next ``track``): the records are the same as without deferring, whether ``settle`` is called
    between frames or not, and the update is pending until then."""
    from handposture.render import default_camera, render_kind

    model = load_hand_model()
    camera = default_camera()
    pairs = list(render_kind("pinch", 30, seed=5, model=model, camera=camera))
    plain, settled, lazy = (HandTracker(model, camera) for _ in range(3))
    pending = 0
    for i, (img, _) in enumerate(pairs):
        a = plain.track(img, i, i / 30)
        b = settled.track(img, i, i / 30, defer=True)
        pending += settled._pending_colors is not None
        settled.settle()
        assert settled._pending_colors is None
        c = lazy.track(img, i, i / 30, defer=True)
        assert json.dumps(a.to_json(model)) == json.dumps(b.to_json(model)) == json.dumps(c.to_json(model))
    assert pending >= 3                                   # confident frames were deferred


def test_tip_sigma_across_counts_the_fitted_tip_miss_of_its_line_of_sight():
    """A tip whose cue the hand cannot reach keeps a "nearest posture" off its line of sight: its
    stated across deviation is at least that miss (|p x d| for the unit line of sight d), so the
    grasp's fusion does not take it for a measurement; a tip on its line keeps the cue's error."""
    from handposture.render import default_camera
    from handposture.tip_uncertainty import cue_misses, tip_sigmas

    camera = default_camera()
    rng = np.random.default_rng(3)
    tips = rng.normal([0.0, 0.0, 0.7], 0.05, (5, 3))
    rays = tips / np.linalg.norm(tips, axis=1, keepdims=True)
    offset = np.array([0.0, 0.0, 0.0, 0.025, 0.004])  # the ring and little tips off their rays
    side = np.cross(rays, [0.0, 1.0, 0.0])
    side /= np.linalg.norm(side, axis=1, keepdims=True)
    fitted = tips + offset[:, None] * side
    miss = cue_misses(fitted, rays)
    np.testing.assert_allclose(miss, np.linalg.norm(np.cross(fitted, rays), axis=1), atol=1e-12)
    np.testing.assert_allclose(miss, offset, atol=1e-12)
    seen = np.array([True, True, True, True, True])
    sigma = tip_sigmas(fitted, np.full(5, 0.01), seen, miss, camera.fx)
    cue = np.linalg.norm(fitted, axis=1) * 0.5 / camera.fx
    assert np.allclose(sigma[:, 1], np.hypot(cue, offset))
    assert sigma[3, 1] >= 0.025 and sigma[3, 0] >= sigma[3, 1]
    assert np.allclose(sigma[:3, 1], cue[:3])
    seen[4] = False
    assert np.all(tip_sigmas(fitted, np.full(5, 0.01), seen, miss, camera.fx)[4] == 0.03)
