"""Cameras and rigs: projection parity with OpenCV, rays, calibration round trips, validation."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from hybridtrack.cameras import Camera, Rig, load_qca
from hybridtrack.errors import CalibrationError, InputDataError

SEED = 20261213


def _distorted_rig(rng) -> Rig:
    cams = []
    for c in Rig.default():
        dist = np.array([-0.25, 0.08, 1e-3, -2e-3, -0.01]) * rng.uniform(0.5, 1.5)
        K = c.K.copy()
        K[0, 0] *= 1.02  # fx != fy
        cams.append(Camera(c.name, K, dist, c.R, c.T, c.size))
    return Rig(tuple(cams))


def _points(rng, n=500):
    return rng.normal(size=(n, 3)) * [400.0, 400.0, 500.0] + [0.0, 0.0, 900.0]


def test_project_matches_cv2_projectPoints():
    rng = np.random.default_rng(SEED)
    P = _points(rng)
    for cam in _distorted_rig(rng):
        ours = cam.project(P)
        ref = cv2.projectPoints(P, cam.rvec, cam.T, cam.K, cam.dist)[0].reshape(-1, 2)
        assert np.abs(ours - ref).max() < 1e-8, cam.name


def test_depth_and_center():
    rng = np.random.default_rng(SEED)
    P = _points(rng)
    for cam in Rig.default():
        np.testing.assert_allclose(cam.depth(P), cam.to_camera(P)[:, 2])
        np.testing.assert_allclose(cam.to_camera(cam.center[None]), 0.0, atol=1e-9)
        assert np.all(cam.depth(P) > 0)


def test_rays_invert_projection_with_distortion():
    rng = np.random.default_rng(SEED)
    P = _points(rng)
    for cam in _distorted_rig(rng):
        uv = cam.project(P)
        rays = cam.rays(uv)
        np.testing.assert_allclose(np.linalg.norm(rays, axis=1), 1.0, atol=1e-12)
        want = (P - cam.center) / np.linalg.norm(P - cam.center, axis=1, keepdims=True)
        assert np.abs(rays - want).max() < 1e-9, cam.name
        # and back: a point on the ray projects onto the pixel
        assert np.abs(cam.project(cam.center + 2000.0 * rays) - uv).max() < 1e-7


def test_default_rig_is_humaneva_like():
    rig = Rig.default()
    assert len(rig) == 7 and rig.names == tuple(f"C{i}" for i in range(1, 8))
    target = np.array([0.0, 0.0, 900.0])
    for cam in rig:
        assert cam.size == (640, 480)
        horizontal = np.linalg.norm(cam.center[:2])
        assert 2500.0 - 1e-6 <= horizontal <= 4000.0 + 1e-6
        assert 1500.0 - 1e-6 <= cam.center[2] <= 2500.0 + 1e-6
        np.testing.assert_allclose(cam.project(target[None])[0], [319.5, 239.5], atol=1e-9)
        # a 1.8 m person standing at the centre fills about 60% of the image height
        feet, top = cam.project(np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1800.0]]))
        assert 0.5 * 480 < feet[1] - top[1] < 0.7 * 480
        # image x axis is horizontal: the camera is not rolled
        assert abs(cam.R[0, 2]) < 1e-12
    azimuths = np.sort(np.arctan2([c.center[1] for c in rig], [c.center[0] for c in rig]))
    gaps = np.diff(np.concatenate([azimuths, azimuths[:1] + 2 * np.pi]))
    assert gaps.max() < np.deg2rad(80)  # all around the volume


def _assert_same_rig(a: Rig, b: Rig, sizes=True):
    assert a.names == b.names
    for x, y in zip(a, b):
        np.testing.assert_allclose(x.K, y.K, atol=1e-12)
        np.testing.assert_allclose(x.dist, y.dist, atol=1e-15)
        np.testing.assert_allclose(x.R, y.R, atol=1e-12)
        np.testing.assert_allclose(x.T, y.T, atol=1e-9)
        if sizes:
            assert x.size == y.size


def test_yml_round_trip(tmp_path):
    rig = _distorted_rig(np.random.default_rng(SEED))
    rig.save(tmp_path)
    assert (tmp_path / "intri.yml").is_file() and (tmp_path / "extri.yml").is_file()
    _assert_same_rig(rig, Rig.load(tmp_path))
    # metres in the file
    fs = cv2.FileStorage(str(tmp_path / "extri.yml"), cv2.FILE_STORAGE_READ)
    np.testing.assert_allclose(fs.getNode("T_C1").mat().ravel() * 1000.0, rig["C1"].T)
    fs.release()


def test_toml_round_trip(tmp_path):
    rig = _distorted_rig(np.random.default_rng(SEED))
    rig.save_toml(tmp_path / "Calib.toml")
    _assert_same_rig(rig, Rig.load(tmp_path / "Calib.toml"))
    _assert_same_rig(rig, Rig.load(tmp_path))  # found in the folder


EASYMOCAP_INTRI = """%YAML:1.0
---
names:
  - "01"
  - "02"
K_01: !!opencv-matrix
  rows: 3
  cols: 3
  dt: d
  data: [1000.0, 0.0, 512.0, 0.0, 1000.0, 384.0, 0.0, 0.0, 1.0]
dist_01: !!opencv-matrix
  rows: 1
  cols: 5
  dt: d
  data: [-0.1, 0.01, 0.0, 0.0, 0.0]
K_02: !!opencv-matrix
  rows: 3
  cols: 3
  dt: d
  data: [900.0, 0.0, 500.0, 0.0, 900.0, 380.0, 0.0, 0.0, 1.0]
dist_02: !!opencv-matrix
  rows: 1
  cols: 5
  dt: d
  data: [0.0, 0.0, 0.0, 0.0, 0.0]
"""

EASYMOCAP_EXTRI = """%YAML:1.0
---
names:
  - "01"
  - "02"
R_01: !!opencv-matrix
  rows: 3
  cols: 1
  dt: d
  data: [1.2, 0.1, -0.2]
T_01: !!opencv-matrix
  rows: 3
  cols: 1
  dt: d
  data: [0.1, 1.2, 3.5]
R_02: !!opencv-matrix
  rows: 3
  cols: 1
  dt: d
  data: [1.3, -0.4, 0.3]
T_02: !!opencv-matrix
  rows: 3
  cols: 1
  dt: d
  data: [-0.2, 1.0, 4.0]
"""


def test_reads_easymocap_files_written_elsewhere(tmp_path):
    (tmp_path / "intri.yml").write_text(EASYMOCAP_INTRI)
    (tmp_path / "extri.yml").write_text(EASYMOCAP_EXTRI)
    rig = Rig.load(tmp_path)
    assert rig.names == ("01", "02")
    cam = rig["01"]
    assert cam.size is None  # EasyMocap does not always store the size
    np.testing.assert_allclose(cam.T, [100.0, 1200.0, 3500.0])
    np.testing.assert_allclose(cam.R, cv2.Rodrigues(np.array([1.2, 0.1, -0.2]))[0])
    np.testing.assert_allclose(cam.dist, [-0.1, 0.01, 0, 0, 0])
    assert Rig.load(tmp_path, names=["02"]).names == ("02",)


POSE2SIM_TOML = """[cam_01]
name = "cam_01"
size = [ 1920.0, 1080.0,]
matrix = [ [ 1500.0, 0.0, 960.0,], [ 0.0, 1500.0, 540.0,], [ 0.0, 0.0, 1.0,],]
distortions = [ -0.05, 0.01, 0.0, 0.0,]
rotation = [ 1.5, 0.2, -0.1,]
translation = [ 0.3, 1.1, 4.2,]
fisheye = false

[metadata]
adjusted = false
error = 0.0
"""


def test_reads_pose2sim_toml(tmp_path):
    (tmp_path / "Calib_board.toml").write_text(POSE2SIM_TOML)
    rig = Rig.load(tmp_path)
    cam = rig["cam_01"]
    assert cam.size == (1920, 1080)
    np.testing.assert_allclose(cam.dist, [-0.05, 0.01, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(cam.T, [300.0, 1100.0, 4200.0])


def test_named_camera_missing_is_an_error(tmp_path):
    (tmp_path / "intri.yml").write_text(EASYMOCAP_INTRI.replace('  - "02"\n', '  - "02"\n  - "03"\n', 1))
    (tmp_path / "extri.yml").write_text(EASYMOCAP_EXTRI)
    with pytest.raises(CalibrationError, match="'03'.*missing|missing.*'03'|\\['03'\\]"):
        Rig.load(tmp_path)
    with pytest.raises(CalibrationError, match="not calibrated"):
        Rig.default().subset(["C1", "C9"])


def test_rotation_that_is_no_rotation_is_an_error(tmp_path):
    rig = Rig.default(n_cameras=2)
    rig.save(tmp_path)
    fs = cv2.FileStorage(str(tmp_path / "extri.yml"), cv2.FILE_STORAGE_WRITE)
    fs.startWriteStruct("names", cv2.FileNode_SEQ)
    for n in rig.names:
        fs.write("", n)
    fs.endWriteStruct()
    for c in rig:
        fs.write(f"Rot_{c.name}", np.asarray(c.R) * (1.1 if c.name == "C2" else 1.0))
        fs.write(f"T_{c.name}", c.T.reshape(3, 1) / 1000.0)
    fs.release()
    with pytest.raises(CalibrationError, match="'C2'.*no rotation"):
        Rig.load(tmp_path)
    reflection = np.diag([1.0, 1.0, -1.0])
    with pytest.raises(CalibrationError, match="no rotation"):
        Camera("x", np.eye(3), np.zeros(5), reflection, np.zeros(3))


def test_bad_values_are_errors(tmp_path):
    K = Rig.default()[0].K
    with pytest.raises(CalibrationError, match="non-finite"):
        Camera("x", K, np.zeros(5), np.eye(3), [0.0, np.nan, 0.0])
    with pytest.raises(CalibrationError, match="coefficients"):
        Camera("x", K, np.zeros(3), np.eye(3), np.zeros(3))
    with pytest.raises(CalibrationError, match="fx, fy > 0"):
        Camera("x", np.diag([-1.0, 1.0, 1.0]), np.zeros(5), np.eye(3), np.zeros(3))
    with pytest.raises(CalibrationError, match="size"):
        Camera("x", K, np.zeros(5), np.eye(3), np.zeros(3), size=(640.5, 480))
    with pytest.raises(CalibrationError, match="not found"):
        Rig.load(tmp_path / "nope")
    with pytest.raises(CalibrationError, match="no calibration"):
        Rig.load(tmp_path)
    (tmp_path / "Calib.toml").write_text("[cam]\nmatrix = [1, 2\n")
    with pytest.raises(CalibrationError, match="invalid TOML"):
        Rig.load(tmp_path)
    assert issubclass(CalibrationError, InputDataError)


def test_scaled_camera_matches_resized_image():
    cam = Rig.default()[0]
    half = cam.scaled(0.5)
    assert half.size == (320, 240)
    P = _points(np.random.default_rng(SEED))
    # cv2.resize convention: u_half = 0.5 * (u + 0.5) - 0.5
    np.testing.assert_allclose(half.project(P), 0.5 * (cam.project(P) + 0.5) - 0.5, atol=1e-9)


from hypothesis import given  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

_small = st.floats(-1.0, 1.0, allow_nan=False)


@given(rvec=st.tuples(_small, _small, _small), f=st.floats(300.0, 1500.0), aspect=st.floats(0.9, 1.1),
       k1=st.floats(-0.3, 0.3), k2=st.floats(-0.1, 0.1), p=st.tuples(st.floats(-0.005, 0.005), st.floats(-0.005, 0.005)),
       seed=st.integers(0, 2**31 - 1))
def test_projection_and_rays_property(rvec, f, aspect, k1, k2, p, seed):
    R = cv2.Rodrigues(np.array(rvec, dtype=np.float64) * 3.0)[0]
    K = np.array([[f, 0.0, 320.0], [0.0, f * aspect, 240.0], [0.0, 0.0, 1.0]])
    cam = Camera("x", K, [k1, k2, p[0], p[1], 0.0], R, [10.0, -20.0, 3000.0], (640, 480))
    rng = np.random.default_rng(seed)
    # points in front of the camera, within about 30 degrees of its axis (where the lens model holds)
    xy = rng.uniform(-0.55, 0.55, size=(50, 2))
    z = rng.uniform(500.0, 8000.0, size=50)
    P = (np.c_[xy * z[:, None], z] - cam.T) @ cam.R  # camera frame -> world
    uv = cam.project(P)
    ref = cv2.projectPoints(P, cam.rvec, cam.T, cam.K, cam.dist)[0].reshape(-1, 2)
    assert np.abs(uv - ref).max() < 1e-6
    want = (P - cam.center) / np.linalg.norm(P - cam.center, axis=1, keepdims=True)
    assert np.abs(cam.rays(uv) - want).max() < 1e-8


# --- Qualisys .qca.txt ---------------------------------------------------------------------------

_QCA = """<?xml version='1.0' encoding='ASCII'?>
<calibration source="test" type="regular">
  <cameras>
    <camera active="1" serial="down" model="none">
      <fov_video bottom="799" left="10" right="1009" top="0"/>
      <transform r11="1" r12="0" r13="0" r21="0" r22="1" r23="0" r31="0" r32="0" r33="1" x="0" y="0" z="3000"/>
      <intrinsic centerPointU="32640" centerPointV="25600" focalLengthU="96000" focalLengthV="96000" focallength="9.0"
        radialDistortion1="0.1" radialDistortion2="0" radialDistortion3="0" skew="0"
        tangentalDistortion1="0.001" tangentalDistortion2="0"/>
    </camera>
    <camera active="0" serial="off" model="none">
      <transform r11="1" r12="0" r13="0" r21="0" r22="1" r23="0" r31="0" r32="0" r33="1" x="0" y="0" z="0"/>
      <intrinsic centerPointU="0" centerPointV="0" focalLengthU="64" focalLengthV="64"
        radialDistortion1="0" radialDistortion2="0" tangentalDistortion1="0" tangentalDistortion2="0"/>
    </camera>
    <camera active="1" serial="side" model="none">
      <fov_video bottom="799" left="0" right="999" top="0"/>
      <transform r11="1" r12="0" r13="0" r21="0" r22="0" r23="1" r31="0" r32="-1" r33="0" x="0" y="-3000" z="1000"/>
      <intrinsic centerPointU="32000" centerPointV="25600" focalLengthU="96000" focalLengthV="128000" focallength="9.0"
        radialDistortion1="0" radialDistortion2="0" radialDistortion3="0" skew="0"
        tangentalDistortion1="0" tangentalDistortion2="0"/>
    </camera>
  </cameras>
</calibration>
"""


def test_qca_reader_against_a_projection_worked_by_hand(tmp_path):
    path = tmp_path / "Calib.qca.txt"
    path.write_text(_QCA)
    rig = Rig.load(tmp_path)  # found in the folder; the inactive camera is skipped
    assert rig.names == ("down", "side")
    assert Rig.load(path).names == rig.names
    down, side = rig["down"], rig["side"]
    # Intrinsics in 1/64 pixel, the principal point relative to the video window (left = 10).
    np.testing.assert_allclose(down.K, [[1500.0, 0.0, 500.0], [0.0, 1500.0, 400.0], [0.0, 0.0, 1.0]])
    np.testing.assert_allclose(down.center, [0.0, 0.0, 3000.0])  # x, y, z: the camera's centre in mm
    assert down.size is None
    # "down": M = I, C = (0, 0, 3000): it looks along world -z (Qualisys's camera looks along its
    # -z, y up). X = (100, 200, 0): X - C = (100, 200, -3000); OpenCV frame diag(1, -1, -1) M (X - C)
    # = (100, -200, 3000); x = 1/30, y = -1/15, r^2 = 1/180.
    # k1 = 0.1: radial = 1 + 0.1 / 180; p1 = 0.001: dx = 2 p1 x y = -0.002 / 450, dy = p1 (r^2 + 2 y^2).
    x, y, r2 = 1 / 30, -1 / 15, 1 / 180
    radial = 1 + 0.1 * r2
    xd = x * radial + 2 * 0.001 * x * y
    yd = y * radial + 0.001 * (r2 + 2 * y * y)
    want = [500 + 1500 * xd, 400 + 1500 * yd]
    np.testing.assert_allclose(down.project([[100.0, 200.0, 0.0]])[0], want, atol=1e-9)
    assert abs(want[0] - 550.0) < 0.05 and abs(want[1] - 300.0) < 0.1  # the pinhole part: (550, 300)
    # "side": at (0, -3000, 1000), M's rows are its axes in the world: x_q = +x, y_q = +z (up),
    # z_q = -y (it looks along +y). fy = 2000, principal point (500, 400).
    np.testing.assert_allclose(side.axis, [0.0, 1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(side.project([[0.0, 0.0, 1000.0]])[0], [500.0, 400.0], atol=1e-9)
    # 100 mm right and 100 mm up at 3 m: (500 + 1500 / 30, 400 - 2000 / 30)
    np.testing.assert_allclose(side.project([[100.0, 0.0, 1100.0]])[0], [550.0, 400.0 - 2000.0 / 30.0], atol=1e-9)


def test_qca_video_letterboxed_from_the_window_worked_by_hand(tmp_path):
    # Pose2Sim's demo: two 1080 x 1920 videos hold the 1088 x 1920 window scaled by 1080 / 1088 with
    # 7 black rows above and below. Here the "down" camera's 1000 x 800 window in a 900 x 800
    # video: scaled by 0.9 to 900 x 720, 40 black rows above and below.
    path = tmp_path / "Calib.qca.txt"
    path.write_text(_QCA)
    rig = load_qca(path, frame_sizes={"down": (900, 800), "side": (1000, 800)})
    down, side = rig["down"], rig["side"]
    assert down.size == (900, 800) and side.size == (1000, 800)
    # u' = 0.9 (u + 0.5) - 0.5, v' = 0.9 (v + 0.5) - 0.5 + 40 on the window's K (fx 1500, (500, 400))
    np.testing.assert_allclose(down.K, [[1350.0, 0.0, 449.95], [0.0, 1350.0, 399.95], [0.0, 0.0, 1.0]])
    np.testing.assert_allclose(side.K, load_qca(path)["side"].K)  # the video is the window: unchanged
    assert load_qca(path, frame_sizes={"side": (1000, 800)})["down"].size is None
    u, v = load_qca(path)["down"].project([[100.0, 200.0, 0.0]])[0]
    np.testing.assert_allclose(down.project([[100.0, 200.0, 0.0]])[0], [0.9 * (u + 0.5) - 0.5, 0.9 * (v + 0.5) - 0.5 + 40.0],
                               atol=1e-9)
    # The same with pixels: a blob drawn near (u, v) in the window, resized by cv2 and padded: its
    # centroid moves as the mapping says (within 0.02 px).
    win = np.zeros((800, 1000), np.float32)
    yy, xx = np.mgrid[0:800, 0:1000]
    win[(xx - u) ** 2 + (yy - v) ** 2 < 30.0 ** 2] = 1.0
    small = cv2.resize(win, (900, 720), interpolation=cv2.INTER_AREA)
    frame = np.zeros((800, 900), np.float32)
    frame[40:760] = small
    ys, xs = np.mgrid[0:800, 0:900]
    centroid = [(xs * frame).sum() / frame.sum(), (ys * frame).sum() / frame.sum()]
    cw = [(xx * win).sum() / win.sum(), (yy * win).sum() / win.sum()]
    np.testing.assert_allclose(centroid, [0.9 * (cw[0] + 0.5) - 0.5, 0.9 * (cw[1] + 0.5) - 0.5 + 40.0], atol=0.02)
    with pytest.raises(CalibrationError, match="'down'.*frame size"):
        load_qca(path, frame_sizes={"down": (0, 800)})


def test_qca_reader_errors_name_the_file_and_camera(tmp_path):
    bad = tmp_path / "a.qca.txt"
    bad.write_text("<calibration><cameras>")
    with pytest.raises(CalibrationError, match="a.qca.txt.*invalid XML"):
        Rig.load(bad)
    bad.write_text(_QCA.replace('focalLengthU="96000"', 'focalLengthU="abc"', 1))
    with pytest.raises(CalibrationError, match="'down'.*focalLengthU='abc'"):
        Rig.load(bad)
    bad.write_text(_QCA.replace('r11="1" r12="0" r13="0" r21="0" r22="1"', 'r11="2" r12="0" r13="0" r21="0" r22="1"', 1))
    with pytest.raises(CalibrationError, match="no rotation"):
        Rig.load(bad)
    bad.write_text(_QCA.replace('<transform r11="1" r12="0" r13="0" r21="0" r22="0" r23="1"', '<transfor r11="1" r12="0" r13="0" r21="0" r22="0" r23="1"').replace("</calibration>", "</calibration>"))
    with pytest.raises(CalibrationError):
        Rig.load(bad)
    bad.write_text("<other/>")
    with pytest.raises(CalibrationError, match="not a Qualisys calibration"):
        Rig.load(bad)


def test_a_sequence_maps_a_qca_window_to_its_frames(tmp_path):
    # Sequence.open reads the frames' sizes and gives them to load_qca: the "down" camera's frames
    # are 900 x 800 (its 1000 x 800 window scaled and letterboxed), "side"'s are its window.
    from hybridtrack.sequence import Sequence

    (tmp_path / "Calib.qca.txt").write_text(_QCA)
    for name, (w, h) in {"down": (900, 800), "side": (1000, 800)}.items():
        (tmp_path / "images" / name).mkdir(parents=True)
        cv2.imwrite(str(tmp_path / "images" / name / "000000.png"), np.zeros((h, w, 3), np.uint8))
    seq = Sequence.open(tmp_path)
    want = load_qca(tmp_path / "Calib.qca.txt", frame_sizes={"down": (900, 800), "side": (1000, 800)})
    for name in ("down", "side"):
        np.testing.assert_array_equal(seq.rig[name].K, want[name].K)
        assert seq.rig[name].size == want[name].size
    assert seq.rig["down"].K[0, 0] == 1350.0 and seq.rig["side"].K[0, 0] == 1500.0
    assert Sequence.open(tmp_path, cameras=["side"]).rig.names == ("side",)
