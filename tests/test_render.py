"""The synthetic glove camera: truth against FK and projection, occlusion, colours, determinism."""

import cv2
import numpy as np
import pytest

from handposture.errors import HandPostureError
from handposture.kinematics import hand_points_camera
from handposture.model import FINGER_NAMES
from handposture.posture import HandPosture, WristPose
from handposture.render import (
    LABEL_GLOVE,
    LABEL_TIP0,
    OCCLUSION_THRESHOLD,
    VISIBILITY_KEYS,
    GloveRenderer,
    RenderOptions,
    default_camera,
    render_kind,
    render_posture,
    render_sequence,
)
from handposture.sequences import BASE_VIEW_ROTATION, make_sequence
from handposture.track import TrackFrame

FLIP_PALM = np.diag([1.0, -1.0, -1.0])  # half a turn about the hand's X axis: palm to the camera


@pytest.fixture(scope="module")
def camera():
    return default_camera()


def posture_at(model, R, angles, depth=0.4):
    """A posture whose hand centre (about 9 cm along X from C) sits on the optical axis."""
    t = np.array([0.0, 0.0, depth]) - R @ np.array([0.09, 0.0, 0.0])
    return HandPosture(WristPose(R, t), angles)


def open_angles(model):
    q = model.rest_rad.copy()
    q[:, 1:] = np.radians(5.0)
    return q


def test_truth_is_forward_kinematics_projected(model, camera):
    seq = make_sequence("wander", model, camera, 12, seed=2)
    renderer = GloveRenderer(model, camera, seed=2)
    for i in (0, 5, 11):
        truth = renderer.render(seq.posture(i), frame=i, time_s=seq.time_s(i)).truth
        fingers, markers = hand_points_camera(model, seq.rotations[i], seq.translations_m[i],
                                              seq.angles_rad[i])
        assert np.allclose(truth.points_camera_m, fingers, atol=1e-12)
        assert np.allclose(truth.markers_camera_m, markers, atol=1e-12)
        # Cues are the projected centres of every marker (camera.project includes the distortion).
        assert np.allclose(truth.palm_cues_px, camera.project(markers), atol=1e-9)
        assert np.allclose(truth.tip_cues_px, camera.project(fingers[:, 3]), atol=1e-9)
        assert truth.frame == i and truth.ok
        assert set(truth.visible) == set(VISIBILITY_KEYS)
        assert truth.occluded == tuple(n for n in FINGER_NAMES if truth.visible[n] < OCCLUSION_THRESHOLD)
        again = TrackFrame.from_json(truth.to_json(model))
        assert np.allclose(again.palm_cues_px, truth.palm_cues_px)
        assert again.visible == pytest.approx(truth.visible)


def test_open_hand_back_view_everything_visible(model, camera):
    out = render_posture(model, camera, posture_at(model, BASE_VIEW_ROTATION, open_angles(model)),
                         RenderOptions.clean())
    assert all(out.truth.visible[k] > 0.9 for k in VISIBILITY_KEYS), out.truth.visible
    assert out.truth.occluded == ()
    # The white markers really are white at their centres.
    for uv in out.truth.palm_cues_px:
        px = out.image_bgr[int(round(uv[1])), int(round(uv[0]))]
        assert px.min() > 180


def test_tip_behind_a_finger_is_occluded(model, camera):
    # Index and middle straight, both at zero abduction: the index tip lies on the middle finger's
    # axis (the middle finger is longer). Seen from the little-finger side (camera on the -Z side of
    # the hand) the middle finger's glove, thicker than the tip sphere, hides the index tip.
    q = np.zeros((5, 3))
    q[:, 0] = np.clip([np.radians(-45), 0.0, 0.0, np.radians(2), np.radians(10)],
                      model.lower_rad[:, 0], model.upper_rad[:, 0])
    tips = hand_points_camera(model, np.eye(3), np.zeros(3), q)[0][:, 3]
    assert np.linalg.norm(tips[1, 1:]) < 1e-12  # the index tip is on the X axis, like the middle one
    # Hand frame axes in the camera: X -> image up, Z -> away from the camera (camera on the -Z side).
    R = np.column_stack([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    assert np.allclose(np.cross(R[:, 0], R[:, 1]), R[:, 2])
    out = render_posture(model, camera, posture_at(model, R, q), RenderOptions.clean())
    assert out.truth.visible["index"] < 0.05
    assert "index" in out.truth.occluded
    assert out.truth.visible["little"] > 0.9  # the nearest finger's tip is seen
    # The index tip's centre pixel shows something nearer (glove or the ring tip), not the index tip.
    u, v = np.round(out.truth.tip_cues_px[1]).astype(int)
    assert out.labels[v, u] not in (0, LABEL_TIP0 + 1)


def test_fist_seen_from_the_back_hides_the_tips_behind_the_palm(model, camera):
    q = model.rest_rad.copy()
    q[1:, 1] = np.radians(85.0)
    q[1:, 2] = np.radians(100.0)
    out = render_posture(model, camera, posture_at(model, BASE_VIEW_ROTATION, q), RenderOptions.clean())
    for name in ("index", "middle", "ring", "little"):
        assert out.truth.visible[name] < 0.05, out.truth.visible
        assert name in out.truth.occluded
    assert all(out.truth.visible[f"palm{k}"] > 0.9 for k in range(3))


def test_palm_facing_the_camera_hides_the_white_dots(model, camera):
    R = BASE_VIEW_ROTATION @ FLIP_PALM
    # The back normal -Y of the hand points away from the camera here.
    assert (R @ [0.0, -1.0, 0.0])[2] > 0.9
    out = render_posture(model, camera, posture_at(model, R, open_angles(model)), RenderOptions.clean())
    for k in range(3):
        assert out.truth.visible[f"palm{k}"] == 0.0
    assert np.isfinite(out.truth.palm_cues_px).all()  # centres are given, seen or not
    for uv in out.truth.palm_cues_px:
        u, v = np.round(uv).astype(int)
        assert out.labels[v, u] == LABEL_GLOVE  # the palm is drawn over where the dot would be
        assert out.image_bgr[v, u].max() < 120  # dark glove, no white dot
    # No white blob anywhere on the glove.
    glove = out.labels == LABEL_GLOVE
    assert np.count_nonzero(out.image_bgr[glove].min(axis=1) > 180) == 0


def test_tip_colour_at_centre_matches_model(model, camera):
    out = render_posture(model, camera, posture_at(model, BASE_VIEW_ROTATION, open_angles(model)),
                         RenderOptions.clean())
    hsv = cv2.cvtColor(out.image_bgr, cv2.COLOR_BGR2HSV).astype(float)
    for i, finger in enumerate(model.fingers):
        assert out.truth.visible[finger.name] > 0.9
        u, v = np.round(out.truth.tip_cues_px[i]).astype(int)
        want = cv2.cvtColor(np.uint8(finger.tip_color_rgb).reshape(1, 1, 3), cv2.COLOR_RGB2HSV)[0, 0]
        got = hsv[v, u]
        dh = abs(got[0] - float(want[0]))
        assert min(dh, 180 - dh) <= 4, (finger.name, got, want)
        assert got[1] > 0.6 * want[1]


def test_visibility_counts_the_label_image(model, camera):
    out = render_posture(model, camera, posture_at(model, BASE_VIEW_ROTATION, open_angles(model)),
                         RenderOptions.clean())
    # An unoccluded disk of radius r covers about pi r^2 pixels of its own label.
    for i in range(5):
        r = camera.fx * model.tip_radius_m / out.truth.points_camera_m[i, 3, 2]
        count = np.count_nonzero(out.labels == 2 + i)
        assert count == pytest.approx(np.pi * r * r, rel=0.2)


def test_same_seed_same_frames_other_seed_differs(model, camera):
    a = [img for img, _ in render_kind("fist", 4, seed=5)]
    b = [img for img, _ in render_kind("fist", 4, seed=5)]
    c = [img for img, _ in render_kind("fist", 4, seed=6)]
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert not np.array_equal(a[0], c[0])
    assert a[0].shape == (camera.height_px, camera.width_px, 3) and a[0].dtype == np.uint8


def test_noise_and_lighting_change_the_image_not_the_truth(model, camera):
    p = posture_at(model, BASE_VIEW_ROTATION, open_angles(model))
    r = GloveRenderer(model, camera, RenderOptions(light_gain_range=0.3, light_period_s=1.0), seed=1)
    f0, f1 = r.render(p, frame=0, time_s=0.0), r.render(p, frame=1, time_s=0.25)
    assert np.allclose(f0.truth.tip_cues_px, f1.truth.tip_cues_px)
    bg = f0.labels == 0
    assert abs(f0.image_bgr[bg].mean() - f1.image_bgr[bg].mean()) > 3.0  # lighting changed
    same = GloveRenderer(model, camera, RenderOptions(light_gain_range=0.0), seed=1)
    g0, g1 = same.render(p, frame=0), same.render(p, frame=1)
    diff = g0.image_bgr.astype(int) - g1.image_bgr.astype(int)
    assert 1.0 < diff.std() < 10.0  # fresh noise per frame, of a few grey levels


def test_background_has_clutter_but_no_cue_coloured_shapes_except_distractors(model, camera):
    opts = RenderOptions(noise_sigma=0.0, blur_sigma_px=0.0, clutter_shapes=20, distractors=0)
    bg = GloveRenderer(model, camera, opts, seed=3)._background
    hsv = cv2.cvtColor(bg, cv2.COLOR_BGR2HSV).astype(float)
    assert hsv[..., 2].std() > 10  # not a flat wall
    for finger in model.fingers:
        rgb = np.uint8(finger.tip_color_rgb).reshape(1, 1, 3)
        want = float(cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)[0, 0, 0])
        dh = np.abs(hsv[..., 0] - want)
        close = (np.minimum(dh, 180 - dh) < 6) & (hsv[..., 1] > 120) & (hsv[..., 2] > 120)
        assert np.count_nonzero(close) < 50, finger.name


@pytest.mark.parametrize("kwargs", [{"noise_sigma": -1.0}, {"clutter_shapes": 2.5},
                                    {"light_gain_range": 1.5}, {"piece_length_m": 0.0}])
def test_bad_options_raise(kwargs):
    with pytest.raises(HandPostureError, match="render option"):
        RenderOptions(**kwargs)


def test_bad_kind_raises_before_any_frame():
    with pytest.raises(HandPostureError, match="unknown sequence kind"):
        render_kind("salute", 3)


def test_images_without_the_truth_are_the_same_images(model, camera):
    seq = make_sequence("wave", model, camera, 6, seed=2)
    with_truth = list(render_sequence(seq, model, camera, RenderOptions(), 2))
    without = list(render_sequence(seq, model, camera, RenderOptions(), 2, truth=False))
    assert len(with_truth) == len(without) == 6
    assert all(isinstance(t, TrackFrame) for _, t in with_truth)
    assert all(t is None for _, t in without)
    assert all(np.array_equal(a, b) for (a, _), (b, _) in zip(with_truth, without, strict=True))
