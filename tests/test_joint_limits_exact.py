"""The QP keeps the joints inside their URDF range exactly, not only to the solver's tolerance."""

import numpy as np

from handposture.model import load_hand_model
from handposture.track import load_track
from robots.arm import load_arm
from robots.scene import default_scene
from servo.experiments.trial_config import TrialConfig
from servo.experiments.trials import servo_desired
from servo.teleop.desired import desired_from_track
from servo.teleop.mapping import setup_from_dict


def test_hand_beyond_reach_drives_joints_to_their_limits_not_past(data_dir):
    # A glove camera in front of the operator: the wandering sample hand asks for poses the Panda
    # cannot all reach, so joints run into their limits (185 steps past them, by ~1e-6 rad, before
    # the command was clipped onto the box constraints).
    from servo.teleop.mapping import _default_dict

    data = _default_dict()
    data["hand_camera"] = {"position_m": [-0.5, 0.0, -0.4], "look_at_m": [0.0, 0.0, -0.4],
                           "up": [0.0, 0.0, 1.0]}
    setup = setup_from_dict(data)
    arm = load_arm("panda")
    frames = load_track(data_dir / "sample_wander" / "truth.jsonl")
    desired = desired_from_track(frames, load_hand_model(), setup, (0.0, 0.08))
    log = servo_desired(desired, arm, default_scene("panda"), "3", TrialConfig())
    lo, hi = arm.limits.lower_rad, arm.limits.upper_rad
    at_limit = np.isclose(log.q, lo, atol=1e-3) | np.isclose(log.q, hi, atol=1e-3)
    assert at_limit.any(), "the test needs a trajectory that reaches a joint limit"
    assert np.all(log.q >= lo) and np.all(log.q <= hi)
    assert log.joint_limit_violations == 0
