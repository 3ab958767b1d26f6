"""The uncertainty each tracked fingertip carries: its standard deviations along and across its cue's
line of sight (``TrackFrame.tip_sigma_m``).

A seen tip lies on its cue's line of sight ``d`` (unit, camera frame) up to the cue's centre error,
:data:`CUE_SIGMA_PX` at the tip's distance ``D``: ``s_c = D s_px / f``. Its place along the line is
what one cue leaves free: the spread ``s_f`` of the finger's family of postures that reach the line
(the tracker's weighted spread). A cue the hand cannot reach keeps a "nearest posture" whose tip
misses the line by ``e = |p - (p.d) d|``; that tip is no measurement, and its deviations grow by
the miss:

.. math::

    s_{across} = \\sqrt{s_c^2 + e^2}, \\qquad s_{along} = \\max(s_f, s_{across}),

and a tip not seen, or whose family reaches nothing, has :data:`UNSEEN_SIGMA_M` both ways. The
grasp's fusion of the tips over frames (:mod:`servo.teleop.tip_fusion`) weighs each frame by them: a
cue out of reach stated at half a pixel had its lines triangulated into a thumb 290-440 mm from the
hand (trial 5).
"""

from __future__ import annotations

import numpy as np

#: Standard deviation of a tip cue's centre (pixels), and of a tip that was not seen (m).
CUE_SIGMA_PX = 0.5
UNSEEN_SIGMA_M = 0.03


def cue_misses(tips_camera_m: np.ndarray, rays_camera: np.ndarray) -> np.ndarray:
    """(n,): the distance ``e = |p - (p.d) d|`` of each fitted tip ``p`` (n, 3) from its cue's unit
    line of sight ``d`` (n, 3), metres (module docstring)."""
    p = np.asarray(tips_camera_m, float)
    d = np.asarray(rays_camera, float)
    return np.linalg.norm(p - np.sum(p * d, axis=1, keepdims=True) * d, axis=1)


def tip_sigmas(tips_camera_m: np.ndarray, along_m: np.ndarray, seen: np.ndarray, miss_m: np.ndarray,
               fx_px: float) -> np.ndarray:
    """(n, 2): each tip's standard deviations ``(s_along, s_across)`` of the module docstring, metres.

    Parameters
    ----------
    tips_camera_m:
        (n, 3) the reported tips, camera frame (their distance sets the cue's error in metres).
    along_m:
        (n,) the family's spread along each line of sight; NaN where the family reaches nothing.
    seen:
        (n,) whether each tip's cue was seen.
    miss_m:
        (n,) the fitted tips' misses of their lines of sight (:func:`cue_misses`); NaN counts as
        :data:`UNSEEN_SIGMA_M`.
    fx_px:
        The camera's focal length, pixels.
    """
    dist = np.linalg.norm(tips_camera_m, axis=1)
    across = np.hypot(dist * CUE_SIGMA_PX / fx_px, np.nan_to_num(miss_m, nan=UNSEEN_SIGMA_M))
    along = np.where(np.isfinite(along_m), np.maximum(along_m, across), UNSEEN_SIGMA_M)
    out = np.column_stack([along, across])
    out[~np.asarray(seen, bool)] = UNSEEN_SIGMA_M
    return out
