"""TRC, C3D, CSV and BVH exports of a run: each read back and compared with what was written."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hybridtrack import JOINT_NAMES, forward_kinematics
from hybridtrack.errors import InputDataError
from hybridtrack.export import (FORMATS, TrackData, export_run, read_c3d, read_trc, read_track, write_c3d,
                                write_csv, write_trc)
from hybridtrack.mocap import bvh_joints_world, read_bvh
from hybridtrack.mocap.procedural import generate


@pytest.fixture(scope="module")
def clip():
    return generate("walk", 24, fps=50.0, seed=4)


def _run_folder(path, clip, *, start=5, gap=None, fps_in="summary"):
    """An OUT folder as ``track`` writes it: track.npz and summary.json (with the body)."""
    path.mkdir(parents=True, exist_ok=True)
    joints = forward_kinematics(clip.poses, clip.body).joints.copy()
    poses = clip.poses.copy()
    if gap is not None:  # frames without an estimate
        joints[gap] = np.nan
        poses[gap] = np.nan
    T = len(joints)
    arrays = {"joints": joints, "joint_names": np.array(JOINT_NAMES), "pose": poses,
              "frames": np.arange(start, start + T), "distance": np.ones(T), "seconds": np.full(T, 0.1)}
    if fps_in == "npz":
        arrays["fps"] = np.array(clip.fps)
    np.savez(path / "track.npz", **arrays)
    summary = {"body": clip.body.to_dict(), "frames_done": T}
    if fps_in == "summary":
        summary["fps"] = clip.fps
    (path / "summary.json").write_text(json.dumps(summary))
    return joints


def test_trc_header_as_opensim_reads_it_and_round_trip(tmp_path, clip):
    joints = _run_folder(tmp_path / "out", clip, start=5, gap=[3, 4])
    path = export_run(tmp_path / "out", "trc")
    assert path == tmp_path / "out" / "track.trc"
    lines = path.read_text().splitlines()
    assert lines[0].split("\t")[:3] == ["PathFileType", "4", "(X/Y/Z)"]
    head = dict(zip(lines[1].split("\t"), lines[2].split("\t")))
    assert head == {"DataRate": "50", "CameraRate": "50", "NumFrames": "24", "NumMarkers": "15", "Units": "mm",
                    "OrigDataRate": "50", "OrigDataStartFrame": "6", "OrigNumFrames": "24"}
    assert [n for n in lines[3].split("\t") if n] == ["Frame#", "Time", *JOINT_NAMES]
    assert lines[4].split("\t")[2:5] == ["X1", "Y1", "Z1"] and lines[4].split("\t")[-1] == "Z15"
    first = lines[6].split("\t")
    assert first[0] == "6" and float(first[1]) == pytest.approx(5 / 50.0)   # Frame# from the sequence, Time in s
    back = read_trc(path)
    assert back["names"] == list(JOINT_NAMES) and back["fps"] == 50.0
    np.testing.assert_array_equal(back["frames"], np.arange(5, 29))
    np.testing.assert_allclose(back["joints"], joints, atol=1e-5, equal_nan=True)
    assert np.isnan(back["joints"][3]).all() and "NaN" in lines[6 + 3]


def test_trc_is_y_up_and_metres_on_request(tmp_path, clip):
    _run_folder(tmp_path / "out", clip)
    track = read_track(tmp_path / "out")
    path = write_trc(tmp_path / "m.trc", track, units="m")
    rows = np.array([[float(v) for v in l.split("\t")] for l in path.read_text().splitlines()[6:]])
    head_y = rows[:, 2 + 3 * JOINT_NAMES.index("head") + 1]
    ankle_y = rows[:, 2 + 3 * JOINT_NAMES.index("r_ankle") + 1]
    # Y is up: the head is ~1.5 m above the ankle, in metres.
    assert np.all(head_y - ankle_y > 1.2) and np.all(head_y - ankle_y < 2.0)
    # The world's z is the TRC's Y; the world's y is the TRC's -Z.
    pelvis = track.joints[:, 0]
    np.testing.assert_allclose(rows[:, 2:5], np.stack([pelvis[:, 0], pelvis[:, 2], -pelvis[:, 1]], 1) / 1000, atol=1e-6)
    back = read_trc(path)
    assert back["units"] == "m"
    np.testing.assert_allclose(back["joints"], track.joints, atol=1e-3)


def test_c3d_read_back_by_the_library(tmp_path, clip):
    joints = _run_folder(tmp_path / "out", clip, start=2, gap=[0, 7], fps_in="npz")
    path = export_run(tmp_path / "out", "c3d", tmp_path / "x.c3d")
    back = read_c3d(path)
    assert back["names"] == list(JOINT_NAMES)
    assert back["fps"] == 50.0 and back["units"] == "mm" and back["first_frame"] == 3
    assert back["joints"].shape == joints.shape
    np.testing.assert_allclose(back["joints"], joints, atol=1e-3, equal_nan=True)   # float32 storage
    assert np.isnan(back["joints"][7]).all() and np.isfinite(back["joints"][8]).all()


def test_csv_has_a_header_row_and_the_joints(tmp_path, clip):
    joints = _run_folder(tmp_path / "out", clip, gap=[1])
    path = export_run(tmp_path / "out", "csv")
    lines = path.read_text().splitlines()
    head = lines[0].split(",")
    assert head[:5] == ["frame", "time_s", "pelvis_x_mm", "pelvis_y_mm", "pelvis_z_mm"] and len(head) == 2 + 45
    assert len(lines) == 1 + 24
    data = np.genfromtxt(path, delimiter=",", skip_header=1)
    np.testing.assert_array_equal(data[:, 0], np.arange(5, 29))
    np.testing.assert_allclose(data[:, 1], np.arange(5, 29) / 50.0, atol=1e-6)
    np.testing.assert_allclose(data[:, 2:].reshape(-1, 15, 3), joints, atol=1e-5, equal_nan=True)
    assert lines[2].endswith(",,,")  # the frame without an estimate: empty cells


def test_bvh_export_reproduces_the_joints(tmp_path, clip):
    joints = _run_folder(tmp_path / "out", clip, gap=[0, 1])
    path = export_run(tmp_path / "out", "bvh", tmp_path / "t.bvh")
    motion = read_bvh(path)
    assert motion.fps == pytest.approx(50.0) and motion.n_frames == 24
    back, _, scale = bvh_joints_world(motion)
    assert scale == 1000.0
    np.testing.assert_allclose(back[2:], joints[2:], atol=0.01)
    np.testing.assert_allclose(back[0], joints[2], atol=0.01)   # before the first estimate: held


def test_interrupted_run_exports_from_frames_jsonl(tmp_path, clip):
    out = tmp_path / "out"
    out.mkdir()
    joints = forward_kinematics(clip.poses, clip.body).joints
    rows = [json.dumps({"frame": i, "joints": joints[i].tolist(), "pose": clip.poses[i].tolist()}) for i in range(6)]
    (out / "frames.jsonl").write_text("\n".join(rows) + '\n{"frame": 6, "joi')   # cut short
    track = read_track(out, fps=25.0)
    assert track.n_frames == 6 and track.fps == 25.0
    np.testing.assert_allclose(track.joints, joints[:6])


def test_clear_errors(tmp_path, clip):
    with pytest.raises(InputDataError, match="no such folder"):
        read_track(tmp_path / "nothing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputDataError, match="no track.npz or frames.jsonl"):
        read_track(tmp_path / "empty")
    _run_folder(tmp_path / "nofps", clip, fps_in=None)
    with pytest.raises(InputDataError, match="no frame rate"):
        read_track(tmp_path / "nofps")
    assert read_track(tmp_path / "nofps", fps=30.0).fps == 30.0
    with pytest.raises(InputDataError, match="unknown export format 'fbx'"):
        export_run(tmp_path / "nofps", "fbx", fps=30.0)
    with pytest.raises(InputDataError, match="applies to TRC only"):
        export_run(tmp_path / "nofps", "csv", fps=30.0, units="m")
    (tmp_path / "text").mkdir()
    (tmp_path / "text" / "track.npz").write_text("joints = 1\n")
    with pytest.raises(InputDataError, match="not an .npz archive") as exc:
        read_track(tmp_path / "text")
    assert "pickle" not in str(exc.value)
    only_joints = TrackData(joints=np.zeros((2, 15, 3)), frames=np.arange(2), fps=30.0)
    with pytest.raises(InputDataError, match="needs the run's poses"):
        from hybridtrack.export import export_track
        export_track(only_joints, "bvh", tmp_path / "x.bvh")


def test_every_format_is_written(tmp_path, clip):
    _run_folder(tmp_path / "out", clip)
    track = read_track(tmp_path / "out")
    for to, suffix in FORMATS.items():
        p = export_run(tmp_path / "out", to)
        assert p.suffix == suffix and p.stat().st_size > 0
    assert write_csv(tmp_path / "a.csv", track).exists() and write_c3d(tmp_path / "a.c3d", track).exists()


def test_cli_export(tmp_path, clip, capsys):
    from hybridtrack.cli import main

    joints = _run_folder(tmp_path / "out", clip)
    assert main(["export", str(tmp_path / "out"), "--to", "trc", "--units", "m"]) == 0
    assert "track.trc" in capsys.readouterr().out
    np.testing.assert_allclose(read_trc(tmp_path / "out" / "track.trc")["joints"], joints, atol=1e-3)
    assert main(["export", str(tmp_path / "out"), "--to", "c3d", "--out", str(tmp_path / "a.c3d")]) == 0
    assert read_c3d(tmp_path / "a.c3d")["names"] == list(JOINT_NAMES)
    assert main(["export", str(tmp_path / "nothing"), "--to", "csv"]) == 2
    assert "no such folder" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["export", str(tmp_path / "out"), "--to", "fbx"])
