"""Tracker robustness: first-frame ambiguity (labelling / mirror pose), the grasp trials' oblique view,
touching palm dots."""

import cv2
import numpy as np
import pytest

from handposture.camera import load_calibration
from handposture.cues import CueDetector
from handposture.model import load_hand_model
from handposture.posture import rotation_angle_deg
from handposture.track import read_track
from handposture.tracker import HandTracker


def _shaded_dot(img, uv, r, glove_bgr):
    """A lit sphere's image: bright centre falling to the rim (what the dots look like)."""
    h, w = img.shape[:2]
    yy, xx = np.mgrid[0:h, 0:w]
    d = np.hypot(xx - uv[0], yy - uv[1]) / r
    inside = np.clip(1.0 - d, 0.0, 1.0)
    level = np.clip(1.3 * (1.0 - d * d), 0.0, 1.0) ** 0.4
    alpha = np.clip(r * (1.0 - d) + 0.5, 0.0, 1.0)[..., None]  # anti-aliased rim
    dot = np.where(inside[..., None] > 0, 255.0 * level[..., None], 0.0) * np.ones(3)
    out = img * (1 - alpha) + alpha * (0.85 * dot + 0.15 * np.array(glove_bgr, float))
    img[:] = np.clip(out, 0, 255).astype(np.uint8)


def test_touching_palm_dots_are_split(model):
    """Two dots touching in the image (oblique view) come back as two centres, each within 0.3 px."""
    glove = tuple(int(v) for v in model.glove_color_rgb[::-1])
    img = np.full((200, 200, 3), 150, np.uint8)
    cv2.rectangle(img, (40, 40), (160, 160), glove, -1)
    centres = np.array([[90.3, 100.6], [100.1, 103.9], [120.4, 80.2]])
    for c in centres:
        _shaded_dot(img, c, 5.2, glove)
    det = CueDetector(model, (200, 200))
    for predicted in (None, centres + [1.5, -1.0]):
        blobs = det.find_whites(img, predicted, 5.2 if predicted is not None else np.nan,
                                None if predicted is None else 14.0, max_blobs=6)
        found = np.array([b.uv for b in blobs])
        assert len(found) == 3
        err = np.linalg.norm(found[:, None] - centres[None], axis=-1).min(axis=0)
        assert err.max() < 0.3


@pytest.mark.needs_shared("data")
def test_no_lock_in_on_the_wrong_first_frame_pose(shared_data_dir):
    """sample_open_close: from the first frame on, the right labelling and mirror solution.

    There one tip cue is wrong on the first frame (a highlight on the index tip taken for the
    little tip), which used to outvote the other fingers and lock the tracker onto a pose 120
    degrees off for the whole sequence.
    """
    folder = shared_data_dir / "sample_open_close"
    camera = load_calibration(folder / "calibration.yaml")
    model = load_hand_model(folder / "hand.toml")
    truths = list(read_track(folder / "truth.jsonl"))[:12]
    cap = cv2.VideoCapture(str(folder / "glove.mp4"))
    tracker = HandTracker(model, camera)
    errors = []
    for i, tr in enumerate(truths):
        out = tracker.track(cap.read()[1], i, tr.time_s)
        assert out.ok
        errors.append(rotation_angle_deg(out.posture.wrist.rotation, tr.posture.wrist.rotation))
    assert max(errors[2:]) < 8.0 and np.median(errors) < 4.0


@pytest.fixture(scope="module")
def demonstrations():
    """Two grasp-trial demonstrations as the trials render them (servo/trials.py)."""
    from handposture.render import render_sequence
    from servo.experiments.grasp_judgement import grasp_pose, sample_object
    from servo.experiments.trial_config import TrialConfig
    from servo.experiments.trials import _arm, _model, _scene, _setup
    from servo.teleop.demonstration import make_demonstration

    config = TrialConfig()
    model, arm, scene, setup = _model(), _arm(config.robot), _scene(config.robot), _setup(None)
    out = []
    for seed in (2, 8):  # touching dots and an edge-on first view; a dot against a bright background
        rng = np.random.default_rng([seed, 20261213])
        obj = sample_object(rng, config, scene.table)
        G = grasp_pose(obj, scene.table, config)
        demo = make_demonstration(model, config.glove_camera, setup, G,
                                  arm.gripper.clip(float(obj.size_m[1]) + config.open_margin_m), rng,
                                  config.plan)
        pairs = list(render_sequence(demo.sequence, model, config.glove_camera, config.render_options, seed))
        out.append((pairs, [demo.sequence.time_s(i) for i in range(len(pairs))]))
    return model, config.glove_camera, out


def test_demonstration_oblique_view_keeps_ok_rate(demonstrations):
    """Glove camera 0.7 m away, dots seen at ~40 degrees: ok on >= 97 % of palm-visible frames."""
    model, camera, demos = demonstrations
    for pairs, times in demos:
        tracker = HandTracker(model, camera)
        visible = ok = 0
        rot = []
        for i, (img, truth) in enumerate(pairs):
            out = tracker.track(img, i, times[i])
            vis = all((truth.visible or {}).get(f"palm{k}", 1.0) >= 0.3 for k in range(3))
            visible += vis
            if out.ok:
                ok += vis
                rot.append(rotation_angle_deg(out.posture.wrist.rotation, truth.posture.wrist.rotation))
        assert visible > 50
        assert ok / visible >= 0.97
        assert np.median(rot) < 2.0 and np.percentile(rot, 95) < 8.0


@pytest.mark.needs_shared("data")
def test_a_tip_back_from_behind_the_hand_is_found_again(shared_data_dir):
    """sample_large_wander (the large hand): the ring tip hides from frame 27 and comes back at 64
    while the occlusion model's posture puts it 50-85 px away; it used to stay unseen (the posture
    could not reach the cue, so every window was placed at the posture), the visible tips 18.2 mm
    off at the median. Looked for on its own image track it is found every frame it is seen."""
    from handposture.accuracy import track_accuracy
    from handposture.model import FINGER_NAMES

    folder = shared_data_dir / "sample_large_wander"
    camera = load_calibration(folder / "calibration.yaml")
    model = load_hand_model(folder / "hand.toml")
    truths = list(read_track(folder / "truth.jsonl"))
    cap = cv2.VideoCapture(str(folder / "glove.mp4"))
    tracker = HandTracker(model, camera)
    outs, missed = [], 0
    for i, tr in enumerate(truths):
        ok, image = cap.read()
        assert ok
        outs.append(tracker.track(image, i, tr.time_s))
        ring = FINGER_NAMES.index("ring")
        if i >= 64 and (tr.visible or {}).get("ring", 0.0) >= 0.5:
            missed += not np.all(np.isfinite(outs[-1].tip_cues_px[ring]))
    assert missed <= 2
    acc = track_accuracy(outs, truths)
    assert acc["visible_tip_mm_median"] < 15.0 and acc["wrong_branch_longest_run"] <= 5
