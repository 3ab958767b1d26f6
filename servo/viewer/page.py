"""Self-contained HTML pages of an inspection: meshcat's static HTML, written atomically.

meshcat's ``static_html()`` packs its viewer script and every drawing command (meshes included, as
data) into one HTML file that plays the animation offline. Writing one needs a meshcat server for the
time it takes (it holds the scene), started on loopback and stopped afterwards.

>>> write_trial_page("trial.html", log, track=frames, scene=scene, arm=arm, hand_model=model,
...                  robot="panda", point_set="3")
"""

from __future__ import annotations

import html as html_lib
import os
import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from handposture.atomic import atomic_path
from handposture.model import HandModel
from handposture.track import TrackFrame
from robots.arm import Arm
from robots.scene import Scene

from ..control.log_file import ServoPlayback
from .animation import DEFAULT_FPS, Inspection
from .draw import View
from .server import MeshcatServer, ViewerError

_EXTERNAL = re.compile(r"""(?:\b(?:src|href)\s*=\s*["']?\s*(?:https?:)?//[^\s"'>]+)"""
                       r"""|(?:url\(\s*["']?\s*(?:https?:)?//[^\s"')]+)"""
                       r"""|(?:@import\s+["']?(?:https?:)?//[^\s"';]+)""", re.IGNORECASE)


def external_references(html: str) -> list[str]:
    """Resources an HTML page would fetch from the network: ``src=``/``href=`` attributes, CSS
    ``url(...)`` and ``@import`` with an ``http(s)://`` or protocol-relative ``//`` address."""
    return sorted(set(m.group(0) for m in _EXTERNAL.finditer(html)))


def inspection_html(build, title: str = "handservo", view: View | None = None, play: bool = True,
                    fps: float = DEFAULT_FPS) -> str:
    """The static page of an inspection: ``build(inspection)`` adds the content.

    Raises
    ------
    ViewerError
        If the page would fetch anything from the network (it must be self-contained).
    """
    with MeshcatServer() as server:
        vis = server.visualizer()
        inspection = Inspection(vis, fps=fps)
        build(inspection)
        inspection.finish(view=view, play=play)
        page = vis.static_html()
    external = external_references(page)
    if external:
        raise ViewerError(f"the page is not self-contained, it refers to {external[:3]}")
    return page.replace("<title>MeshCat</title>", f"<title>{html_lib.escape(title)}</title>", 1)


def write_html(page: str, path: str | os.PathLike) -> Path:
    """Write a page atomically (temporary file, then rename); returns the path."""
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise ViewerError(f"cannot write {path}: folder {folder} does not exist; create it first")
    with atomic_path(path) as tmp:
        tmp.write_text(page, encoding="utf-8")  # atomic_path gives it the usual file mode
    return path


def write_page(path: str | os.PathLike, *, track: Sequence[TrackFrame] | None = None,
               truth: Sequence[TrackFrame] | None = None, hand_model: HandModel | None = None,
               playback: ServoPlayback | None = None, arm: Arm | None = None, scene: Scene | None = None,
               transform_handcam_to_display: np.ndarray | None = None, title: str = "handservo",
               view: View | None = None, play: bool = True, fps: float = DEFAULT_FPS) -> Path:
    """Write the page of a posture track (and its ground truth), a servo run, or both.

    Parameters
    ----------
    track, truth:
        Posture track and, optionally, its ground truth (drawn semi-transparent).
    hand_model:
        The hand model of the tracks (needed with a track).
    playback, arm, scene:
        A servo run, its arm (loaded from ``playback.robot`` when None) and its scene.
    transform_handcam_to_display:
        Where the glove camera's frame is shown (4, 4), e.g. the setup's glove-camera-to-robot mapping;
        default: upright camera frame (:data:`servo.viewer.hand_replica.CAMERA_UPRIGHT`).
    view, play, fps:
        Camera of the page, whether the animation starts playing, key rate.
    """
    if track is None and truth is None and playback is None:
        raise ViewerError("nothing to show: give a posture track or a servo log")
    if (track is not None or truth is not None) and hand_model is None:
        raise ViewerError("a hand model is needed to draw a posture track")
    if playback is not None and arm is None:
        from robots.arm import load_arm

        arm = load_arm(playback.robot)

    def build(insp: Inspection) -> None:
        if track is not None:
            insp.add_track(track, hand_model, transform_camera_to_display=transform_handcam_to_display)
        if truth is not None:
            insp.add_track(truth, hand_model, truth=True,
                           transform_camera_to_display=transform_handcam_to_display)
        if playback is not None:
            insp.add_servo(playback, arm, scene)

    return write_html(inspection_html(build, title, view, play, fps), path)


def write_trial_page(path: str | os.PathLike, log, *, robot: str | None = None, point_set: str | None = None,
                     track: Sequence[TrackFrame] | None = None, hand_model: HandModel | None = None,
                     scene: Scene | None = None, arm: Arm | None = None,
                     truth: Sequence[TrackFrame] | None = None,
                     transform_handcam_to_world: np.ndarray | None = None,
                     title: str | None = None, play: bool = True) -> Path:
    """Write the page of one grasp trial: the servo run, and the hand that guided it.

    Parameters
    ----------
    log:
        A :class:`ServoPlayback`, or a :class:`servo.control.simulation.SimulationLog` with ``robot`` and
        ``point_set`` naming its robot and feature point set.
    track, hand_model, truth:
        The posture track that made the desired trajectory (and its ground truth).
    scene, arm:
        The trial's scene and arm (the arm is loaded from the robot name when None).
    transform_handcam_to_world:
        Glove camera frame to robot world (4, 4), e.g. ``setup.transform_handcam_to_robot(cam)[0]``,
        to draw the hand where it guides the gripper; default: upright beside the scene.
    """
    if isinstance(log, ServoPlayback):
        playback = log
    else:
        if robot is None or point_set is None:
            raise ViewerError("write_trial_page: a SimulationLog needs robot= and point_set= (which arm "
                              "and which feature point set the trial used)")
        playback = ServoPlayback.from_log(log, robot, point_set)
    if track is not None and transform_handcam_to_world is None:
        transform_handcam_to_world = beside_scene(scene)
    name = title or f"handservo trial: {playback.robot}, {playback.point_set} feature points"
    return write_page(path, track=track, truth=truth, hand_model=hand_model, playback=playback, arm=arm,
                      scene=scene, transform_handcam_to_display=transform_handcam_to_world, title=name,
                      play=play)


def beside_scene(scene: Scene | None) -> np.ndarray:
    """A display frame for a glove camera shown upright beside the robot's scene (in front of the
    table's -y edge, at the workspace height, 0.5 m in front of the hand)."""
    from .hand_replica import CAMERA_UPRIGHT

    T = CAMERA_UPRIGHT.copy()
    if scene is None:
        T[:3, 3] = [-0.1, -0.9, 0.35]
    else:
        T[:3, 3] = [scene.workspace.center_m[0] - 0.5,
                    scene.table.center_m[1] - 0.5 * scene.table.size_m[1] - 0.3,
                    scene.workspace.center_m[2]]
    return T
