"""Demonstrations are made backwards from the grasp: forwards through the mapping they land on it."""

from dataclasses import replace

import numpy as np
import pytest

from handposture.camera import PinholeCamera
from handposture.track import TrackFrame
from servo.errors import DesiredTrajectoryError
from servo.teleop.demonstration import make_demonstration
from servo.teleop.desired import desired_from_track
from servo.teleop.mapping import load_setup

CAM = PinholeCamera(np.array([[800.0, 0, 319.5], [0, 800.0, 239.5], [0, 0, 1]]), np.zeros(5), 640, 480)


def _grasp(x, y, z=0.06):
    G = np.eye(4)
    G[:3, :3] = np.diag([1.0, -1.0, -1.0])  # approach down, closing along world -y
    G[:3, 3] = [x, y, z]
    return G


def _truth_frames(model, seq):
    fingers, markers = seq.points_camera(model)
    return [TrackFrame(frame=i, time_s=seq.time_s(i), ok=True, posture=seq.posture(i),
                       points_camera_m=fingers[i], markers_camera_m=markers[i]) for i in range(len(seq))]


@pytest.mark.parametrize("seed", [0, 1])
def test_demonstration_maps_back_onto_the_desired_poses(model, seed):
    # The exact inverse: no smoothing or fusion of the grasp geometry, no holding of the closing axis.
    setup = replace(load_setup(), hand_smoothing_s=0.0, axis_min_gap_m=0.0, axis_smoothing_s=0.0)
    G = _grasp(0.5, 0.05 * seed)
    demo = make_demonstration(model, CAM, setup, G, 0.07, np.random.default_rng(seed))
    desired = desired_from_track(_truth_frames(model, demo.sequence), model, setup, (0.0, 0.08), CAM)
    before = desired.times_s < demo.closing_time_s
    # The fast turn of the thumb-index axis as the tips meet may be bridged; the reach never is.
    assert set(np.array(desired.sources)[before]) == {"tracked"}
    tracked = np.array(desired.sources) == "tracked"
    np.testing.assert_allclose(desired.positions_m[tracked], demo.transform_tcp_to_world[tracked, :3, 3],
                               atol=1e-9)
    np.testing.assert_allclose(desired.rotations[tracked], demo.transform_tcp_to_world[tracked, :3, :3],
                               atol=1e-9)
    # It ends at the grasp, with the pinch open until closing time and closed at the end.
    np.testing.assert_allclose(desired.positions_m[before][-1], G[:3, 3], atol=1e-9)
    np.testing.assert_allclose(desired.apertures_m[before], 0.07, atol=1e-3)
    assert desired.apertures_m[-1] < 0.005
    # With the default setup the grasp pose stops moving once the tips are close.
    held = desired_from_track(_truth_frames(model, demo.sequence), model,
                              replace(load_setup(), hand_smoothing_s=0.0), (0.0, 0.08), CAM)
    late = held.apertures_m < 0.04 - 2 * model.tip_radius_m
    assert late.sum() > 3
    axes = held.rotations[late][:, :, 1]
    np.testing.assert_allclose(axes - axes[0], 0.0, atol=1e-9)
    np.testing.assert_allclose(held.positions_m[late] - held.positions_m[late][0], 0.0, atol=1e-9)
    # The wrist is held still while the pinch closes.
    closing = demo.sequence.translations_m[before.sum():]
    np.testing.assert_allclose(closing - closing[0], 0.0, atol=1e-12)
    # With the default smoothing the reach is unchanged (the grasp geometry is constant there), but
    # for the frames within a few smoothing widths of the closing.
    smooth = desired_from_track(_truth_frames(model, demo.sequence), model, load_setup(), (0.0, 0.08), CAM)
    early = desired.times_s < demo.closing_time_s - 4 * load_setup().hand_smoothing_s
    np.testing.assert_allclose(smooth.positions_m[early], desired.positions_m[early], atol=1e-7)


def test_demonstration_out_of_view_is_a_clear_error(model):
    with pytest.raises(DesiredTrajectoryError, match="glove camera"):
        make_demonstration(model, CAM, load_setup(), _grasp(1.5, 0.8), 0.07, np.random.default_rng(0))
