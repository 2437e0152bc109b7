"""The sequence folder: layout, frame listing, reading, and clear errors on bad inputs."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from hybridtrack.body import JOINT_NAMES
from hybridtrack.cameras import Rig
from hybridtrack.errors import CalibrationError, SequenceError
from hybridtrack.sequence import Sequence

W, H = 160, 120
N_FRAMES = 4
SEED = 5


def _image(k: int, cam: int) -> np.ndarray:
    rng = np.random.default_rng(SEED + 100 * k + cam)
    return rng.integers(0, 256, size=(H, W, 3), dtype=np.uint8)


def make_sequence(root, n_cameras=3, videos=False, masks=True, gt=True, sizes_in_calibration=True):
    rig = Rig.default(n_cameras=n_cameras, size=(W, H))
    if not sizes_in_calibration:
        rig = Rig(tuple(c.with_size(None) for c in rig))
    rig.save(root)
    for ci, name in enumerate(rig.names):
        if videos:
            (root / "videos").mkdir(exist_ok=True)
            vw = cv2.VideoWriter(str(root / "videos" / f"{name}.mp4"), cv2.VideoWriter_fourcc(*"mp4v"), 50, (W, H))
            assert vw.isOpened()
            for k in range(N_FRAMES):
                vw.write(np.full((H, W, 3), 40 * k + 10 * ci, np.uint8))
            vw.release()
        else:
            d = root / "images" / name
            d.mkdir(parents=True)
            for k in range(N_FRAMES):
                cv2.imwrite(str(d / f"{k:06d}.png"), _image(k, ci))
        b = root / "background" / name
        b.mkdir(parents=True)
        for k in range(2):
            cv2.imwrite(str(b / f"{k:03d}.jpg"), _image(50 + k, ci))
        if masks:
            m = root / "masks" / name
            m.mkdir(parents=True)
            for k in range(N_FRAMES):
                mask = np.zeros((H, W), np.uint8)
                mask[20 + k:60, 30:70] = 1  # non-zero = person
                cv2.imwrite(str(m / f"{k:06d}.png"), mask)
    if gt:
        joints = np.random.default_rng(SEED).normal(size=(N_FRAMES, 15, 3)) * 100
        np.savez(root / "ground_truth.npz", joints=joints, joint_names=np.array(JOINT_NAMES), fps=np.float64(50.0),
                 frames=np.arange(N_FRAMES))
    return rig


def test_open_and_read_frames(tmp_path):
    rig = make_sequence(tmp_path)
    seq = Sequence.open(tmp_path)
    assert seq.camera_names == rig.names
    assert seq.frame_names == tuple(f"{k:06d}" for k in range(N_FRAMES)) and seq.n_frames == N_FRAMES
    assert seq.fps == 50.0
    assert seq.ground_truth is not None and seq.ground_truth.joints.shape == (N_FRAMES, 15, 3)
    f = seq.read_frame(2)
    assert f.index == 2 and f.name == "000002" and not f.problems
    np.testing.assert_array_equal(f.images["C2"], _image(2, 1))
    assert set(f.masks) == set(rig.names)
    assert f.masks["C1"].dtype == np.uint8 and set(np.unique(f.masks["C1"])) == {0, 255}
    assert (f.masks["C1"] > 0).sum() == (60 - 22) * 40
    assert [fr.index for fr in seq.frames(1, 3)] == [1, 2]
    bg = seq.background("C3")
    assert len(bg) == 2 and bg[0].shape == (H, W, 3)
    with pytest.raises(IndexError):
        seq.read_frame(N_FRAMES)


def test_subset_of_cameras_and_no_optional_parts(tmp_path):
    make_sequence(tmp_path, masks=False, gt=False)
    seq = Sequence.open(tmp_path, cameras=["C3", "C1"])
    assert seq.camera_names == ("C3", "C1") and seq.fps == 60.0 and seq.ground_truth is None
    assert seq.read_frame(0).masks is None


def test_sizes_come_from_images_when_calibration_lacks_them(tmp_path):
    make_sequence(tmp_path, sizes_in_calibration=False)
    assert Rig.load(tmp_path)[0].size is None
    assert all(c.size == (W, H) for c in Sequence.open(tmp_path).rig)


def test_a_camera_missing_one_instant_loses_only_that_camera_there(tmp_path):
    make_sequence(tmp_path)
    (tmp_path / "images" / "C2" / "000003.png").unlink()
    seq = Sequence.open(tmp_path)
    assert seq.frame_names == ("000000", "000001", "000002", "000003")
    with pytest.raises(SequenceError, match="C2.*000003"):
        seq.read_frame(3)
    frame = seq.read_frame(3, on_error="skip")
    assert "C2" not in frame.images and len(frame.images) == len(seq.camera_names) - 1
    assert any("C2" in p for p in frame.problems)


def test_videos_instead_of_images(tmp_path):
    make_sequence(tmp_path, videos=True, masks=False, gt=False)
    with Sequence.open(tmp_path) as seq:
        assert seq.n_frames == N_FRAMES and seq.fps == 50.0
        f3 = seq.read_frame(3)  # seek
        f1 = seq.read_frame(1)
        assert abs(float(f3.images["C1"].mean()) - 120) < 6 and abs(float(f1.images["C1"].mean()) - 40) < 6
        assert [f.index for f in seq.frames()] == list(range(N_FRAMES))


def test_missing_camera_folder_is_an_error(tmp_path):
    make_sequence(tmp_path)
    for p in (tmp_path / "images" / "C2").iterdir():
        p.unlink()
    (tmp_path / "images" / "C2").rmdir()
    with pytest.raises(SequenceError, match="'C2'.*no frames"):
        Sequence.open(tmp_path)


def test_camera_missing_from_calibration_is_an_error(tmp_path):
    make_sequence(tmp_path)
    with pytest.raises(CalibrationError, match="C7"):
        Sequence.open(tmp_path, cameras=["C1", "C7"])


def test_image_size_disagreeing_with_calibration_is_an_error(tmp_path):
    rig = make_sequence(tmp_path)
    Rig(tuple(c.with_size((W * 2, H * 2)) if c.name == "C2" else c for c in rig)).save(tmp_path)
    with pytest.raises(CalibrationError, match="'C2'.*160x120.*320x240"):
        Sequence.open(tmp_path)


def test_unreadable_image_is_named(tmp_path):
    make_sequence(tmp_path)
    bad = tmp_path / "images" / "C3" / "000002.png"
    bad.write_bytes(b"this is not a png")
    seq = Sequence.open(tmp_path)
    seq.read_frame(1)
    with pytest.raises(SequenceError, match="000002.png.*unreadable"):
        seq.read_frame(2)
    f = seq.read_frame(2, on_error="skip")
    assert set(f.images) == {"C1", "C2"} and set(f.masks) == {"C1", "C2"}
    assert len(f.problems) == 1 and "'C3'" in f.problems[0] and "000002.png" in f.problems[0]


def test_frames_of_different_sizes_are_an_error(tmp_path):
    make_sequence(tmp_path)
    cv2.imwrite(str(tmp_path / "images" / "C1" / "000001.png"), np.zeros((H // 2, W // 2, 3), np.uint8))
    seq = Sequence.open(tmp_path)
    with pytest.raises(SequenceError, match="C1.*000001.png.*80x60"):
        seq.read_frame(1)


def test_missing_mask_folder_and_bad_ground_truth(tmp_path):
    make_sequence(tmp_path)
    np.savez(tmp_path / "ground_truth.npz", joints=np.zeros((3, 14, 3)))
    with pytest.raises(SequenceError, match="ground_truth.npz.*shape"):
        Sequence.open(tmp_path)
    np.savez(tmp_path / "ground_truth.npz", joints=np.zeros((3, 15, 3)))
    for p in (tmp_path / "masks" / "C1").iterdir():
        p.unlink()
    (tmp_path / "masks" / "C1").rmdir()
    with pytest.raises(SequenceError, match="masks.*C1.*missing"):
        Sequence.open(tmp_path)


def test_missing_folder_and_missing_background(tmp_path):
    with pytest.raises(SequenceError, match="not found"):
        Sequence.open(tmp_path / "nope")
    make_sequence(tmp_path)
    seq = Sequence.open(tmp_path)
    for p in (tmp_path / "background" / "C1").iterdir():
        p.unlink()
    (tmp_path / "background" / "C1").rmdir()
    with pytest.raises(SequenceError, match="'C1'.*no background"):
        seq.background("C1")


def test_has_background_and_forward_skips_in_videos(tmp_path):
    make_sequence(tmp_path, videos=True, masks=False, gt=False)
    with Sequence.open(tmp_path) as seq:
        assert seq.has_background
        # Every order of reads gives each frame's own image: 0, then 2 (a forward jump decoded
        # through), then 1 (a seek back), then 3.
        means = {i: float(seq.read_camera(i, "C2")[0].mean()) for i in (0, 2, 1, 3)}
        for i, m in means.items():
            assert abs(m - (40 * i + 10)) < 6, (i, m)
        for p in (tmp_path / "background" / "C3").iterdir():
            p.unlink()
        assert not seq.has_background  # an empty camera folder is no background


# --- JPEG decoding: simplejpeg where it gives OpenCV's pixels, OpenCV everywhere else ------------

def _smooth_image(seed: int, h: int = 96, w: int = 128) -> np.ndarray:
    """Blurred noise: a JPEG of it has real chroma and AC content to up-sample and transform."""
    rng = np.random.default_rng(seed)
    return cv2.GaussianBlur(rng.integers(0, 256, size=(h, w, 3), dtype=np.uint8), (7, 7), 2.0)


@pytest.mark.parametrize("params", [
    [cv2.IMWRITE_JPEG_QUALITY, 90],                                                          # 4:2:0, as the synth writer
    [cv2.IMWRITE_JPEG_QUALITY, 95, cv2.IMWRITE_JPEG_SAMPLING_FACTOR, cv2.IMWRITE_JPEG_SAMPLING_FACTOR_444],
    [cv2.IMWRITE_JPEG_QUALITY, 70, cv2.IMWRITE_JPEG_SAMPLING_FACTOR, cv2.IMWRITE_JPEG_SAMPLING_FACTOR_422],
    [cv2.IMWRITE_JPEG_PROGRESSIVE, 1],
    [cv2.IMWRITE_JPEG_OPTIMIZE, 1, cv2.IMWRITE_JPEG_RST_INTERVAL, 4],
    "gray",
])
def test_jpeg_pixels_are_opencvs(tmp_path, params):
    pytest.importorskip("simplejpeg")
    from hybridtrack.sequence import _decode_jpeg, read_image

    img = _smooth_image(3, 97, 131)        # odd sizes: partial MCUs at the right and bottom edges
    if params == "gray":
        img, params = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY), []
    p = tmp_path / "x.jpg"
    assert cv2.imwrite(str(p), img, params)
    assert _decode_jpeg(p.read_bytes()) is not None          # simplejpeg did decode it
    got, ref = read_image(p), cv2.imread(str(p), cv2.IMREAD_COLOR)
    assert got.dtype == np.uint8 and got.shape == ref.shape == (97, 131, 3)
    assert np.array_equal(got, ref)


def test_synth_writer_jpegs_decode_to_opencvs_pixels(tmp_path):
    pytest.importorskip("simplejpeg")
    from hybridtrack.sequence import _decode_jpeg, read_image
    from hybridtrack.synth.writer import _write_jpeg

    p = tmp_path / "000000.jpg"
    _write_jpeg(p, _smooth_image(4, 120, 160), 90)
    assert _decode_jpeg(p.read_bytes()) is not None
    assert np.array_equal(read_image(p), cv2.imread(str(p), cv2.IMREAD_COLOR))


def _with_exif_orientation(jpeg: bytes, orientation: int) -> bytes:
    """The JPEG with an APP1 EXIF block (little-endian TIFF, one IFD entry: Orientation) after SOI."""
    import struct

    tiff = b"II*\x00" + struct.pack("<I", 8) + struct.pack("<H", 1) + struct.pack("<HHIHH", 0x0112, 3, 1, orientation, 0) + struct.pack("<I", 0)
    body = b"Exif\x00\x00" + tiff
    return jpeg[:2] + b"\xff\xe1" + struct.pack(">H", len(body) + 2) + body + jpeg[2:]


def test_exif_orientation_and_odd_files_are_left_to_opencv(tmp_path):
    from hybridtrack.sequence import _decode_jpeg, read_image

    img = _smooth_image(5, 64, 96)
    ok, buf = cv2.imencode(".jpg", img)
    assert ok
    # Rotated by its EXIF tag (6: 90 degrees clockwise): OpenCV turns it, so OpenCV reads it.
    p = tmp_path / "turned.jpg"
    p.write_bytes(_with_exif_orientation(buf.tobytes(), 6))
    assert _decode_jpeg(p.read_bytes()) is None
    got = read_image(p)
    assert got.shape == (96, 64, 3) and np.array_equal(got, cv2.imread(str(p), cv2.IMREAD_COLOR))
    # A PNG named .jpg is still read (by its content), a truncated JPEG as OpenCV reads it.
    q = tmp_path / "png_really.jpg"
    ok, png = cv2.imencode(".png", img)
    q.write_bytes(png.tobytes())
    assert _decode_jpeg(q.read_bytes()) is None and np.array_equal(read_image(q), img)
    r = tmp_path / "cut.jpg"
    r.write_bytes(buf.tobytes()[: len(buf) // 2])
    ref = cv2.imread(str(r), cv2.IMREAD_COLOR)
    if ref is not None:
        assert np.array_equal(read_image(r), ref)
    # Garbage: the project's error naming the file, not simplejpeg's or OpenCV's.
    g = tmp_path / "garbage.jpg"
    g.write_bytes(b"\xff\xd8\xff\xe0 not a jpeg at all")
    with pytest.raises(SequenceError, match="garbage.jpg"):
        read_image(g)
