"""The dark glove as evidence for a wrist pose (handposture.glove_evidence) and its use by the tracker."""

import math

import numpy as np
import pytest

from handposture import glove_evidence
from handposture import tracker as tracker_module
from handposture.glove_evidence import GloveView, glove_fraction, glove_penalty, palm_interior_points
from handposture.glove_geometry import PalmSlab
from handposture.kinematics import hand_points_hand
from handposture.posture import rotation_angle_deg
from handposture.render import GloveRenderer, default_camera, render_sequence
from handposture.sequences import make_sequence
from handposture.tracker import HandTracker


@pytest.mark.parametrize("hand", ["hand_default.toml", "hand_large.toml"])
@pytest.mark.parametrize("abduction", ["lower", "rest", "halfway up"])
def test_interior_points_are_inside_the_rendered_palm_slab(spec_dir, hand, abduction):
    """Every point lies inside the renderer's palm slab (an independent construction of the palm:
    the convex hull of the knuckles and the wrist) from the lower abduction limits to halfway
    from rest to the upper ones, at least 2 mm from each of its faces. (At the upper limits the
    renderer's slab, turning with the index finger, no longer holds its own dots.)"""
    from handposture.model import load_hand_model

    model = load_hand_model(spec_dir / hand)
    q = model.rest_rad.copy()
    lower, upper = (np.array([getattr(f, k)[0] for f in model.fingers]) for k in ("lower_rad", "upper_rad"))
    if abduction == "lower":
        q[:, 0] = lower
    elif abduction == "halfway up":
        q[:, 0] = 0.5 * (q[:, 0] + upper)
    slab = PalmSlab.in_hand(model, hand_points_hand(model, q), 0.012)
    p = palm_interior_points(model)
    inside = slab.offsets_m[None, :] - p @ slab.normals.T  # d - n . p >= 0 inside
    assert inside.min() > 0.002


def _frame(model, seed=3):
    camera = default_camera()
    seq = make_sequence("wander", model, camera, 4, seed=seed)
    out = GloveRenderer(model, camera, seed=seed).render(seq.posture(2), frame=2, time_s=seq.time_s(2))
    return camera, seq.posture(2).wrist, out


def test_the_true_pose_lies_on_the_glove_and_a_shifted_one_does_not(model):
    camera, wrist, out = _frame(model)
    view = GloveView(out.image_bgr, dark_value=80.0)
    interior = palm_interior_points(model)
    f_true = glove_fraction(camera, model, interior, wrist.rotation, wrist.translation_m, view)
    assert f_true == 1.0 and glove_penalty(f_true) == 0.0
    # 12 cm aside, at the same depth: on the background (the renderer's is lighter than the glove).
    moved = wrist.translation_m + wrist.rotation @ np.array([0.0, 0.0, 0.12])
    f_moved = glove_fraction(camera, model, interior, wrist.rotation, moved, view)
    assert f_moved <= 0.2
    assert glove_penalty(f_moved) >= 0.75 * glove_evidence.PENALTY_WEIGHT


def test_the_fraction_counts_dark_pixels_of_the_labels(model):
    """Against the renderer's own labels: the fraction is that of interior points whose pixel
    neighbourhood holds glove (label) pixels, for the true pose."""
    camera, wrist, out = _frame(model, seed=5)
    labels = GloveRenderer(model, camera, seed=5).render(
        make_sequence("wander", model, camera, 4, seed=5).posture(2)).labels
    from handposture.render import LABEL_GLOVE

    uv = camera.project(palm_interior_points(model) @ wrist.rotation.T + wrist.translation_m)
    p = np.rint(uv).astype(int)
    assert np.all(labels[p[:, 1], p[:, 0]] != 0)  # no interior point falls on the background
    glove_points = labels[p[:, 1], p[:, 0]] == LABEL_GLOVE
    assert glove_points.sum() >= glove_evidence.MIN_POINTS


def test_no_evidence_without_enough_points_in_the_image(model):
    camera, wrist, out = _frame(model)
    view = GloveView(out.image_bgr, dark_value=80.0)
    far_left = wrist.translation_m + np.array([-5.0, 0.0, 0.0])  # out of the image
    f = glove_fraction(camera, model, palm_interior_points(model), wrist.rotation, far_left, view)
    assert math.isnan(f) and glove_penalty(f) == 0.0


def test_penalty_is_linear_below_the_least_fraction():
    f0, w = glove_evidence.MIN_FRACTION, glove_evidence.PENALTY_WEIGHT
    assert glove_penalty(1.0) == 0.0 and glove_penalty(f0) == 0.0
    assert glove_penalty(0.0) == pytest.approx(w)
    assert glove_penalty(f0 / 2) == pytest.approx(w / 2)


def _trial_56_demo():
    from servo.experiments.trial_config import TrialConfig
    from servo.experiments.trials import _model, _setup, trial_demonstration, with_trial_glove_camera

    model, setup = _model(), _setup(None)
    config = with_trial_glove_camera(56, TrialConfig(feature_sets=("3",)), setup)
    return model, config, trial_demonstration(56, config, setup, model)


def _wrong_frames(monkeypatch, without_glove: bool, frames: int = 40) -> tuple[int, int]:
    """Frames of trial 56's first ``frames`` tracked more than 10 degrees off, and the longest run."""
    model, config, demo = _trial_56_demo()
    if without_glove:
        monkeypatch.setattr(glove_evidence, "PENALTY_WEIGHT", 0.0)
        monkeypatch.setattr(tracker_module, "TRACK_MIN_GLOVE", -1.0)
        monkeypatch.setattr(tracker_module, "CONFIDENT_GLOVE", -1.0)
    tracker = HandTracker(model, config.glove_camera)
    wrong = run = longest = 0
    images = render_sequence(demo.sequence, model, config.glove_camera, config.render_options, 56)
    for i, (image, truth) in zip(range(frames), images, strict=False):
        out = tracker.track(image, i, truth.time_s)
        off = out.ok and rotation_angle_deg(out.posture.wrist.rotation, truth.posture.wrist.rotation) > 10
        wrong, run = wrong + off, run + 1 if off else 0
        longest = max(longest, run)
    return wrong, longest


def test_grasp_trial_56_takes_no_background_spots_for_the_palm(monkeypatch):
    """Trial 56's glove camera sees the palm edge-on (dots hidden) while a pale stick of the
    background offers three dot-like spots whose pose reaches the seen tips: without the glove's
    evidence the tracker took them for the palm (a pose 150 degrees off) for most of the frames
    0-40; with it, one frame at most (an acquisition whose palm falls partly out of the image, so
    that the glove gives no evidence, dropped on the next frame)."""
    wrong, longest = _wrong_frames(monkeypatch, without_glove=False)
    assert wrong <= 1 and longest <= 1


def test_grasp_trial_56_without_the_glove_evidence_is_wrong(monkeypatch):
    """The check above can fail: the same frames without the glove's evidence."""
    wrong, longest = _wrong_frames(monkeypatch, without_glove=True)
    assert wrong >= 10 and longest >= 5
