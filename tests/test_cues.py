"""Cue detection on synthetic images with known sub-pixel centres, clutter and highlights."""

import cv2
import numpy as np
import pytest

from handposture.cues import CueDetector, CueTracker, cue_colors
from handposture.errors import TrackingError
from handposture.model import hand_model_from_dict, load_hand_model

SHIFT = 4  # cv2 drawing with 1/16 pixel precision


def _disk(img, uv, r, bgr):
    c = (int(round(uv[0] * 2**SHIFT)), int(round(uv[1] * 2**SHIFT)))
    cv2.circle(img, c, int(round(r * 2**SHIFT)), bgr, -1, cv2.LINE_AA, SHIFT)


def _scene(model, tips_uv, palm_uv, r_tip=10.0, r_palm=7.0):
    img = np.full((480, 640, 3), 150, np.uint8)
    cv2.rectangle(img, (200, 120), (460, 420), tuple(int(v) for v in model.glove_color_rgb[::-1]), -1)
    for f, uv in zip(model.fingers, tips_uv, strict=True):
        _disk(img, uv, r_tip, tuple(int(v) for v in f.tip_color_rgb[::-1]))
    for uv in palm_uv:
        _disk(img, uv, r_palm, tuple(int(v) for v in model.marker_color_rgb[::-1]))
    return img


@pytest.fixture()
def scene(model):
    rng = np.random.default_rng(3)
    tips = np.array([[230, 150], [270, 140], [310, 135], [350, 140], [390, 150]], float)
    tips += rng.uniform(-0.5, 0.5, tips.shape)
    palm = np.array([[300.3, 300.7], [360.6, 290.2], [345.1, 360.9]])
    return _scene(model, tips, palm), tips, palm


def test_tip_and_palm_centres_subpixel(model, scene):
    img, tips, palm = scene
    tracker = CueTracker(model, (640, 480))
    cues = tracker.update(img)
    assert cues.seen.all()
    assert np.max(np.linalg.norm(cues.tip_uv_px - tips, axis=1)) < 0.25
    # Palm dots come back in some order when there is no history: compare as sets.
    d = np.linalg.norm(cues.palm_uv_px[:, None] - palm[None], axis=-1)
    assert np.max(d.min(axis=1)) < 0.25


def test_windowed_tracking_follows_motion_and_reports_lost(model, scene):
    img, tips, palm = scene
    tracker = CueTracker(model, (640, 480))
    tracker.update(img)
    shift = np.array([6.3, -4.2])
    moved = _scene(model, tips + shift, palm + shift)
    cues = tracker.update(moved)
    assert not cues.full_frame
    assert np.max(np.linalg.norm(cues.tip_uv_px - (tips + shift), axis=1)) < 0.25
    # Hide the index tip: reported unseen, not replaced by another blob.
    hidden = moved.copy()
    _disk(hidden, tips[1] + shift, 11.5, tuple(int(v) for v in model.glove_color_rgb[::-1]))
    cues = tracker.update(hidden)
    assert not cues.tip_seen[1] and cues.tip_seen[[0, 2, 3, 4]].all()
    assert cues.confidence[4] == 0.0


def test_clutter_and_highlights_rejected(model, scene):
    img, tips, palm = scene
    # A big orange object far from the hand, a streak of red, a white highlight inside the red tip.
    cv2.rectangle(img, (20, 300), (140, 420), (0, 140, 255), -1)
    cv2.line(img, (500, 50), (620, 60), (30, 30, 220), 2)
    _disk(img, tips[0] + [-3, -3], 2.5, (255, 255, 255))
    det = CueDetector(model, (640, 480))
    blob = det.find_tip(img, 1, None, np.nan, None)
    assert np.linalg.norm(blob.uv - tips[1]) < 0.5
    blob = det.find_tip(img, 0, None, np.nan, None)
    assert np.linalg.norm(blob.uv - tips[0]) < 1.5
    whites = det.find_whites(img, None, np.nan, None, max_blobs=6)
    d = np.linalg.norm(np.array([b.uv for b in whites])[:, None] - palm[None], axis=-1)
    assert d.min(axis=1).max() < 0.5  # every white blob found is a palm dot


def test_palm_labelling_by_winding_and_sides(model):
    det = CueDetector(model, (640, 480))
    # Back of the hand facing the camera, fingers up: project the markers frontally.
    base = np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])  # fingers up, back to camera
    p = model.markers_hand_m @ base.T + [0, 0, 0.5]
    uv = 800 * p[:, :2] / p[:, 2:] + [320, 240]
    for perm in ([0, 1, 2], [2, 0, 1], [1, 0, 2], [2, 1, 0]):
        labelled = det.label_palm(uv[perm])
        assert np.allclose(labelled, uv)
    shuffled = det.label_palm(uv[[1, 2, 0]], previous=uv + 1.0)
    assert np.allclose(shuffled, uv)


def _model_dict():
    import tomllib
    from importlib import resources

    return tomllib.loads(resources.files("handposture").joinpath("data/hand_default.toml").read_text())


@pytest.mark.parametrize("edit, key", [
    (lambda d: d["fingers"]["ring"].__setitem__("tip_color", [250, 140, 5]), "fingers.index.tip_color"),
    (lambda d: d["fingers"]["thumb"].__setitem__("tip_color", [120, 110, 110]), "fingers.thumb.tip_color"),
    (lambda d: d["palm"].__setitem__("marker_color", [240, 200, 40]), "palm.marker_color"),
    (lambda d: d["glove"].__setitem__("color", [230, 230, 230]), "glove.color"),
])
def test_wrong_colours_clear_error(edit, key):
    data = _model_dict()
    edit(data)
    m = hand_model_from_dict(data)
    with pytest.raises(TrackingError, match=key):
        cue_colors(m)


def test_default_colours_accepted():
    c = cue_colors(load_hand_model())
    assert np.all(c.tip_tolerance > 3)


def test_components_with_16_bit_labels_match_opencv_default():
    """Same components, stats and centroids as cv2's 32-bit labelling; 32 bits where 16 could overflow."""
    import cv2

    from handposture.cues import _components

    rng = np.random.default_rng(0)
    for shape, conn in (((37, 53), 8), ((64, 64), 4), ((5, 200), 8)):
        mask = (rng.uniform(size=shape) < 0.4).astype(np.uint8) * 255
        n, labels, stats, centroids = _components(mask, conn)
        n32, labels32, stats32, centroids32 = cv2.connectedComponentsWithStats(mask, connectivity=conn)
        assert n == n32 > 10
        assert labels.dtype == np.uint16
        assert np.array_equal(labels, labels32) and np.array_equal(stats, stats32)
        assert np.array_equal(centroids, centroids32)
    # A checkerboard of 400 x 400 has 80000 4-connected components: labels must stay 32-bit.
    board = ((np.indices((400, 400)).sum(axis=0) % 2) * 255).astype(np.uint8)
    n, labels, _, _ = _components(board, 4)
    assert n == 80001 and labels.dtype == np.int32


def test_a_tip_the_posture_does_not_follow_is_found_on_its_own_track(model, scene):
    """A tip seen in the last frame whose caller's prediction is far off (a posture that could not
    reach its cue) is still found where the cue's own track puts it, when the prediction's window
    holds nothing; where that window holds the tip, the prediction is what is used."""
    from handposture.cues import CuePrediction

    img, tips, palm = scene
    tracker = CueTracker(model, (640, 480))
    tracker.update(img)
    far = np.full((8, 2), np.nan)
    far[3 + 2] = tips[2] + [0.0, 90.0]          # the middle tip predicted 90 px below its cue
    cues = tracker.update(img, CuePrediction(far))
    assert cues.tip_seen[2]
    assert np.linalg.norm(cues.tip_uv_px[2] - tips[2]) < 0.25
    # Without the last frame's sighting there is no own track: the far window finds nothing.
    fresh = CueTracker(model, (640, 480))
    fresh.update(img)
    fresh.lost[3 + 2] = 1
    cues = fresh.update(img, CuePrediction(far))
    assert not cues.tip_seen[2]


def test_without_the_three_palm_dots_no_tip_is_searched(model, scene):
    img, tips, palm = scene
    tracker = CueTracker(model, (640, 480))
    assert tracker.update(img).seen.all()
    glove = tuple(int(v) for v in model.glove_color_rgb[::-1])
    two_dots = img.copy()
    _disk(two_dots, palm[2], 9.0, glove)       # the palm turned away: a frame without a pose
    cues = tracker.update(two_dots)
    assert cues.palm_seen.sum() == 2 and not cues.tip_seen.any()
    cues = tracker.update(img)                 # the dots back: the tips are found again
    assert cues.seen.all()
    assert np.max(np.linalg.norm(cues.tip_uv_px - tips, axis=1)) < 0.25
