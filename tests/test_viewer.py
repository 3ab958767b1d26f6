"""servo.viewer without a browser: geometry of the replica and the frustum against independent
sources, the time line, the servo log file, self-containedness, the animation keys, the CLI's errors."""

from __future__ import annotations

import json
import socket
import subprocess
import sys

import numpy as np
import pytest

from handposture.kinematics import hand_points_camera
from handposture.model import FINGER_NAMES
from handposture.posture import HandPosture, WristPose
from handposture.track import TrackFrame
from servo.control.log_file import LogFileError, ServoPlayback, load_playback, save_playback
from servo.viewer.animation import hold_indices
from servo.viewer.draw import View, segment_transform
from servo.viewer.hand_replica import (
    CAMERA_UPRIGHT,
    palm_mesh_hand,
    palm_outline_hand,
    replica_part_transforms,
)
from servo.viewer.page import external_references


def _rotation(rng) -> np.ndarray:
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _random_frame(model, rng, index=0) -> TrackFrame:
    lo, hi = model.lower_rad, model.upper_rad
    angles = lo + rng.random(lo.shape) * (hi - lo)
    wrist = WristPose(_rotation(rng), [0.0, 0.02, 0.5] + 0.05 * rng.normal(size=3))
    return TrackFrame(frame=index, time_s=index / 30.0, ok=True, posture=HandPosture(wrist, angles))


def test_segment_transform_puts_cylinder_caps_on_the_segment_ends():
    rng = np.random.default_rng(0)
    for _ in range(50):
        a, b = rng.normal(size=3), rng.normal(size=3)
        T = segment_transform(a, b)
        R = T[:3, :3]
        assert np.allclose(R.T @ R, np.eye(3), atol=1e-12) and np.isclose(np.linalg.det(R), 1.0)
        half = 0.5 * np.linalg.norm(b - a)
        assert np.allclose(T @ [0, -half, 0, 1], [*a, 1], atol=1e-12)
        assert np.allclose(T @ [0, half, 0, 1], [*b, 1], atol=1e-12)


def test_replica_parts_follow_the_forward_kinematics(model):
    """Bone k of a finger spans chain points k, k+1 of [C, O, J1, J2, M] (C = wrist centre), its
    cylinder height is the model length d_k, the tip sphere sits at M, the palm at the wrist pose."""
    rng = np.random.default_rng(1)
    frame = _random_frame(model, rng)
    R, t = frame.posture.wrist.rotation, frame.posture.wrist.translation_m
    fingers, _ = hand_points_camera(model, R, t, frame.posture.angles_rad)
    parts = replica_part_transforms(model, frame.posture.wrist.matrix, fingers)
    assert np.allclose(parts["palm"][:3, :3], R) and np.allclose(parts["palm"][:3, 3], t)
    for i, name in enumerate(FINGER_NAMES):
        chain = np.vstack([t, fingers[i]])
        for k in range(4):
            T = parts[f"{name}/bone{k}"]
            half = 0.5 * model.fingers[i].lengths_m[k]
            assert np.allclose((T @ [0, -half, 0, 1])[:3], chain[k], atol=1e-9), (name, k)
            assert np.allclose((T @ [0, half, 0, 1])[:3], chain[k + 1], atol=1e-9), (name, k)
        assert np.allclose(parts[f"{name}/tip"][:3, 3], fingers[i, 3])


def test_replica_matches_the_shared_truth_track(model, data_dir):
    """On the renderer's truth (made by other code), bones drawn with the model lengths end on the
    track's own points: the replica's geometry agrees with an independent FK."""
    from handposture.track import read_track

    frame = next(read_track(data_dir / "sample_pinch" / "truth.jsonl"))
    parts = replica_part_transforms(model, frame.posture.wrist.matrix, frame.points_camera_m)
    for i, name in enumerate(FINGER_NAMES):
        for k in (1, 2, 3):
            T = parts[f"{name}/bone{k}"]
            half = 0.5 * model.fingers[i].lengths_m[k]
            assert np.allclose((T @ [0, half, 0, 1])[:3], frame.points_camera_m[i, k], atol=1e-6)


def test_palm_outline_is_convex_and_holds_the_knuckles(model):
    outline = palm_outline_hand(model)
    x, z = outline[:, 0], outline[:, 1]
    area = 0.5 * np.sum(x * np.roll(z, -1) - np.roll(x, -1) * z)
    assert area > 0  # counter-clockwise
    edges = np.roll(outline, -1, axis=0) - outline
    rest = np.array([f.rest_rad[0] for f in model.fingers])
    d0 = np.array([f.lengths_m[0] for f in model.fingers])
    knuckles = np.column_stack([d0 * np.cos(rest), -d0 * np.sin(rest)])  # R_Y(q0) (d0, 0, 0) in XZ
    for p in np.vstack([knuckles, [[0.0, 0.0]]]):
        rel = p - outline
        cross = edges[:, 0] * rel[:, 1] - edges[:, 1] * rel[:, 0]
        assert np.all(cross >= -1e-12)  # on or left of every edge: inside
    vertices, faces = palm_mesh_hand(model)
    assert faces.min() == 0 and faces.max() == len(vertices) - 1
    assert np.allclose(np.abs(vertices[:, 1]), vertices[0, 1])


def test_camera_upright_is_a_rotation_that_puts_image_up_on_z():
    R = CAMERA_UPRIGHT[:3, :3]
    assert np.allclose(R.T @ R, np.eye(3)) and np.isclose(np.linalg.det(R), 1.0)
    assert np.allclose(R @ [0, -1, 0], [0, 0, 1])   # image up -> display up
    assert np.allclose(R @ [0, 0, 1], [1, 0, 0])    # optical axis -> display +x


def test_hold_indices_is_the_last_sample_at_or_before():
    rng = np.random.default_rng(2)
    samples = np.cumsum(rng.random(40) + 0.01)
    keys = np.linspace(samples[0] - 1, samples[-1] + 1, 333)
    got = hold_indices(samples, keys)
    for k, i in zip(keys, got, strict=True):
        before = np.flatnonzero(samples <= k + 1e-9)
        assert i == (before[-1] if before.size else 0)


def test_frustum_far_corners_project_to_the_image_corners():
    from robots.scene import default_scene
    from servo.viewer.arm_view import frustum_segments_camera

    cam = default_scene("panda").camera
    seg = frustum_segments_camera(cam, depth_m=0.3)
    assert seg.shape == (8, 2, 3) and np.allclose(seg[:4, 0], 0)
    uv = cam.project(seg[:4, 1])
    expected = [[0, 0], [cam.width_px, 0], [cam.width_px, cam.height_px], [0, cam.height_px]]
    assert np.allclose(uv, expected, atol=1e-6) and np.allclose(seg[:4, 1, 2], 0.3)


def test_view_projection_centres_the_target_and_puts_up_above():
    view = View([0.4, 0.0, 0.4], [1.0, -1.0, 0.5])
    uv = view.project(np.array([[0.4, 0.0, 0.4], [0.4, 0.0, 0.6]]), 800, 600)
    assert np.allclose(uv[0], [400, 300])
    assert uv[1, 1] < 300 and abs(uv[1, 0] - 400) < 1e-6


def _playback(K=5, n=3, nq=7, desired=True) -> ServoPlayback:
    rng = np.random.default_rng(3)
    T = np.repeat(np.eye(4)[None], K, axis=0)
    T[:, :3, 3] = rng.normal(size=(K, 3))
    return ServoPlayback(np.arange(K) * 0.01, rng.normal(size=(K, nq)), T, np.full(K, 0.04),
                         rng.normal(size=(K, 2 * n)), rng.normal(size=(K, 2 * n)),
                         T.copy() if desired else None, "panda", str(n))


def test_servo_log_file_round_trip(tmp_path):
    for desired in (True, False):
        pb = _playback(desired=desired)
        back = load_playback(save_playback(pb, tmp_path / "log.npz"))
        for name in ("time_s", "q", "transform_tcp_to_world", "aperture_m", "s_px", "s_star_px"):
            assert np.array_equal(getattr(back, name), getattr(pb, name))
        assert back.robot == "panda" and back.point_set == "3"
        assert (back.desired_transform_tcp_to_world is None) == (not desired)


def test_servo_log_file_errors(tmp_path):
    with pytest.raises(LogFileError, match="not found"):
        load_playback(tmp_path / "missing.npz")
    (tmp_path / "text.npz").write_text("hello")
    with pytest.raises(LogFileError, match="not a servo log"):
        load_playback(tmp_path / "text.npz")
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    with pytest.raises(LogFileError, match="format"):
        load_playback(tmp_path / "other.npz")
    pb = _playback()
    path = save_playback(pb, tmp_path / "log.npz")
    with np.load(path) as data:
        arrays = dict(data)
    arrays["q"] = arrays["q"][:-1]
    np.savez(tmp_path / "short.npz", **arrays)
    with pytest.raises(LogFileError, match="'q' has shape"):
        load_playback(tmp_path / "short.npz")


def test_external_references_finds_network_fetches_only():
    assert external_references('<script src="https://cdn.example.org/x.js"></script>')
    assert external_references("<link href='//fonts.example.org/a.css'>")
    assert external_references("body { background: url(http://example.org/a.png) }")
    assert not external_references('<div xmlns="http://www.w3.org/1999/xhtml">'
                                   '<img src="data:image/png;base64,AA"></div>')


@pytest.fixture(scope="module")
def track_page(tmp_path_factory, model):
    """A page of three random frames (one without posture) with its animation, built once."""
    from servo.viewer import MeshcatServer
    from servo.viewer.animation import Inspection

    rng = np.random.default_rng(4)
    frames = [_random_frame(model, rng, i) for i in range(3)]
    frames[1] = TrackFrame(frame=1, time_s=1 / 30.0, ok=False, reason="palm lost")
    with MeshcatServer() as server:
        vis = server.visualizer()
        insp = Inspection(vis, fps=60.0)
        insp.add_track(frames, model)
        animation = insp.finish(play=False)
        html = vis.static_html()
    return frames, insp, animation, html


def test_animation_keys_follow_the_track(track_page):
    frames, insp, animation, html = track_page
    # 2 frames of 1/30 s at 60 keys/s: keys 0..4, frame i held over keys 2i, 2i+1.
    assert np.allclose(insp.key_times_s, np.arange(5) / 60.0)
    clips = {path.lower(): clip for path, clip in animation.clips.items()}
    palm = clips["/meshcat/handservo/hand/estimate/parts/palm"]
    scale = clips["/meshcat/handservo/hand/estimate/parts"].tracks["scale"]
    assert scale.frames == [0, 1, 2, 3, 4]
    assert [v[0] for v in scale.values] == [1.0, 1.0, 1e-6, 1e-6, 1.0]  # hidden while frame 1 has no posture
    pos = dict(zip(palm.tracks["position"].frames, palm.tracks["position"].values, strict=True))
    assert np.allclose(pos[0], frames[0].posture.wrist.translation_m)
    assert np.allclose(pos[4], frames[2].posture.wrist.translation_m)


def test_track_page_is_self_contained(track_page):
    html = track_page[3]
    assert "MeshCat.Viewer" in html
    assert external_references(html) == []
    assert "<script src" not in html


def _cli(*args, timeout=60):
    return subprocess.run([sys.executable, "-m", "servo.cli", "view", *map(str, args)],
                          capture_output=True, text=True, timeout=timeout)


def test_cli_bad_input_exits_2_and_writes_nothing(tmp_path):
    out = tmp_path / "page.html"
    r = _cli(tmp_path / "missing.jsonl", "--html", out)
    assert r.returncode == 2 and "no such file" in r.stderr
    bad = tmp_path / "bad.jsonl"
    bad.write_text('{"frame": 0, "ok": true}\n')
    r = _cli(bad, "--html", out)
    assert r.returncode == 2 and "bad.jsonl:1" in r.stderr and "Traceback" not in r.stderr
    (tmp_path / "junk.npz").write_bytes(b"PK\x03\x04 not really")
    r = _cli(tmp_path / "junk.npz", "--html", out)
    assert r.returncode == 2 and "not a servo log" in r.stderr
    assert not out.exists() and [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_cli_port_in_use_exits_2(tmp_path, model):
    track = tmp_path / "t.jsonl"
    track.write_text(json.dumps(_random_frame(model, np.random.default_rng(5)).to_json(model)) + "\n")
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        r = _cli(track, "--port", port, "--seconds", 0)
    assert r.returncode == 2 and f"port {port}" in r.stderr and "in use" in r.stderr


def _listening_addresses(pid: int) -> set[tuple[str, int]]:
    """(address, port) of the TCP sockets in LISTEN state owned by process ``pid``, from /proc."""
    import os

    inodes = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            link = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:
            continue
        if link.startswith("socket:["):
            inodes.add(link[8:-1])
    found = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        with open(table) as handle:
            next(handle)
            for line in handle:
                cols = line.split()
                address, state, inode = cols[1], cols[3], cols[9]
                if state == "0A" and inode in inodes:  # 0A: TCP_LISTEN
                    host, port = address.split(":")
                    found.add((host.upper(), int(port, 16)))
    return found


def test_live_server_listens_on_loopback_only():
    """Every listening socket of the meshcat server (web and zmq) is on 127.0.0.1 (meshcat's own
    ``app.listen(port)`` binds 0.0.0.0 and [::])."""
    from servo.viewer import MeshcatServer

    with MeshcatServer(port=None) as server:
        found = _listening_addresses(server.process.pid)
        web_port = int(server.web_url.rsplit(":", 1)[1].split("/")[0])
    assert web_port in {port for _, port in found}
    loopback = "0100007F"  # 127.0.0.1, little-endian hex as /proc/net/tcp writes it
    assert found and all(host == loopback for host, _ in found), found


def test_sigterm_stops_the_view_and_its_server(tmp_path, model):
    """``timeout``'s SIGTERM ends ``handservo view`` with its meshcat child (no orphan left)."""
    import os
    import signal
    import time

    track = tmp_path / "t.jsonl"
    track.write_text(json.dumps(_random_frame(model, np.random.default_rng(5)).to_json(model)) + "\n")
    proc = subprocess.Popen([sys.executable, "-m", "servo.cli", "view", str(track)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = proc.stdout.readline()
    assert "http://127.0.0.1:" in line
    children = [int(p) for p in open(f"/proc/{proc.pid}/task/{proc.pid}/children").read().split()]
    assert children
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=20)
    # The live view treats SIGTERM as Ctrl-C: it stops serving and exits normally.
    assert proc.returncode == 0 and "Traceback" not in err
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline and any(os.path.exists(f"/proc/{c}") for c in children):
        time.sleep(0.1)
    assert not any(os.path.exists(f"/proc/{c}") for c in children)
