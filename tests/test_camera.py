"""The camera model against OpenCV, and calibration files."""

import cv2
import numpy as np
import pytest

from handposture.camera import PinholeCamera, load_calibration, save_calibration
from handposture.errors import CalibrationError

K = np.array([[810.0, 0.0, 322.0], [0.0, 790.0, 236.0], [0.0, 0.0, 1.0]])


@pytest.mark.parametrize("dist", [np.zeros(5), np.array([-0.2, 0.05, 0.001, -0.002, 0.01]),
                                  np.array([0.1, -0.05, 0.002, 0.001, 0.0, 0.01, -0.02, 0.003])])
def test_projection_matches_cv2_projectPoints(dist):
    cam = PinholeCamera(K, dist, 640, 480)
    rng = np.random.default_rng(0)
    pts = np.column_stack([rng.uniform(-0.2, 0.2, 200), rng.uniform(-0.15, 0.15, 200),
                           rng.uniform(0.4, 1.2, 200)])
    ours = cam.project(pts)
    ref, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), K, dist)
    np.testing.assert_allclose(ours, ref.reshape(-1, 2), atol=1e-9)
    # Back-projection: the line of sight of each pixel passes through its point.
    rays = cam.lines_of_sight(ours)
    np.testing.assert_allclose(rays, pts / np.linalg.norm(pts, axis=1, keepdims=True), atol=1e-7)


def test_points_behind_give_nan_and_in_image():
    cam = PinholeCamera(K, np.zeros(5), 640, 480)
    uv = cam.project(np.array([[0.0, 0.0, -1.0], [0.0, 0.0, 1.0]]))
    assert np.all(np.isnan(uv[0])) and np.all(np.isfinite(uv[1]))
    assert cam.in_image(np.array([[5.0, 5.0], [-1.0, 10.0], [639.4, 479.4]])).tolist() == [True, False, True]
    assert cam.in_image(np.array([[5.0, 5.0]]), margin_px=10).tolist() == [False]


def test_world_projection_uses_pose():
    T = np.eye(4)
    T[:3, 3] = [0.1, 0.0, -0.5]  # camera at (0.1, 0, -0.5) in the world, axes aligned
    cam = PinholeCamera(K, np.zeros(5), 640, 480, T)
    p_world = np.array([0.1, 0.0, 0.5])
    np.testing.assert_allclose(cam.project_world(p_world), [322.0, 236.0])
    np.testing.assert_allclose(cam.transform_world_to_camera @ T, np.eye(4), atol=1e-15)


def test_calibration_round_trip(tmp_path, spec_dir):
    cam = load_calibration(spec_dir / "calibration_example.yaml")
    assert cam.image_size == (640, 480) and cam.fx == 800.0 and cam.transform_camera_to_world is None
    with pytest.raises(CalibrationError, match="camera_pose"):
        cam.require_pose()
    T = np.eye(4)
    T[:3, :3] = cv2.Rodrigues(np.array([0.1, -0.2, 0.3]))[0]
    T[:3, 3] = [0.5, 0.2, 1.0]
    out = tmp_path / "cam.yaml"
    save_calibration(PinholeCamera(K, [0.1, 0, 0, 0, 0], 800, 600, T), out)
    back = load_calibration(out)
    np.testing.assert_allclose(back.camera_matrix, K)
    np.testing.assert_allclose(back.transform_camera_to_world, T)
    assert back.image_size == (800, 600)


HEADER = "%YAML:1.0\n---\n"
MAT = "!!opencv-matrix\n   rows: {r}\n   cols: {c}\n   dt: d\n   data: [ {d} ]\n"


def _calib(tmp_path, body):
    path = tmp_path / "bad.yaml"
    path.write_text(HEADER + body)
    return path


def test_bad_calibrations_name_the_key(tmp_path):
    k = MAT.format(r=3, c=3, d="800., 0., 320., 0., 800., 240., 0., 0., 1.")
    good_dist = MAT.format(r=1, c=5, d="0., 0., 0., 0., 0.")
    with pytest.raises(CalibrationError, match="image_width"):
        load_calibration(_calib(tmp_path, f"image_height: 480\ncamera_matrix: {k}"))
    with pytest.raises(CalibrationError, match="camera_matrix.*missing"):
        load_calibration(_calib(tmp_path, "image_width: 640\nimage_height: 480\n"))
    bad_k = MAT.format(r=2, c=3, d="800., 0., 320., 0., 800., 240.")
    with pytest.raises(CalibrationError, match="camera_matrix.*3x3"):
        load_calibration(_calib(tmp_path, f"image_width: 640\nimage_height: 480\ncamera_matrix: {bad_k}"))
    bad_pose = MAT.format(r=3, c=3, d="1., 0., 0., 0., 1., 0., 0., 0., 1.")
    with pytest.raises(CalibrationError, match="camera_pose.*4x4"):
        load_calibration(_calib(tmp_path, f"image_width: 640\nimage_height: 480\ncamera_matrix: {k}"
                                          f"distortion_coefficients: {good_dist}camera_pose: {bad_pose}"))
    skew_pose = MAT.format(r=4, c=4, d="2., 0., 0., 0., 0., 1., 0., 0., 0., 0., 1., 0., 0., 0., 0., 1.")
    with pytest.raises(CalibrationError, match="proper rotation"):
        load_calibration(_calib(tmp_path, f"image_width: 640\nimage_height: 480\ncamera_matrix: {k}"
                                          f"camera_pose: {skew_pose}"))
    with pytest.raises(CalibrationError, match="not found"):
        load_calibration(tmp_path / "missing.yaml")
    path = tmp_path / "garbage.yaml"
    path.write_text("{{{{ not yaml")
    with pytest.raises(CalibrationError):
        load_calibration(path)


def test_distortion_that_folds_the_image_is_refused():
    """r_d = r (1 + k1 r^2) peaks at r = 1/sqrt(-3 k1), r_d = 2/3 of that: k1 = -1.5 stops at 0.314,
    short of a 640x480 f = 620 corner (0.644); the samples' k1 = -0.25, k2 = 0.08 at 1280x720 is fine."""
    import numpy as np
    import pytest

    from handposture.camera import PinholeCamera
    from handposture.errors import CalibrationError

    K = np.array([[620.0, 0, 319.5], [0, 620, 239.5], [0, 0, 1]])
    with pytest.raises(CalibrationError, match=r"fold the image.*0\.314.*0\.644"):
        PinholeCamera(K, np.array([-1.5, 0, 0, 0, 0]), 640, 480)
    PinholeCamera(K, np.array([-0.35, 0, 0, 0, 0]), 640, 480)
    K2 = np.array([[1000.0, 0, 645], [0, 1000, 355], [0, 0, 1]])
    PinholeCamera(K2, np.array([-0.25, 0.08, 0, 0, 0]), 1280, 720)


K_DATA = "800., 0., 320., 0., 800., 240., 0., 0., 1."


@pytest.mark.parametrize("camera_matrix, words", [
    (f"[ {K_DATA} ]", "not an !!opencv-matrix"),
    (MAT.format(r=3, c=4, d=K_DATA), "3x4 = 12 values, but data holds 9"),
    (MAT.format(r=-3, c=3, d=K_DATA), "rows must be a positive integer, got -3"),
    (MAT.format(r=3, c=3, d=K_DATA).replace("dt: d", "dt: q"), "check its dt"),
    (MAT.format(r=3, c=3, d=K_DATA).replace("dt: d", "dt: 7"), "check its dt"),
])
def test_malformed_opencv_matrix_is_a_calibration_error(tmp_path, camera_matrix, words):
    """Issue 14: cv2.error from node.mat() escaped as a traceback."""
    path = _calib(tmp_path, f"image_width: 640\nimage_height: 480\ncamera_matrix: {camera_matrix}\n")
    with pytest.raises(CalibrationError, match="camera_matrix") as info:
        load_calibration(path)
    assert words in str(info.value)
    assert str(path) in str(info.value)


@pytest.mark.parametrize("cx, cy, ok", [(50000.0, 240.0, False), (320.0, -600.0, False),
                                        (-600.0, 240.0, True), (1200.0, 900.0, True)])
def test_principal_point_must_lie_near_the_image(tmp_path, cx, cy, ok):
    """Issue 14: a principal point at 50000 px tracked '10 of 10' with the wrist 27 m off."""
    k = MAT.format(r=3, c=3, d=f"800., 0., {cx}, 0., 800., {cy}, 0., 0., 1.")
    path = _calib(tmp_path, f"image_width: 640\nimage_height: 480\ncamera_matrix: {k}")
    if ok:
        assert load_calibration(path).cx == cx
        return
    with pytest.raises(CalibrationError, match="principal point .* outside the 640x480 image"):
        load_calibration(path)
