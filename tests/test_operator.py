"""Operator variation (speed, hesitation, tremor) and the object's yaw in the grasp trials."""

import math
from dataclasses import replace

import numpy as np
import pytest

from handposture.camera import PinholeCamera
from handposture.track import TrackFrame
from robots.scene import Box, default_scene
from servo.errors import DesiredTrajectoryError
from servo.experiments.grasp_judgement import grasp_pose
from servo.experiments.trial_config import TrialConfig
from servo.experiments.trials import run_trials, trial_grasp, trial_operator
from servo.teleop.demonstration import DemonstrationPlan, make_demonstration
from servo.teleop.desired import desired_from_track
from servo.teleop.mapping import load_setup
from servo.teleop.operator import (
    OperatorRanges,
    OperatorStyle,
    draw_operator,
    reach_profile,
    timed_plan,
    tremor_m,
)

CAM = PinholeCamera(np.array([[800.0, 0, 319.5], [0, 800.0, 239.5], [0, 0, 1]]), np.zeros(5), 640, 480)


def _grasp(x=0.5, y=0.0, z=0.06):
    G = np.eye(4)
    G[:3, :3] = np.diag([1.0, -1.0, -1.0])
    G[:3, 3] = [x, y, z]
    return G


def test_tremor_has_the_stated_rms_and_lies_in_its_band():
    style = draw_operator(np.random.default_rng(3), replace(OperatorRanges(), tremor_m=(0.002, 0.002)))
    t = np.arange(0, 60.0, 1 / 200.0)
    d = tremor_m(t, style)
    rms = math.sqrt(np.mean(np.sum(d ** 2, axis=1)))
    assert rms == pytest.approx(0.002, rel=0.05)
    spectrum = np.abs(np.fft.rfft(d, axis=0)) ** 2
    freqs = np.fft.rfftfreq(t.size, 1 / 200.0)
    band = (freqs >= 6.0) & (freqs <= 12.0)
    assert spectrum[band].sum() / spectrum.sum() > 0.99
    assert np.all(tremor_m(t, OperatorStyle()) == 0.0)


def test_a_hesitation_stops_the_reach_once_and_ends_where_the_plain_reach_ends():
    style = OperatorStyle(hesitation_at=0.6, hesitation_s=0.3)
    reach_s = 1.6 + 0.3
    t = np.linspace(0.0, 2.5, 2501)
    s = reach_profile(t, reach_s, style)
    assert s[0] == 0.0 and s[-1] == pytest.approx(1.0)
    assert np.all(np.diff(s) >= -1e-12)
    t1 = 0.6 * 1.6
    paused = (t > t1 + 1e-3) & (t < t1 + 0.3 - 1e-3)
    np.testing.assert_allclose(s[paused], 0.6, atol=1e-9)
    # Still at rest at both ends of the pause (minimum-jerk segments), moving in between.
    ds = np.gradient(s, t)
    assert abs(ds[np.searchsorted(t, t1)]) < 1e-2 and ds[np.searchsorted(t, t1 / 2)] > 0.1
    np.testing.assert_allclose(reach_profile(t, 1.6, OperatorStyle()),
                               np.clip(t / 1.6, 0, 1) ** 3 * (10 + np.clip(t / 1.6, 0, 1)
                                                               * (-15 + 6 * np.clip(t / 1.6, 0, 1))))


def test_speed_and_hesitation_retime_the_plan():
    plan = DemonstrationPlan()
    timed = timed_plan(plan, OperatorStyle(speed=1.25, hesitation_at=0.5, hesitation_s=0.2))
    assert timed.reach_s == pytest.approx(plan.reach_s / 1.25 + 0.2)
    assert timed.close_s == pytest.approx(plan.close_s / 1.25)
    assert timed.pause_s == plan.pause_s and timed.hold_s == plan.hold_s


def test_drawn_operators_stay_in_their_ranges_and_absurd_ones_are_refused():
    ranges = OperatorRanges()
    styles = [draw_operator(np.random.default_rng(k), ranges) for k in range(200)]
    speeds = [s.speed for s in styles]
    assert ranges.speed[0] <= min(speeds) and max(speeds) <= ranges.speed[1]
    hesitating = [s for s in styles if s.hesitates]
    assert 0.35 < len(hesitating) / len(styles) < 0.65
    assert all(ranges.hesitation_s[0] <= s.hesitation_s <= ranges.hesitation_s[1] for s in hesitating)
    assert all(ranges.tremor_m[0] <= s.tremor_m <= ranges.tremor_m[1] for s in styles)
    for bad in (dict(speed=0.0), dict(speed=math.nan), dict(tremor_m=0.05), dict(hesitation_at=1.0),
                dict(hesitation_s=-0.1)):
        with pytest.raises(DesiredTrajectoryError):
            OperatorStyle(**bad)


def test_a_trembling_operator_moves_the_wrist_by_the_tremor_and_the_desired_pose_with_it(model):
    # No smoothing and no tip fusion (whose static-pinch estimate lags the closing by a millimetre):
    # the frame-by-frame mapping alone.
    setup = replace(load_setup(), hand_smoothing_s=0.0, axis_min_gap_m=0.0, axis_smoothing_s=0.0)
    plain = make_demonstration(model, CAM, setup, _grasp(), 0.07, np.random.default_rng(5))
    style = OperatorStyle(tremor_m=0.002, tremor_hz=((7.0, 9.0, 11.0),) * 3,
                          tremor_phase_rad=((0.0, 1.0, 2.0), (0.5, 1.5, 2.5), (0.2, 0.4, 0.6)))
    shaky = make_demonstration(model, CAM, setup, _grasp(), 0.07, np.random.default_rng(5), operator=style)
    t = np.arange(len(plain.sequence)) / plain.sequence.fps
    np.testing.assert_allclose(shaky.sequence.translations_m - plain.sequence.translations_m,
                               tremor_m(t, style), atol=1e-12)
    # Perfect tracking of the trembling hand still maps exactly onto its desired poses.
    fingers, markers = shaky.sequence.points_camera(model)
    frames = [TrackFrame(frame=i, time_s=shaky.sequence.time_s(i), ok=True, posture=shaky.sequence.posture(i),
                         points_camera_m=fingers[i], markers_camera_m=markers[i])
              for i in range(len(shaky.sequence))]
    desired = desired_from_track(frames, model, setup, (0.0, 0.08), CAM)
    tracked = np.array(desired.sources) == "tracked"
    np.testing.assert_allclose(desired.positions_m[tracked], shaky.transform_tcp_to_world[tracked, :3, 3],
                               atol=1e-9)


def test_a_yawed_box_turns_its_corners_and_its_grasp():
    box = Box(np.array([0.5, 0.0, 0.1]), np.array([0.04, 0.04, 0.1]), yaw_rad=math.radians(30))
    c, s = math.cos(math.radians(30)), math.sin(math.radians(30))
    corner = np.array([0.02, 0.02, 0.05])
    expected = box.center_m + np.array([c * corner[0] - s * corner[1], s * corner[0] + c * corner[1], 0.05])
    assert any(np.allclose(p, expected) for p in box.corners())
    G = grasp_pose(box, default_scene("panda").table, TrialConfig())
    # Closing across the box's faces: the TCP y is the box's -y, turned by the yaw; approach down.
    np.testing.assert_allclose(G[:3, 1], [s, -c, 0.0], atol=1e-12)
    np.testing.assert_allclose(G[:3, 2], [0.0, 0.0, -1.0], atol=1e-12)
    with pytest.raises(Exception, match="yaw_rad"):
        Box(np.zeros(3), np.ones(3), yaw_rad=math.inf)


def test_trials_draw_yaw_and_operator_per_seed_and_report_them():
    config = TrialConfig(feature_sets=("3",), vision="truth")
    yaws = [math.degrees(trial_grasp(seed, config)[1].yaw_rad) for seed in range(20)]
    assert all(-45.0 <= y <= 45.0 for y in yaws) and np.std(yaws) > 10.0
    assert trial_grasp(3, replace(config, object_yaw_deg=(0.0, 0.0)))[1].yaw_rad == 0.0
    # The other draws of a trial do not depend on the yaw or the operator.
    a, b = trial_grasp(3, config)[1], trial_grasp(3, replace(config, object_yaw_deg=(0.0, 0.0)))[1]
    np.testing.assert_array_equal(a.center_m, b.center_m)
    assert trial_operator(3, replace(config, operator=None)) == OperatorStyle()
    (result,) = run_trials([4], config)
    style = trial_operator(4, config)
    assert result.operator_speed == style.speed and result.operator_tremor_mm == 1000 * style.tremor_m
    assert result.object_yaw_deg == pytest.approx(math.degrees(trial_grasp(4, config)[1].yaw_rad))
    assert not result.failed, result.reason
