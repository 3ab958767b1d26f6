"""The adaptive colour model: palm dots found by contrast in a dim scene, the model re-estimated from
confident frames, and fixed degraded sequences that must stay tracked."""

import cv2
import numpy as np
import pytest

from handposture.camera_effects import CameraEffects, mpeg4_round_trip, scaled_hand_model
from handposture.color_model import ColorAdapter, cue_colors
from handposture.cues import CueTracker
from handposture.errors import HandPostureError
from handposture.posture import rotation_angle_deg

SHIFT = 4


def _disk(img, uv, r, bgr):
    c = (int(round(uv[0] * 2**SHIFT)), int(round(uv[1] * 2**SHIFT)))
    cv2.circle(img, c, int(round(r * 2**SHIFT)), bgr, -1, cv2.LINE_AA, SHIFT)


def _dim_scene(model, gain):
    """Glove, tips and dots as in test_cues, every colour times ``gain`` (an under-exposed camera)."""
    img = np.full((480, 640, 3), 150, np.uint8)
    cv2.rectangle(img, (200, 120), (460, 420), tuple(int(v) for v in model.glove_color_rgb[::-1]), -1)
    tips = np.array([[230.2, 150.4], [270.6, 140.1], [310.3, 135.8], [350.9, 140.2], [390.4, 150.6]])
    palm = np.array([[300.3, 300.7], [360.6, 290.2], [345.1, 360.9]])
    for f, uv in zip(model.fingers, tips, strict=True):
        _disk(img, uv, 10.0, tuple(int(v) for v in f.tip_color_rgb[::-1]))
    for uv in palm:
        _disk(img, uv, 7.0, tuple(int(v) for v in model.marker_color_rgb[::-1]))
    return np.clip(np.round(img * gain), 0, 255).astype(np.uint8), tips, palm


def test_dots_of_a_dim_scene_are_found_by_contrast(model):
    """At 60 % exposure the dots (V ~ 147) are below the model's seed level (~191): the brightness
    threshold alone finds none, the top-hat contrast finds all three at sub-pixel accuracy."""
    img, _, palm = _dim_scene(model, 0.6)
    assert img[int(palm[0, 1]), int(palm[0, 0])].max() < cue_colors(model).white_seed_value
    tracker = CueTracker(model, (640, 480))
    cues = tracker.update(img)
    assert cues.palm_seen.all()
    found = cues.palm_uv_px
    err = [np.min(np.linalg.norm(found - p, axis=1)) for p in palm]
    assert max(err) < 0.3


def test_adapter_follows_the_exposure_and_keeps_tip_hues_near_the_model(model):
    img, tips, palm = _dim_scene(model, 0.6)
    prior = cue_colors(model)
    adapter = ColorAdapter(prior, every=1)
    uv = np.concatenate([palm, tips])
    radius = np.array([7.0] * 3 + [10.0] * 5)
    colors = adapter.update(img, uv, radius, np.ones(8, bool))
    # Dots drawn at 0.6 * 245 = 147, the glove at 0.6 * 30 = 18.
    assert colors.dot_value == pytest.approx(147, abs=3)
    assert colors.glove_value == pytest.approx(18, abs=3)
    assert colors.white_seed_value == pytest.approx(18 + 0.7 * (147 - 18), abs=4)
    drift = np.abs((colors.tip_hue - prior.tip_hue + 90) % 180 - 90)
    assert np.all(drift <= 0.5 * prior.tip_tolerance + 1e-9)
    # A second, brighter frame moves the estimate by the forgetting rate only.
    bright, _, _ = _dim_scene(model, 1.0)
    again = adapter.update(bright, uv, radius, np.ones(8, bool))
    assert colors.dot_value < again.dot_value < 245
    assert again.dot_value == pytest.approx(colors.dot_value + 0.3 * (245 - colors.dot_value), abs=3)


def test_adapter_ignores_frames_without_a_white_dot_on_dark(model):
    img = np.full((480, 640, 3), 120, np.uint8)
    adapter = ColorAdapter(cue_colors(model))
    uv = np.array([[300.0, 300.0], [360.0, 290.0], [345.0, 360.0]] + [[100.0, 100.0]] * 5)
    colors = adapter.update(img, uv, np.full(8, 7.0), np.ones(8, bool))
    assert colors is adapter.prior and adapter.frames == 0


def test_camera_effects_formula_and_validation():
    img = np.full((4, 4, 3), 200, np.uint8)
    effects = CameraEffects(exposure=0.5, gamma=2.0, cast_bgr=(1.0, 1.0, 1.2))
    out = effects.apply(img, np.random.default_rng(0))
    expected = np.round(255 * (np.clip(np.array([100, 100, 120]) / 255, 0, 1)) ** 2)
    assert np.array_equal(out[0, 0], expected)
    for bad in ({"exposure": 0}, {"gamma": -1}, {"noise_sigma": np.nan}, {"cast_bgr": (1, 0, 1)},
                {"jpeg_quality": 0}):
        with pytest.raises(HandPostureError):
            CameraEffects(**bad)


def test_scaled_hand_model_scales_every_length(model):
    big = scaled_hand_model(model, 1.15)
    assert np.allclose(big.markers_hand_m, 1.15 * model.markers_hand_m)
    assert big.tip_radius_m == pytest.approx(1.15 * model.tip_radius_m)
    assert np.allclose(big.lengths_m, 1.15 * model.lengths_m)
    with pytest.raises(HandPostureError):
        scaled_hand_model(model, 5.0)


@pytest.mark.parametrize("effects, after, mp4", [
    (CameraEffects(exposure=0.5, noise_sigma=4.0), None, False),   # an under-exposed, noisy camera
    (CameraEffects(exposure=0.7, gamma=1.1, cast_bgr=(0.92, 1.0, 1.08), noise_sigma=5.0,
                   blur_sigma_px=0.8, jpeg_quality=70), None, True),  # a webcam: MJPEG, then MPEG-4
    (CameraEffects(exposure=0.55), CameraEffects(exposure=1.2), False),  # a lamp switched on
])
def test_degraded_sequences_stay_tracked(model, effects, after, mp4):
    """The wave motion (wrist turning through edge-on views) under a dim or a webcam-like camera, or
    a lamp switched on half-way (exposure 0.55 to 1.2):
    tracked on >= 95 % of its frames with the wrist within 3 degrees (median). Before the adaptive
    colour model the bench's exposure-0.5 and webcam conditions tracked 0 frames of either motion."""
    from handposture.render import render_kind
    from handposture.tracker import HandTracker
    from servo.bench.robustness import Condition

    camera = Condition("test", 0).camera()
    pairs = list(render_kind("wave", 40, seed=12, model=model, camera=camera))
    rng = np.random.default_rng(0)
    images = [(effects if after is None or i < 20 else after).apply(img, rng)
              for i, (img, _) in enumerate(pairs)]
    if mp4:
        images = mpeg4_round_trip(images)
    tracker = HandTracker(model, camera)
    ok, rot = 0, []
    for i, (img, (_, truth)) in enumerate(zip(images, pairs, strict=True)):
        out = tracker.track(img, i, truth.time_s)
        if out.ok:
            ok += 1
            rot.append(rotation_angle_deg(out.posture.wrist.rotation, truth.posture.wrist.rotation))
    assert ok >= 0.95 * len(images)
    assert np.median(rot) < 3.0
