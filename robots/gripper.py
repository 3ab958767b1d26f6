"""The gripper's fingers, driven by a commanded aperture.

The aperture is the distance between the fingers, metres. For a gripper with prismatic finger joints
(Panda) it is the sum of the finger joint positions, its range and speed are those of the URDF joint
limits (each finger moves ``aperture / n_fingers``). A gripper without finger joints (the UR5 gripper of
example-robot-data has fixed fingers) has a fixed aperture range from the data file.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Gripper:
    """Fingers of an arm.

    Attributes
    ----------
    finger_joints:
        Names of the prismatic finger joints in the full model (may be empty).
    finger_q_index:
        Index of each finger joint in the full model's configuration vector.
    aperture_min_m, aperture_max_m:
        Aperture range, metres.
    speed_m_s:
        Largest aperture rate, m/s (sum of the finger velocity limits).
    """

    finger_joints: tuple[str, ...]
    finger_q_index: tuple[int, ...]
    aperture_min_m: float
    aperture_max_m: float
    speed_m_s: float

    def clip(self, aperture_m: float) -> float:
        """The aperture brought into range."""
        return float(min(max(aperture_m, self.aperture_min_m), self.aperture_max_m))

    def follow(self, aperture_m: float, command_m: float, dt_s: float) -> float:
        """Aperture after ``dt_s`` seconds moving towards ``command_m`` at most at :attr:`speed_m_s`.

        ``a(t + dt) = a + clip(clip_range(c) - a, -speed dt, +speed dt)``.
        """
        target = self.clip(command_m)
        step = self.speed_m_s * dt_s
        return float(aperture_m + np.clip(target - aperture_m, -step, step))

    def finger_positions(self, aperture_m: float) -> np.ndarray:
        """Positions of the finger joints for an aperture (each finger takes an equal share)."""
        n = len(self.finger_joints)
        return np.full(n, self.clip(aperture_m) / n) if n else np.zeros(0)
