"""Playback: a posture track, a servo log or a whole grasp trial as a meshcat animation.

:class:`Inspection` gathers what is drawn (hand replicas of a track and of its ground truth, the arm
of a servo run with its scene, feature points and paths), loads it into a visualizer, places it at
the first instant and writes one animation over the common time line.

Time line: keys at ``t_k = t_0 + k / fps`` (``k = 0..N``) over the union of the time spans of what is
shown; each source is sampled at the last of its samples at or before ``t_k`` (zero-order hold, the
way a controller holds its last frame), so nothing is interpolated that was not computed. meshcat's
animation clip plays key ``k`` at ``k / fps`` seconds; its time line is in the page's "Animations"
controls (play, pause, scrub).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from handposture.model import HandModel
from handposture.track import TrackFrame
from robots.arm import Arm
from robots.scene import Scene

from ..control.log_file import ServoPlayback
from .arm_view import ArmView
from .draw import ROOT, View, translation
from .hand_replica import CAMERA_UPRIGHT, HandReplica, frame_hand_points
from .server import ViewerError

#: Default key rate of an animation, keys per second.
DEFAULT_FPS = 30.0
#: Ground truth is drawn with this opacity next to the estimate.
TRUTH_OPACITY = 0.35


def hold_indices(sample_times_s: np.ndarray, key_times_s: np.ndarray) -> np.ndarray:
    """Index of the last sample at or before each key time (the first sample for keys before it)."""
    samples = np.asarray(sample_times_s, dtype=float)
    keys = np.asarray(key_times_s, dtype=float)
    idx = np.searchsorted(samples, keys + 1e-9, side="right") - 1
    return np.clip(idx, 0, len(sample_times_s) - 1)


def track_times(frames: Sequence[TrackFrame], fps: float = 30.0) -> np.ndarray:
    """Frame times of a track (its ``time`` fields, or ``frame / fps`` where a time is missing)."""
    return np.array([f.time_s if np.isfinite(f.time_s) else f.frame / fps for f in frames], dtype=float)


@dataclass
class _TrackLayer:
    replica: HandReplica
    frames: Sequence[TrackFrame]
    times_s: np.ndarray


class Inspection:
    """What a page or a live viewer shows, and its animation.

    >>> insp = Inspection(vis)
    >>> insp.add_track(frames, model)                   # the reconstructed hand, camera frame upright
    >>> insp.add_track(truth, model, truth=True)        # the ground truth, semi-transparent
    >>> insp.add_servo(playback, arm, scene)            # the arm, its scene, paths
    >>> insp.finish()                                   # load, place at t0, set the animation
    """

    def __init__(self, vis, fps: float = DEFAULT_FPS):
        if not fps > 0:
            raise ViewerError(f"animation rate must be positive, got {fps}")
        self.vis = vis
        self.fps = float(fps)
        self.tracks: list[_TrackLayer] = []
        self.arm_view: ArmView | None = None
        self.playback: ServoPlayback | None = None
        self.view: View | None = None
        self.key_times_s: np.ndarray | None = None

    # ------------------------------------------------------------------ content
    def add_track(self, frames: Sequence[TrackFrame], model: HandModel, truth: bool = False,
                  transform_camera_to_display: np.ndarray | None = None) -> HandReplica:
        """Add a posture track drawn as a hand replica (``truth``: semi-transparent, named 'truth')."""
        frames = list(frames)
        if not frames:
            raise ViewerError("the posture track is empty; nothing to show")
        estimates = sum(1 for t in self.tracks if not t.replica.path.endswith("/truth"))
        if truth and any(t.replica.path.endswith("/truth") for t in self.tracks):
            raise ViewerError("a ground-truth track is already shown; give one truth track only")
        name = "truth" if truth else ("estimate" if estimates == 0 else f"estimate{estimates}")
        replica = HandReplica(self.vis, model, f"{ROOT}/hand/{name}", transform_camera_to_display,
                              TRUTH_OPACITY if truth else 1.0)
        self.tracks.append(_TrackLayer(replica, frames, track_times(frames)))
        return replica

    def add_servo(self, playback: ServoPlayback, arm: Arm, scene: Scene | None = None) -> ArmView:
        """Add a servo run: the arm, the scene, the feature points and the gripper paths."""
        if playback.q.shape[1] != arm.nq:
            raise ViewerError(f"the servo log has {playback.q.shape[1]} joints but robot '{arm.name}' has "
                              f"{arm.nq}; pass the robot the log was made with")
        point_set = arm.point_sets.get(playback.point_set)
        self.arm_view = ArmView(self.vis, arm, scene, point_set)
        self.playback = playback
        return self.arm_view

    # ------------------------------------------------------------------ time line
    def time_span(self) -> tuple[float, float]:
        """``(t_start, t_end)`` over everything added."""
        spans = [(float(t.times_s[0]), float(t.times_s[-1])) for t in self.tracks]
        if self.playback is not None:
            spans.append((float(self.playback.time_s[0]), float(self.playback.time_s[-1])))
        if not spans:
            raise ViewerError("nothing to show: add a posture track or a servo log")
        return min(s[0] for s in spans), max(s[1] for s in spans)

    def default_view(self) -> View:
        """Look at the workspace (servo run) or at the hand (track only)."""
        if self.playback is not None:
            if self.arm_view.scene is not None:
                target = self.arm_view.scene.workspace.center_m
            else:
                target = np.median(self.playback.transform_tcp_to_world[:, :3, 3], axis=0)
            return View(target, [1.1, -1.2, 0.5])
        pts = []
        for layer in self.tracks:
            for f in layer.frames:
                hand = frame_hand_points(layer.replica.model, f)
                if hand is not None:
                    T = layer.replica.transform_camera_to_display
                    pts.append(hand[1].reshape(-1, 3) @ T[:3, :3].T + T[:3, 3])
        if not pts:
            raise ViewerError("no frame of the track has a posture; nothing to show")
        allp = np.vstack(pts)
        centre = 0.5 * (allp.min(axis=0) + allp.max(axis=0))
        size = float(np.max(np.ptp(allp, axis=0)))
        return View(centre, (max(size, 0.15) * 1.6) * np.array([-0.75, -0.55, 0.35]))

    # ------------------------------------------------------------------ drawing
    def _place(self, k_time: float, animation_frame=None) -> None:
        for layer in self.tracks:
            i = int(hold_indices(layer.times_s, [k_time])[0])
            if animation_frame is None:
                layer.replica.show(layer.frames[i])
            else:
                layer.replica.key(animation_frame, layer.frames[i])
        if self.playback is not None:
            pb = self.playback
            i = int(hold_indices(pb.time_s, [k_time])[0])
            desired = (None if pb.desired_transform_tcp_to_world is None
                       else pb.desired_transform_tcp_to_world[i, :3, 3])
            if animation_frame is None:
                self.arm_view.show(pb.q[i], float(pb.aperture_m[i]), desired)
            else:
                self.arm_view.key(animation_frame, pb.q[i], float(pb.aperture_m[i]), desired)

    def finish(self, view: View | None = None, play: bool = True, repetitions: int = 1):
        """Load every object, place it at the first instant, set the view and the animation.

        Returns the :class:`meshcat.animation.Animation` (keys at :attr:`key_times_s`).
        """
        from meshcat.animation import Animation

        t0, t1 = self.time_span()
        n = int(np.floor((t1 - t0) * self.fps + 1e-9)) + 1
        self.key_times_s = t0 + np.arange(n) / self.fps
        for layer in self.tracks:
            layer.replica.load()
        if self.arm_view is not None:
            self.arm_view.load()
            pb = self.playback
            desired = (None if pb.desired_transform_tcp_to_world is None
                       else pb.desired_transform_tcp_to_world[:, :3, 3])
            self.arm_view.draw_paths(pb.transform_tcp_to_world[:, :3, 3], desired)
        if self.tracks and self.playback is None:
            # The camera that filmed the hand, at the origin of the track's frame.
            self._hand_camera_marker()
        self.view = view or self.default_view()
        self.view.apply(self.vis)
        self._place(float(self.key_times_s[0]))
        animation = Animation(default_framerate=self.fps)
        for k, t in enumerate(self.key_times_s):
            with animation.at_frame(self.vis, k) as frame:
                self._place(float(t), frame)
        self.vis.set_animation(animation, play=play, repetitions=repetitions)
        return animation

    def _hand_camera_marker(self) -> None:
        import meshcat.geometry as g

        T = self.tracks[0].replica.transform_camera_to_display
        node = self.vis[f"{ROOT}/hand/camera"]
        node.set_transform(T)
        node["body"].set_object(g.Box([0.03, 0.025, 0.02]), _dark())
        node["body"].set_transform(translation([0.0, 0.0, -0.01]))


def _dark():
    from .draw import material

    return material((40, 40, 40))


__all__ = ["CAMERA_UPRIGHT", "DEFAULT_FPS", "Inspection", "hold_indices", "track_times"]
