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
