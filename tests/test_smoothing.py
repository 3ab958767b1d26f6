"""One Euro filter: less jitter at rest, little lag on fast motion, constant-velocity prediction."""

import numpy as np

from handposture.posture import HandPosture, WristPose
from handposture.smoothing import OneEuroFilter, PostureSmoother


def test_one_euro_smooths_rest_and_follows_fast_motion():
    rng = np.random.default_rng(0)
    f = OneEuroFilter(1.0, 2.0)
    t = np.arange(300) / 30.0
    noise = rng.normal(scale=0.01, size=300)
    out = np.array([f(np.array([x]), ti)[0] for x, ti in zip(noise, t, strict=True)])
    assert np.std(out[30:]) < 0.5 * np.std(noise[30:])
    f.reset()
    ramp = 3.0 * t  # 3 rad/s
    out = np.array([f(np.array([x]), ti)[0] for x, ti in zip(ramp, t, strict=True)])
    lag = ramp[100:] - out[100:]
    assert np.max(np.abs(lag)) < 0.1  # far less than a fixed 1 Hz low-pass (v tau = 0.48 rad)
    pred = f.predict(t[-1] + 1 / 30)
    assert abs(pred[0] - 3.0 * (t[-1] + 1 / 30)) < 0.1


def test_posture_smoother_predicts_rotation():
    import cv2

    s = PostureSmoother()
    for k in range(30):
        R = cv2.Rodrigues(np.array([0.0, 0.0, 0.05 * k]))[0]
        s.update(HandPosture(WristPose(R, [0.0, 0.0, 0.5]), np.zeros((5, 3))), k / 30)
    p = s.predict(30 / 30)
    R_true = cv2.Rodrigues(np.array([0.0, 0.0, 0.05 * 30]))[0]
    from handposture.posture import rotation_angle_deg

    assert rotation_angle_deg(p.wrist.rotation, R_true) < 1.0


def test_posture_smoother_rotation_lag_and_rest_jitter():
    """Default wrist filter: under 1.5 degrees of lag on a 3 rad/s turn, rest jitter at least halved."""
    import cv2

    from handposture.posture import rotation_angle_deg

    rng = np.random.default_rng(0)
    s = PostureSmoother()
    noisy, out = [], []
    for k in range(300):
        R = cv2.Rodrigues(rng.normal(size=3) * np.radians(0.3))[0]
        p = s.update(HandPosture(WristPose(R, [0.0, 0.0, 0.5]), np.zeros((5, 3))), k / 30)
        if k > 30:
            noisy.append(rotation_angle_deg(R, np.eye(3)))
            out.append(rotation_angle_deg(p.wrist.rotation, np.eye(3)))
    assert np.mean(out) < 0.55 * np.mean(noisy)
    s = PostureSmoother()
    lag = []
    for k in range(60):
        R = cv2.Rodrigues(np.array([0.0, 0.0, 0.1 * k]))[0]
        p = s.update(HandPosture(WristPose(R, [0.0, 0.0, 0.5]), np.zeros((5, 3))), k / 30)
        if k > 20:
            lag.append(rotation_angle_deg(p.wrist.rotation, R))
    assert np.mean(lag) < 1.5
