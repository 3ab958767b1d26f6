"""servo.viewer in a real browser: pages and the live server rendered by headless Chromium (WebGL in
software), screenshots checked where the arm and the hand must be drawn.

The pixels to check are found independently of the page: arm joint origins from Pinocchio's forward
kinematics and the hand's fingertips from the hand FK, projected with the page camera
(:meth:`servo.viewer.draw.View.project`), and compared with a page that draws nothing but the same
view (the background)."""

from __future__ import annotations

import os
import shutil
import subprocess
import urllib.request
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import cv2
import numpy as np
import pytest

from servo.viewer.draw import View

WIDTH, HEIGHT = 800, 600
CHROMIUM = shutil.which("chromium") or ("/usr/bin/chromium" if Path("/usr/bin/chromium").exists() else None)


@pytest.fixture(scope="module")
def chromium() -> str:
    if CHROMIUM is None:
        if os.environ.get("CI") == "true":
            pytest.fail("chromium is missing in CI; .ci/run installs Debian's chromium")
        pytest.skip("chromium not installed (apt-get install chromium); browser tests need it")
    return CHROMIUM


def screenshot(chromium: str, url: str, out: Path, budget_ms: int = 6000,
               timeout_s: float = 60) -> np.ndarray:
    """Render ``url`` headless and return the screenshot, BGR (HEIGHT, WIDTH, 3)."""
    profile = out.with_suffix(".profile")
    cmd = [chromium, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
           "--disable-background-networking", "--disable-component-update", "--disable-sync",
           f"--user-data-dir={profile}", f"--window-size={WIDTH},{HEIGHT}",
           f"--virtual-time-budget={budget_ms}", f"--screenshot={out}", url]
    subprocess.run(cmd, capture_output=True, timeout=timeout_s, check=False)
    image = cv2.imread(str(out))
    assert image is not None, f"chromium wrote no screenshot of {url}"
    assert image.shape == (HEIGHT, WIDTH, 3)
    return image


def synthetic_run(arm, steps: int = 21, dt_s: float = 0.05):
    """A servo-like run: joints moving smoothly away from rest; poses and features computed from them."""
    from robots.scene import default_scene
    from servo.control.log_file import ServoPlayback

    scene = default_scene(arm.name)
    points = arm.point_set("3")
    t = np.arange(steps) * dt_s
    dq = np.array([0.3, -0.2, 0.1, 0.25, 0.0, -0.2, 0.3])[: arm.nq]
    q = np.array(arm.q_rest) + np.outer(np.sin(0.5 * np.pi * t / t[-1]), dq)
    T = np.array([arm.tcp_pose(qi) for qi in q])
    s = np.array([scene.camera.project_world(points.points_world(Ti)).ravel() for Ti in T])
    Td = T.copy()
    Td[:, :3, 3] += [0.0, 0.02, 0.0]
    s_star = np.array([scene.camera.project_world(points.points_world(Ti)).ravel() for Ti in Td])
    return ServoPlayback(t, q, T, np.full(steps, 0.05), s, s_star, Td, arm.name, "3"), scene


@pytest.fixture(scope="module")
def rendered(chromium, tmp_path_factory, model, data_dir):
    """Trial page (arm, scene, hand) and an empty page with the same view, both rendered."""
    import meshcat.geometry as g

    from handposture.track import load_track
    from robots.arm import load_arm
    from servo.viewer import MeshcatServer, write_trial_page
    from servo.viewer.page import beside_scene, write_html

    folder = tmp_path_factory.mktemp("viewer_browser")
    arm = load_arm("panda")
    playback, scene = synthetic_run(arm)
    track = load_track(data_dir / "sample_pinch" / "truth.jsonl")[:10]
    view = View(scene.workspace.center_m, [1.0, -1.1, 0.45])
    hand_display = beside_scene(scene)
    trial = folder / "trial.html"

    # Write the trial page with an explicit view (play=False: the page shows the first instant).
    from servo.viewer import page as page_module

    page = page_module.inspection_html(
        lambda insp: (insp.add_track(track, model, transform_camera_to_display=hand_display),
                      insp.add_servo(playback, arm, scene)),
        title="trial", view=view, play=False)
    write_html(page, trial)
    # The same through the public trial API (for its file and its self-containedness).
    api_page = write_trial_page(folder / "api.html", playback, track=track, hand_model=model, scene=scene,
                                arm=arm, transform_handcam_to_world=hand_display, play=False)
    with MeshcatServer() as server:  # nothing drawn, same view: the background
        vis = server.visualizer()
        vis["handservo/nothing"].set_object(g.Sphere(1e-6))
        view.apply(vis)
        write_html(vis.static_html(), folder / "empty.html")
    with ThreadPoolExecutor(2) as pool:
        full, empty = pool.map(lambda name: screenshot(chromium, (folder / f"{name}.html").as_uri(),
                                                       folder / f"{name}.png"), ("trial", "empty"))
    return dict(folder=folder, full=full, empty=empty, arm=arm, playback=playback, track=track,
                view=view, hand_display=hand_display, model=model, api_page=api_page)


def _changed(a: np.ndarray, b: np.ndarray, threshold: int = 40) -> np.ndarray:
    return np.abs(a.astype(int) - b.astype(int)).sum(axis=-1) > threshold


def _window_changed(mask: np.ndarray, uv: np.ndarray, r: int = 3) -> np.ndarray:
    out = []
    for u, v in np.round(uv).astype(int):
        if not (r <= u < WIDTH - r and r <= v < HEIGHT - r):
            out.append(False)
            continue
        out.append(bool(mask[v - r:v + r + 1, u - r:u + r + 1].any()))
    return np.array(out)


def test_empty_page_renders_the_background(rendered):
    empty = rendered["empty"]
    # WebGL ran: meshcat's sky gradient (light blue top, dark blue bottom), not a blank or error page.
    top, bottom = empty[20:40, 100:300].mean(axis=(0, 1)), empty[-40:-20, 100:300].mean(axis=(0, 1))
    assert top[0] > 200 and top[2] < 170 and bottom[0] < 150 and bottom[2] < 60, (top, bottom)


def test_arm_is_drawn_where_its_links_are(rendered):
    import pinocchio as pin

    arm, pb = rendered["arm"], rendered["playback"]
    data = arm.model.createData()
    pin.forwardKinematics(arm.model, data, arm.full_configuration(pb.q[0], float(pb.aperture_m[0])))
    joints = np.array([data.oMi[arm.model.getJointId(j)].translation for j in arm.arm_joints])
    tcp = pb.transform_tcp_to_world[0, :3, 3]
    uv = rendered["view"].project(np.vstack([joints, tcp]), WIDTH, HEIGHT)
    changed = _changed(rendered["full"], rendered["empty"])
    hits = _window_changed(changed, uv)
    assert hits.mean() >= 0.85, (uv.round(), hits)
    assert changed.mean() > 0.03  # a real drawing, not a few stray pixels


def test_hand_is_drawn_with_its_glove_colours(rendered):
    from handposture.model import FINGER_NAMES

    model, frame = rendered["model"], rendered["track"][0]
    T = rendered["hand_display"]
    tips = frame.points_camera_m[:, 3] @ T[:3, :3].T + T[:3, 3]
    uv = rendered["view"].project(tips, WIDTH, HEIGHT)
    changed = _changed(rendered["full"], rendered["empty"])
    assert _window_changed(changed, uv, r=4).all(), uv.round()
    hsv = cv2.cvtColor(rendered["full"], cv2.COLOR_BGR2HSV).astype(int)  # hue 0..179
    for name, (u, v) in zip(FINGER_NAMES, np.round(uv).astype(int), strict=True):
        rgb = np.uint8([[model.finger(name).tip_color_rgb[::-1]]])
        hue = int(cv2.cvtColor(rgb, cv2.COLOR_BGR2HSV)[0, 0, 0])
        window = hsv[v - 5:v + 6, u - 5:u + 6].reshape(-1, 3)
        dh = np.minimum(np.abs(window[:, 0] - hue), 180 - np.abs(window[:, 0] - hue))
        ok = (dh <= 8) & (window[:, 1] > 100) & (window[:, 2] > 60)
        assert ok.any(), f"no {name} tip colour near pixel {(u, v)}"


def test_trial_api_page_is_self_contained(rendered):
    from servo.viewer import external_references

    html = Path(rendered["api_page"]).read_text(encoding="utf-8")
    assert external_references(html) == []
    assert "<title>handservo trial: panda, 3 feature points</title>" in html
    # The arm's meshes travel inside the page (as data), not as files it would fetch.
    meshes = rendered["arm"].visual_model.geometryObjects
    mesh_bytes = sum(Path(obj.meshPath).stat().st_size for obj in meshes)
    assert len(html) > mesh_bytes


def test_live_server_serves_and_draws(chromium, tmp_path, model, data_dir):
    from handposture.track import load_track
    from servo.viewer import MeshcatServer
    from servo.viewer.animation import Inspection

    track = load_track(data_dir / "sample_wave" / "truth.jsonl")[:5]
    with MeshcatServer() as server:
        assert server.web_url.startswith("http://127.0.0.1:")
        insp = Inspection(server.visualizer())
        insp.add_track(track, model)
        insp.finish(play=False)
        with urllib.request.urlopen(server.web_url, timeout=10) as response:
            body = response.read().decode("utf-8", "replace")
            assert response.status == 200 and "<html" in body.lower() and "main.min.js" in body
        live = screenshot(chromium, server.web_url, tmp_path / "live.png", budget_ms=4000)
    # Tip colours where the hand FK puts the fingertips in this view.
    T = insp.tracks[0].replica.transform_camera_to_display
    tips = track[0].points_camera_m[:, 3] @ T[:3, :3].T + T[:3, 3]
    uv = np.round(insp.view.project(tips, WIDTH, HEIGHT)).astype(int)
    red = model.finger("thumb").tip_color_rgb
    u, v = uv[0]
    window = live[v - 6:v + 7, u - 6:u + 7, ::-1].reshape(-1, 3).astype(int)  # RGB
    r, g, b = window.T
    assert np.any((r > 120) & (g < 0.5 * r) & (b < 0.5 * r)), f"no red (thumb, {red}) near {(u, v)}"
