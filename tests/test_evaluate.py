"""Metrics of a track against ground truth, and reading interrupted runs."""

import json

import numpy as np
import pytest

from hybridtrack.errors import InputDataError
from hybridtrack.evaluate import compute_metrics, evaluate_track, frames_from_jsonl, load_ground_truth, wrap_angle


def test_metrics_on_a_known_offset():
    rng = np.random.default_rng(0)
    gt = rng.normal(0, 500, (10, 15, 3))
    est = gt.copy()
    est[:, :, 0] += 30.0          # every joint 30 mm off
    est[4, 3, 1] += 400.0         # one joint of frame 4 far off
    m = compute_metrics(est, gt)
    e43 = np.hypot(30.0, 400.0)
    assert m.mpjpe_mm == pytest.approx((149 * 30.0 + e43) / 150)
    assert m.rmse_mm == pytest.approx(np.sqrt((149 * 900.0 + e43**2) / 150))
    assert m.worst_frame == 4 and m.frames_over_100mm == 0 and m.frames_any_joint_over_100mm == 1
    assert m.per_joint_mm["r_shoulder"] > m.per_joint_mm["pelvis"]
    assert "MPJPE" in m.table()


def test_angle_rmse_wraps_and_ignores_global_entries():
    gt = np.zeros((5, 25))
    est = np.zeros((5, 25))
    est[:, 5] = 2.0                       # heading: global, not counted
    est[:, 6] = np.radians(10.0)          # one articulation entry 10 degrees off
    gt[:, 7], est[:, 7] = np.pi - 0.01, -np.pi + 0.01   # 0.02 rad apart across the wrap
    j = np.zeros((5, 15, 3))
    m = compute_metrics(j, j, est, gt)
    n_art = 21
    expected = np.degrees(np.sqrt((np.radians(10.0) ** 2 + 0.02**2) / n_art))
    assert m.angle_rmse_deg == pytest.approx(expected, rel=1e-6)
    assert wrap_angle(np.pi) == pytest.approx(np.pi) and wrap_angle(-np.pi) == pytest.approx(np.pi)


def test_bad_shapes_and_missing_frames_are_refused(tmp_path):
    with pytest.raises(InputDataError, match="shape"):
        compute_metrics(np.zeros((3, 14, 3)), np.zeros((3, 14, 3)))
    with pytest.raises(InputDataError, match="frames"):
        compute_metrics(np.zeros((3, 15, 3)), np.zeros((4, 15, 3)))
    track = {"joints": np.zeros((2, 15, 3)), "frames": np.array([0, 9])}
    with pytest.raises(InputDataError, match=r"\[9\]"):
        evaluate_track(track, {"joints": np.zeros((3, 15, 3)), "frames": np.arange(3)})
    with pytest.raises(InputDataError, match="not found"):
        load_ground_truth(tmp_path / "nope.npz")
    (tmp_path / "bad.npz").write_bytes(b"not a zip")
    with pytest.raises(InputDataError, match="bad.npz"):
        load_ground_truth(tmp_path / "bad.npz")


def test_an_interrupted_runs_frames_are_readable(tmp_path):
    rows = [{"frame": i, "pose": [0.0] * 25, "joints": [[float(i)] * 3] * 15, "distance": 1.0, "seconds": 0.1}
            for i in range(3)]
    text = "\n".join(json.dumps(r) for r in rows) + '\n{"frame": 3, "pose": [0.0, '   # cut mid-write
    (tmp_path / "frames.jsonl").write_text(text)
    t = frames_from_jsonl(tmp_path / "frames.jsonl")
    assert t["joints"].shape == (3, 15, 3) and list(t["frames"]) == [0, 1, 2]
