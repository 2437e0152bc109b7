"""Metrics, tables and plots: how far a track is from the ground truth.

Position metrics follow HumanEva: the Euclidean distance of each of the 15 joints, in mm,
averaged over joints and frames (MPJPE). RMSE is the root of the mean squared joint distance,
the figure the paper's Table II reports. Joint-angle RMSE compares the articulation entries of the
pose vector, in degrees, wrapped to (-180, 180].
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from .body import DOF_NAMES, GLOBAL_DOFS, JOINT_NAMES
from .errors import InputDataError

#: A frame is "lost" for the robustness count when its mean joint error exceeds this (mm).
LOST_THRESHOLD_MM = 100.0


@dataclass
class Metrics:
    frames: int
    mpjpe_mm: float
    rmse_mm: float
    angle_rmse_deg: float | None
    per_joint_mm: dict
    worst_frame: int
    worst_frame_mm: float
    frames_over_100mm: int
    frames_any_joint_over_100mm: int
    median_mm: float
    p95_mm: float

    def to_dict(self) -> dict:
        return asdict(self)

    def table(self) -> str:
        lines = [
            f"frames                      {self.frames}",
            f"mean joint error (MPJPE)    {self.mpjpe_mm:8.1f} mm",
            f"joint position RMSE         {self.rmse_mm:8.1f} mm",
            "joint angle RMSE            " + ("   n/a" if self.angle_rmse_deg is None else f"{self.angle_rmse_deg:8.1f} deg"),
            f"median / 95th percentile    {self.median_mm:8.1f} / {self.p95_mm:.1f} mm",
            f"worst frame                 {self.worst_frame} ({self.worst_frame_mm:.1f} mm)",
            f"frames over 100 mm (mean)   {self.frames_over_100mm}",
            f"frames with a joint >100 mm {self.frames_any_joint_over_100mm}",
            "",
            "joint          error (mm)",
        ]
        lines += [f"{name:<14} {err:8.1f}" for name, err in self.per_joint_mm.items()]
        return "\n".join(lines)


def _check(a, name, shape_tail):
    a = np.asarray(a, dtype=np.float64)
    if a.ndim != 1 + len(shape_tail) or a.shape[1:] != shape_tail:
        raise InputDataError(f"{name}: expected shape (T, {', '.join(map(str, shape_tail))}), got {a.shape}")
    return a


def wrap_angle(a):
    """Wrap radians to (-pi, pi]."""
    return -((-np.asarray(a) + np.pi) % (2 * np.pi) - np.pi)


def compute_metrics(joints, gt_joints, poses=None, gt_poses=None, frame_ids=None) -> Metrics:
    """Metrics of ``joints (T, 15, 3)`` against ``gt_joints (T, 15, 3)`` (and angles, if both
    ``poses`` and ``gt_poses`` ``(T, 25)`` are given). Frames where either has NaN are skipped."""
    est = _check(joints, "joints", (15, 3))
    gt = _check(gt_joints, "ground-truth joints", (15, 3))
    if est.shape != gt.shape:
        raise InputDataError(f"the track has {est.shape[0]} frames but the ground truth {gt.shape[0]}")
    ok = np.all(np.isfinite(est), axis=(1, 2)) & np.all(np.isfinite(gt), axis=(1, 2))
    if not ok.any():
        raise InputDataError("no frame has both an estimate and a ground truth")
    ids = np.arange(len(est)) if frame_ids is None else np.asarray(frame_ids)
    err = np.linalg.norm(est[ok] - gt[ok], axis=2)  # (T', 15)
    per_frame = err.mean(axis=1)
    worst = int(np.argmax(per_frame))
    angle = None
    if poses is not None and gt_poses is not None:
        p = _check(poses, "poses", (25,))[ok]
        g = _check(gt_poses, "ground-truth poses", (25,))[ok]
        art = [i for i in range(3, 25) if i not in GLOBAL_DOFS]
        d = wrap_angle(p[:, art] - g[:, art])
        angle = float(np.degrees(np.sqrt(np.mean(d**2))))
    return Metrics(
        frames=int(ok.sum()),
        mpjpe_mm=float(err.mean()),
        rmse_mm=float(np.sqrt(np.mean(err**2))),
        angle_rmse_deg=angle,
        per_joint_mm={n: float(v) for n, v in zip(JOINT_NAMES, err.mean(axis=0))},
        worst_frame=int(ids[ok][worst]),
        worst_frame_mm=float(per_frame[worst]),
        frames_over_100mm=int(np.sum(per_frame > LOST_THRESHOLD_MM)),
        frames_any_joint_over_100mm=int(np.sum(err.max(axis=1) > LOST_THRESHOLD_MM)),
        median_mm=float(np.median(err)),
        p95_mm=float(np.percentile(err, 95)),
    )


def load_track(out_dir) -> dict:
    """A track folder's ``track.npz`` (or, for an interrupted run, its ``frames.jsonl``),
    checked (:func:`hybridtrack.export.read_track_arrays`): a damaged or foreign file is an
    :class:`InputDataError` naming it."""
    from .export import read_track_arrays

    return read_track_arrays(out_dir)[0]


def frames_from_jsonl(path) -> dict:
    rows = []
    for n, line in enumerate(Path(path).read_text().splitlines(), 1):
        if not line.strip():
            continue
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError:
            # The last line of an interrupted run may be cut short.
            break
    if not rows:
        raise InputDataError(f"{path}: no finished frame")
    return {
        "joints": np.array([r["joints"] for r in rows]),
        "pose": np.array([r["pose"] for r in rows]),
        "frames": np.array([r["frame"] for r in rows]),
        "distance": np.array([r["distance"] for r in rows]),
        "seconds": np.array([r["seconds"] for r in rows]),
        "joint_names": np.array(JOINT_NAMES),
        "dof_names": np.array(DOF_NAMES),
    }


def load_ground_truth(path) -> dict:
    """``SEQ/ground_truth.npz`` as a dict (joints, frames, poses when present), checked by
    :meth:`hybridtrack.sequence.GroundTruth.load`."""
    from .sequence import GroundTruth

    path = Path(path)
    if not path.exists():
        raise InputDataError(f"{path}: ground truth file not found")
    gt = GroundTruth.load(path)
    out = {"joints": np.asarray(gt.joints), "frames": np.asarray(gt.frames)}
    if gt.poses is not None:
        out["poses"] = np.asarray(gt.poses)
    return out


def evaluate_track(track: dict, gt: dict) -> Metrics:
    """Match the track's frames to the ground truth's by frame index and compute metrics."""
    frames = np.asarray(track["frames"]).astype(int)
    gt_frames = np.asarray(gt.get("frames", np.arange(len(gt["joints"])))).astype(int)
    lookup = {int(f): i for i, f in enumerate(gt_frames)}
    missing = [int(f) for f in frames if int(f) not in lookup]
    if missing:
        raise InputDataError(f"frames {missing[:5]} of the track are not in the ground truth")
    idx = np.array([lookup[int(f)] for f in frames])
    gt_poses = gt["poses"][idx] if "poses" in gt else None
    return compute_metrics(track["joints"], gt["joints"][idx], track.get("pose"), gt_poses, frames)


def plot_joint_angles(track: dict, gt: dict | None, path, dofs=("r_shoulder_rx", "r_elbow_rx", "l_shoulder_rx",
                      "l_elbow_rx", "r_hip_rx", "r_knee_rx", "l_hip_rx", "l_knee_rx")) -> Path:
    """Estimated joint angles against ground truth, like the paper's Fig 6 (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    frames = track["frames"]
    fig, axes = plt.subplots(len(dofs) // 2, 2, figsize=(11, 2.2 * (len(dofs) // 2)), sharex=True)
    for ax, name in zip(axes.ravel(), dofs):
        i = DOF_NAMES.index(name)
        ax.plot(frames, np.degrees(track["pose"][:, i]), color="tab:green", label="estimate")
        if gt is not None and "poses" in gt:
            lookup = {int(f): k for k, f in enumerate(gt.get("frames", np.arange(len(gt["poses"]))))}
            idx = [lookup[int(f)] for f in frames if int(f) in lookup]
            ax.plot(frames[: len(idx)], np.degrees(gt["poses"][idx, i]), color="tab:red", label="ground truth")
        ax.set_title(name, fontsize=9)
        ax.set_ylabel("deg")
    axes.ravel()[0].legend(fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("frame")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


__all__ = ["Metrics", "compute_metrics", "evaluate_track", "load_track", "load_ground_truth", "plot_joint_angles",
           "wrap_angle", "LOST_THRESHOLD_MM"]
