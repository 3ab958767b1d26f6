"""Desired gripper trajectory from a posture track: geometry, mapping, bridging, features."""

from dataclasses import replace

import numpy as np
import pytest

from handposture.camera import PinholeCamera
from handposture.posture import HandPosture, WristPose, rotation_angle_deg
from handposture.track import TrackFrame
from servo.errors import DesiredTrajectoryError, SetupFileError
from servo.teleop.desired import desired_from_track, min_jerk, slerp
from servo.teleop.grasp import grasp_sample
from servo.teleop.mapping import load_setup

APERTURE = (0.0, 0.08)


def _frame(model, k, t_m, ok=True, fps=30.0, angles=None):
    R = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])  # palm normal (Y) along +z cam
    q = model.rest_rad.copy() if angles is None else angles
    posture = HandPosture(WristPose(R, t_m), q)
    pts, markers = posture.points_camera(model)
    if not ok:
        return TrackFrame(frame=k, time_s=k / fps, ok=False, reason="palm markers not found")
    return TrackFrame(frame=k, time_s=k / fps, ok=True, posture=posture, points_camera_m=pts,
                      markers_camera_m=markers)


def test_grasp_sample_geometry(model):
    setup = load_setup()
    frame = _frame(model, 0, np.array([0.01, 0.02, 0.6]))
    mapping = setup.transform_handcam_to_robot(None)
    s = grasp_sample(frame, model, setup, mapping, APERTURE)
    thumb, index = frame.points_camera_m[0, 3], frame.points_camera_m[1, 3]
    M, R_map = mapping
    np.testing.assert_allclose(s.position_m, M[:3, :3] @ ((thumb + index) / 2) + M[:3, 3], atol=1e-12)
    np.testing.assert_allclose(s.rotation @ s.rotation.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(s.rotation) == pytest.approx(1.0)
    y_cam = (index - thumb) / np.linalg.norm(index - thumb)
    np.testing.assert_allclose(s.rotation[:, 1], R_map @ y_cam, atol=1e-12)
    # Approach: the palm normal made orthogonal to the closing axis -> positive dot product with it.
    palm_world = R_map @ frame.posture.wrist.rotation[:, 1]
    assert s.rotation[:, 2] @ palm_world > 0.5
    gap = np.linalg.norm(index - thumb) - 2 * model.tip_radius_m
    assert s.aperture_m == pytest.approx(np.clip(gap, *APERTURE))


def test_mapping_scale_and_offset(tmp_path, model):
    path = tmp_path / "setup.toml"
    path.write_text("[mapping]\nscale = 2.0\noffset_m = [1.0, 2.0, 3.0]\nrotation_deg = [0.0, 0.0, 90.0]\n"
                    "[hand_camera]\nposition_m = [0.0, 0.0, 0.0]\nlook_at_m = [0.0, 0.0, 1.0]\n"
                    "up = [0.0, -1.0, 0.0]\n")
    setup = load_setup(path)
    np.testing.assert_allclose(setup.transform_handcam_to_operator, np.eye(4), atol=1e-12)
    M, R = setup.transform_handcam_to_robot(None)
    p = np.array([0.1, 0.2, 0.3])
    Rz = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    np.testing.assert_allclose(M[:3, :3] @ p + M[:3, 3], [1.0, 2.0, 3.0] + 2.0 * Rz @ p, atol=1e-12)
    np.testing.assert_allclose(R, Rz, atol=1e-12)
    # A hand camera calibration with a pose overrides the setup's default pose.
    T = np.eye(4)
    T[:3, 3] = [0.5, 0.0, 0.0]
    cam = PinholeCamera(np.array([[800.0, 0, 320], [0, 800, 240], [0, 0, 1]]), np.zeros(5), 640, 480, T)
    M2, _ = setup.transform_handcam_to_robot(cam)
    np.testing.assert_allclose(M2[:3, 3], [1.0, 2.0, 3.0] + 2.0 * Rz @ [0.5, 0, 0], atol=1e-12)


def test_bad_setup_files(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text("[mapping]\nscale = -1.0\n")
    with pytest.raises(SetupFileError, match="mapping.scale.*positive"):
        load_setup(path)
    path.write_text("[mapping]\nscael = 1.0\n")
    with pytest.raises(SetupFileError, match="mapping.scael.*unknown key"):
        load_setup(path)
    path.write_text("[mapping]\noffset_m = [1.0, 2.0]\n")
    with pytest.raises(SetupFileError, match="offset_m"):
        load_setup(path)
    path.write_text("not = = toml")
    with pytest.raises(SetupFileError, match="not valid TOML"):
        load_setup(path)
    with pytest.raises(SetupFileError, match="not found"):
        load_setup(tmp_path / "none.toml")


def test_gaps_are_bridged_smoothly(model):
    setup = load_setup()
    frames = []
    for k in range(40):
        t = np.array([0.0, 0.0, 0.5 + 0.002 * k])
        frames.append(_frame(model, k, t, ok=not (10 <= k < 20)))
    d = desired_from_track(frames, model, setup, APERTURE)
    assert d.sources[10:20] == ("bridged",) * 10
    assert d.sources[9] == "tracked" and d.sources[20] == "tracked"
    # Monotone between the two good samples, on the segment joining them.
    z = d.positions_m[9:21]
    step = np.diff(z, axis=0)
    direction = (z[-1] - z[0]) / np.linalg.norm(z[-1] - z[0])
    assert np.all(step @ direction >= -1e-12)
    np.testing.assert_allclose(np.cross(z - z[0], direction), 0, atol=1e-9)
    # Leading frames that are not ok are held at the first good pose.
    frames[0] = _frame(model, 0, np.zeros(3), ok=False)
    d2 = desired_from_track(frames, model, setup, APERTURE)
    assert d2.sources[0] == "held"
    np.testing.assert_allclose(d2.positions_m[0], d2.positions_m[1])


def test_outlier_dropped_and_jump_blended(model):
    setup = load_setup()
    base = np.array([0.0, 0.0, 0.5])
    frames = [_frame(model, k, base) for k in range(30)]
    frames[12] = _frame(model, 12, base + [0.1, 0.0, 0.0])  # a one-frame glitch of 10 cm
    d = desired_from_track(frames, model, setup, APERTURE)
    assert d.sources[12] == "bridged"
    np.testing.assert_allclose(d.positions_m[12], d.positions_m[11], atol=1e-12)
    # A real jump: the hand is at a new place from frame 15 on.
    frames = [_frame(model, k, base + ([0.2, 0.0, 0.0] if k >= 15 else 0.0)) for k in range(60)]
    d = desired_from_track(frames, model, setup, APERTURE)
    speed = np.linalg.norm(np.diff(d.positions_m, axis=0), axis=1) / np.diff(d.times_s)
    assert speed.max() <= setup.max_speed_m_s * 1.0001
    assert "bridged" in d.sources[15:]
    np.testing.assert_allclose(d.positions_m[-1] - d.positions_m[0],
                               setup.transform_handcam_to_robot(None)[0][:3, :3] @ [0.2, 0, 0], atol=1e-12)


def test_no_ok_frame_is_a_clear_error(model):
    frames = [_frame(model, k, np.zeros(3), ok=False) for k in range(5)]
    with pytest.raises(DesiredTrajectoryError, match="no frame of the track has a usable hand posture"):
        desired_from_track(frames, model, load_setup(), APERTURE)


def test_sample_interpolates_knots_with_continuous_velocity(model):
    setup = load_setup()
    frames = [_frame(model, k, np.array([0.05 * np.sin(k / 6), 0.0, 0.5 + 0.003 * k])) for k in range(30)]
    d = desired_from_track(frames, model, setup, APERTURE)
    T, ap = d.sample(d.times_s)
    np.testing.assert_allclose(T[:, :3, 3], d.positions_m, atol=1e-12)
    assert np.all(rotation_angle_deg(T[:, :3, :3], d.rotations) < 1e-5)
    np.testing.assert_allclose(ap, d.apertures_m, atol=1e-12)
    # C1 at the knots: the velocity just before a knot equals the velocity just after it.
    h = 1e-6
    knots = d.times_s[5:25]
    before = (d.sample(knots)[0][:, :3, 3] - d.sample(knots - h)[0][:, :3, 3]) / h
    after = (d.sample(knots + h)[0][:, :3, 3] - d.sample(knots)[0][:, :3, 3]) / h
    np.testing.assert_allclose(before, after, atol=1e-3)


def test_hand_frame_smoothing_removes_tip_depth_noise(model):
    """Noise along the index tip's line of sight (the tracker's ambiguity) is averaged out.

    A Gaussian of standard deviation 0.15 s at 30 frames/s averages about 2 sqrt(pi) 4.5 = 16 frames,
    so the axis error should drop about four-fold; the test asks for two.
    """
    rng = np.random.default_rng(7)
    frames, clean = [], []
    for k in range(150):
        f = _frame(model, k, np.array([0.0, 0.0, 0.5 + 0.001 * np.sin(k / 20)]))
        clean.append(f)
        pts = f.points_camera_m.copy()
        ray = pts[1, 3] / np.linalg.norm(pts[1, 3])
        pts[1, 3] += rng.normal(0.0, 0.012) * ray
        frames.append(TrackFrame(frame=k, time_s=f.time_s, ok=True, posture=f.posture, points_camera_m=pts,
                                 markers_camera_m=f.markers_camera_m))
    # No jump detection and no tip fusion here: compare the short smoothing alone.
    base = replace(load_setup(), max_speed_m_s=100.0, max_angular_speed_rad_s=1000.0, axis_smoothing_s=0.0)
    truth = desired_from_track(clean, model, base, APERTURE)
    raw = desired_from_track(frames, model, replace(base, hand_smoothing_s=0.0), APERTURE)
    smooth = desired_from_track(frames, model, replace(base, hand_smoothing_s=0.15), APERTURE)
    inner = slice(15, -15)
    err_raw = np.median(rotation_angle_deg(raw.rotations, truth.rotations)[inner])
    err_smooth = np.median(rotation_angle_deg(smooth.rotations, truth.rotations)[inner])
    assert err_smooth < 0.5 * err_raw
    pos_raw = np.linalg.norm(raw.positions_m - truth.positions_m, axis=1)[inner]
    pos_smooth = np.linalg.norm(smooth.positions_m - truth.positions_m, axis=1)[inner]
    assert np.median(pos_smooth) < 0.5 * np.median(pos_raw)
    assert load_setup().hand_smoothing_s > 0  # on by default


def test_min_jerk_and_slerp():
    tau = np.linspace(0, 1, 11)
    s = min_jerk(tau)
    assert s[0] == 0 and s[-1] == 1 and np.all(np.diff(s) >= 0)
    Ra = np.eye(3)
    c, sn = np.cos(1.0), np.sin(1.0)
    Rb = np.array([[c, -sn, 0], [sn, c, 0], [0, 0, 1]])
    half = slerp(Ra, Rb, 0.5)
    assert rotation_angle_deg(Ra, half) == pytest.approx(np.degrees(0.5))


@pytest.mark.parametrize(("lost", "moved_m"), [(9, 0.19), (90, 1.2)])
def test_bridges_keep_under_the_speed_limit(model, lost, moved_m):
    """Frames lost, then the hand further on: the bridge's peak speed stays under the limit.

    (Blending over the gap's own length peaked at 15/8 the mean speed: 1.07 m/s for a 0.6 m/s limit;
    a gap longer than max_gap_s was blended over max_gap_s whatever the distance.)
    """
    setup = load_setup()
    base = np.array([0.0, 0.0, 0.5])
    frames = []
    for k in range(lost + 60):
        shifted = k >= 10 + lost
        frames.append(_frame(model, k, base + ([moved_m, 0.0, 0.0] if shifted else 0.0),
                             ok=not (10 <= k < 10 + lost)))
    d = desired_from_track(frames, model, setup, APERTURE)
    t = np.arange(d.times_s[0], d.times_s[-1], 1e-3)
    p = d.sample(t)[0][:, :3, 3]
    speed = np.linalg.norm(np.diff(p, axis=0), axis=1) / 1e-3
    assert speed.max() <= 1.02 * setup.max_speed_m_s
    np.testing.assert_allclose(np.linalg.norm(d.positions_m[-1] - d.positions_m[0]), moved_m, rtol=1e-9)


def _timed(frame, time_s):
    return replace(frame, time_s=time_s)


def test_a_time_jump_is_refused_before_sampling(model):
    """Issue 14: frames shifted by +1e6 s made servo allocate the whole duration (24 GB)."""
    frames = [_frame(model, k, np.array([0.0, 0.0, 0.5])) for k in range(90)]
    frames = [_timed(f, f.time_s + (1e6 if f.frame >= 45 else 0.0)) for f in frames]
    with pytest.raises(DesiredTrajectoryError, match=r"spans 1e\+06 s, more than the 3600 s limit.*"
                                                      r"between frames 44 and 45.*--allow-long-track"):
        desired_from_track(frames, model, load_setup(), APERTURE)
    # With the override the trajectory is made (sampling it at 100 Hz is the caller's choice).
    d = desired_from_track(frames, model, load_setup(), APERTURE, check_timing=False)
    assert d.duration_s > 1e6


def test_millisecond_time_stamps_are_refused(model):
    frames = [_frame(model, k, np.array([0.0, 0.0, 0.5])) for k in range(30)]
    frames = [_timed(f, 1000 * f.time_s) for f in frames]
    with pytest.raises(DesiredTrajectoryError, match="median frame interval is 33.3.* milliseconds"):
        desired_from_track(frames, model, load_setup(), APERTURE)


def test_sample_in_chunks_equals_sample_at_once(model, monkeypatch):
    import servo.teleop.desired as desired_module

    frames = [_frame(model, k, np.array([0.05 * np.sin(k / 6), 0.01 * k, 0.5])) for k in range(30)]
    d = desired_from_track(frames, model, load_setup(), APERTURE)
    times = np.linspace(-0.1, 1.1, 1001)
    T_all, ap_all = d.sample(times)
    monkeypatch.setattr(desired_module, "SAMPLE_CHUNK", 64)
    T_chunks, ap_chunks = d.sample(times)
    np.testing.assert_array_equal(T_chunks, T_all)
    np.testing.assert_array_equal(ap_chunks, ap_all)
    assert np.all(T_all[:, 3] == [0, 0, 0, 1])


def test_the_closing_axis_is_averaged_over_the_longer_window_and_the_aperture_is_not():
    """Gap directions scattered about a fixed axis, the gap closing from 8 to 4 cm over 2 s: with
    axis_sigma_s the direction's error shrinks while the length still follows the closing."""
    from servo.teleop.grasp import HandGrasp, smooth_hand_grasps

    rng = np.random.default_rng(3)
    times = np.arange(90) / 30.0
    axis = np.array([0.0, 0.3, 1.0]) / np.linalg.norm([0.0, 0.3, 1.0])
    lengths = np.interp(times, [0.0, 1.0, 2.0, 3.0], [0.08, 0.08, 0.04, 0.04])
    grasps = []
    for L in lengths:
        d = axis + rng.normal(0.0, 0.15, 3)
        grasps.append(HandGrasp(np.eye(3), np.zeros(3), np.zeros(3), L * d / np.linalg.norm(d), 1.0))

    def angles(gs):
        u = np.array([g.gap_hand_m / np.linalg.norm(g.gap_hand_m) for g in gs])
        return np.degrees(np.arccos(np.clip(u @ axis, -1, 1)))

    short = smooth_hand_grasps(times, grasps, 0.15)
    long = smooth_hand_grasps(times, grasps, 0.15, axis_sigma_s=1.0)
    assert np.median(angles(long)) < 0.5 * np.median(angles(short))
    np.testing.assert_allclose([np.linalg.norm(g.gap_hand_m) for g in long],
                               [np.linalg.norm(g.gap_hand_m) for g in short], rtol=1e-12)
    assert np.linalg.norm(long[80].gap_hand_m) < 0.045 < 0.075 < np.linalg.norm(long[10].gap_hand_m)
