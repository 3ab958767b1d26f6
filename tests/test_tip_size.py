"""The apparent size of a tip sphere (handposture.tip_size): its geometry against the camera's own
projection and the textbook formula, the likelihood, the online scale, and the tracker's use of it."""

import math

import numpy as np

from handposture.camera import PinholeCamera
from handposture.model import FINGER_NAMES
from handposture.tip_size import (
    SizeScale,
    apparent_radius_px,
    size_log_likelihood,
    sphere_gain,
)

R_TIP = 0.009


def _camera(k1: float = 0.0, f: float = 800.0) -> PinholeCamera:
    return PinholeCamera(np.array([[f, 0, 319.5], [0, f, 239.5], [0, 0, 1.0]]), np.array([k1, 0, 0, 0, 0.0]),
                         640, 480)


def test_gain_on_the_optical_axis_is_the_focal_length():
    # On the axis the sphere images as a circle of radius f tan(alpha), sin(alpha) = R / D.
    g = sphere_gain(_camera(), np.array([0.0, 0.0, 1.0]), R_TIP, 0.7)
    assert abs(g - 800.0) < 1e-6 * 800
    D = 0.7
    assert abs(apparent_radius_px(g, D, R_TIP) - 800 * math.tan(math.asin(R_TIP / D))) < 1e-9


def test_gain_off_axis_follows_the_ellipse_of_the_projected_sphere():
    # Off axis by theta the image is an ellipse of semi-axes f tan(a) / cos(theta) (across) and
    # f tan(a) / cos^2(theta) (radial): the mean radius is about their mean.
    for theta_deg in (5.0, 12.0, 20.0):
        th = math.radians(theta_deg)
        ray = np.array([math.sin(th), 0.0, math.cos(th)])
        g = sphere_gain(_camera(), ray, R_TIP, 0.7)
        expected = 800.0 * (1 / math.cos(th) + 1 / math.cos(th) ** 2) / 2
        assert abs(g / expected - 1) < 0.003, theta_deg


def test_apparent_radius_matches_the_projected_silhouette_at_every_distance():
    # g is a property of the line of sight: r(D) from one gain agrees with projecting the
    # silhouette at each distance (with barrel distortion, off axis), to 0.2 %.
    cam = _camera(k1=-0.3)
    ray = np.array([0.25, -0.15, 1.0])
    ray /= np.linalg.norm(ray)
    g = sphere_gain(cam, ray, R_TIP, 0.7)
    for D in (0.4, 0.55, 0.9, 1.2):
        exact = sphere_gain(cam, ray, R_TIP, D) / math.sqrt(D * D / R_TIP ** 2 - 1)
        assert abs(apparent_radius_px(g, D, R_TIP) / exact - 1) < 2e-3, D
    assert np.isnan(apparent_radius_px(g, np.array([R_TIP / 2]), R_TIP)[0])   # inside the sphere


def test_size_likelihood_peaks_at_the_scaled_prediction_and_falls_off_both_ways():
    pred = np.linspace(7.0, 9.0, 201)
    ll = size_log_likelihood(8.4, pred, 1.05)
    k = int(np.argmax(ll))
    assert abs(1.05 * pred[k] - 8.4) < 0.011
    assert ll[k] == 0.0 and np.all(np.diff(ll[:k]) > 0) and np.all(np.diff(ll[k:]) < 0)
    # Heavy-tailed: a prediction 20 % off costs a few units, not hundreds.
    assert -10 < size_log_likelihood(8.4, np.array([8.4 / 1.05 * 1.2]), 1.05)[0] < -2
    assert size_log_likelihood(8.4, np.array([np.nan]), 1.05)[0] == 0.0


def test_size_scale_is_a_bounded_window_median():
    scale = SizeScale(window=50, min_samples=5)
    for r in (1.1, 1.2, np.nan, -1.0, 1.0, 1.05):
        scale.add(r)
    assert scale.samples == 4 and scale.value is None
    scale.add(3.0)   # one wild ratio does not move a median much
    assert scale.value == 1.1
    rng = np.random.default_rng(0)
    for r in 1.07 + 0.01 * rng.standard_normal(1000):
        scale.add(float(r))
    assert scale.samples == 50
    assert abs(scale.value - 1.07) < 0.005
    scale.reset()
    assert scale.samples == 0 and scale.value is None


def test_tracker_calibrates_the_scale_to_the_true_one():
    """On a rendered pinch the online scale lands within 2 % of the true ratio (each seen-whole
    tip's measured radius over its true apparent radius); without the size term it is never
    computed, and the size term keeps the visible tips as close (within a millimetre at the median)."""
    from handposture.model import load_hand_model
    from handposture.render import default_camera, render_kind

    model = load_hand_model()
    camera = default_camera()
    pairs = list(render_kind("pinch", 40, seed=7, model=model, camera=camera))
    trackers = {on: HandTrackerProbe(model, camera, on) for on in (True, False)}
    errors = {True: [], False: []}
    ratios = []
    for i, (img, truth) in enumerate(pairs):
        for on, probe in trackers.items():
            out = probe.tracker.track(img, i, i / 30)
            if not out.ok:
                continue
            for k in range(5):
                if np.all(np.isfinite(out.tip_cues_px[k])) and FINGER_NAMES[k] not in out.occluded:
                    errors[on].append(np.linalg.norm(out.points_camera_m[k, 3] - truth.points_camera_m[k, 3]))
            if on:
                ratios.extend(probe.true_ratios(truth))
    scale = trackers[True].tracker.size_scale
    assert trackers[False].tracker.size_scale.samples == 0
    assert scale.value is not None and len(ratios) >= 20
    assert abs(scale.value / np.median(ratios) - 1) < 0.02
    assert np.median(errors[True]) < np.median(errors[False]) + 0.001


class HandTrackerProbe:
    """A tracker with the last frame's measured tip radii kept, to compare them with the truth."""

    def __init__(self, model, camera, tip_size: bool):
        from handposture.tracker import HandTracker

        self.model, self.camera = model, camera
        self.tracker = HandTracker(model, camera, tip_size=tip_size)
        self.cues = None
        original = self.tracker.cues.update

        def update(*args, **kwargs):
            self.cues = original(*args, **kwargs)
            return self.cues
        self.tracker.cues.update = update

    def true_ratios(self, truth) -> list[float]:
        out = []
        edge = self.cues.edge_radius_px[3:]
        for k in np.nonzero(np.isfinite(edge))[0]:
            p = truth.points_camera_m[k, 3]
            D = float(np.linalg.norm(p))
            g = sphere_gain(self.camera, p / D, self.model.tip_radius_m, D)
            out.append(float(edge[k] / apparent_radius_px(g, D, self.model.tip_radius_m)))
        return out
