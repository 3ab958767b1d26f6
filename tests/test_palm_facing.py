"""Which wrist poses turn the back of the hand to the camera (PalmSearch.facing), and the edge-on
views of a grasp trial that a strict edge-on test lost."""

import math

import numpy as np
import pytest

from handposture import palm_search
from handposture.fingers import FingerSolver
from handposture.palm_search import FACING_MARGIN_DEG, PalmSearch
from handposture.posture import WristPose, rotation_angle_deg
from handposture.render import default_camera, render_sequence
from handposture.so3 import exp
from handposture.tracker import HandTracker


def test_facing_is_the_angle_to_the_camera_below_90_plus_the_margin(model):
    search = PalmSearch(model, default_camera(), FingerSolver(model))
    rng = np.random.default_rng(3)
    centre_hand = model.markers_hand_m.mean(axis=0)
    checked = 0
    for _ in range(400):
        R = exp(rng.normal(0, 2.0, 3))
        t = np.array([0.0, 0.0, 0.6]) + rng.normal(0, 0.1, 3)
        pose = WristPose(R, t)
        normal = R @ np.array([0.0, -1.0, 0.0])
        to_camera = -(R @ centre_hand + t)
        angle = math.degrees(math.acos(normal @ to_camera / np.linalg.norm(to_camera)))
        if abs(angle - (90 + FACING_MARGIN_DEG)) < 1e-6:
            continue
        assert search.facing(pose) == (angle < 90 + FACING_MARGIN_DEG), angle
        checked += 1
    assert checked > 300


def _wrong_edge_on_frames(monkeypatch, margin_deg: float, tip_size: bool) -> tuple[int, int]:
    from servo.experiments.trial_config import TrialConfig
    from servo.experiments.trials import _model, _setup, trial_demonstration, with_trial_glove_camera

    monkeypatch.setattr(palm_search, "FACING_MARGIN_DEG", margin_deg)
    model, setup = _model(), _setup(None)
    config = with_trial_glove_camera(9, TrialConfig(feature_sets=("3",)), setup)
    demo = trial_demonstration(9, config, setup, model)
    tracker = HandTracker(model, config.glove_camera, tip_size=tip_size)
    wrong = ok = 0
    images = render_sequence(demo.sequence, model, config.glove_camera, config.render_options, 9)
    for i, (image, truth) in enumerate(images):
        out = tracker.track(image, i, truth.time_s)
        if i >= 44 and out.ok:
            ok += 1
            wrong += rotation_angle_deg(out.posture.wrist.rotation, truth.posture.wrist.rotation) > 10
    return wrong, ok


@pytest.mark.parametrize("margin_deg, tip_size, most_wrong",
                         [(FACING_MARGIN_DEG, True, 2), (0.0, False, None)])
def test_grasp_trial_9_stays_on_its_palm_through_the_edge_on_view(monkeypatch, margin_deg, tip_size,
                                                                    most_wrong):
    """Trial 9's palm turns to edge-on from frame 44 on, the dots still seen (they stand out of the
    back of the hand). With the strict test (0 degrees past edge-on) and the tracker of the time (no
    tip-size term) the true pose scored as turned away and a hypothesis of another labelling, 34 to
    107 degrees off, replaced it on most frames from 64 on; with the margin at most two frames are
    more than 10 degrees off. (With the tips' apparent size, :mod:`handposture.tip_size`, the strict
    test stayed on the true pose when the size came, and left it again for 41 frames when tips
    were also looked for on their own image track: an observation, not a property.)"""
    wrong, ok = _wrong_edge_on_frames(monkeypatch, margin_deg, tip_size)
    assert ok >= 50
    if most_wrong is None:
        assert wrong >= 20
    else:
        assert wrong <= most_wrong
