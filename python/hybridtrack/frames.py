"""The values that pass between the pipeline and the filter: one frame's observation in, one
frame's estimate out, and a run's frames. No files, no particles, no imports above ``body``."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from .body import DOF_NAMES, JOINT_NAMES, N_DOF


class Observation(NamedTuple):
    """One frame's data for the filter: hull ``points (S, 3)`` and unit ``normals (S, 3)``."""

    points: np.ndarray
    normals: np.ndarray


@dataclass
class FrameResult:
    """One frame's estimate and diagnostics: ``pose (25,)``, ``joints (15, 3)`` mm, D of the
    estimate, seconds, hull points, effective sample size; whether the track was
    (re-)initialised or lost in this frame; ``timings`` per stage in seconds."""

    frame: int
    pose: np.ndarray
    joints: np.ndarray
    distance: float
    seconds: float
    n_points: int
    ess: float
    reinitialised: bool = False
    lost: bool = False
    timings: dict = field(default_factory=dict)

    def to_json(self) -> dict:
        return {
            "frame": self.frame, "pose": self.pose.tolist(), "joints": self.joints.tolist(),
            "distance": self.distance, "seconds": self.seconds, "n_points": self.n_points, "ess": self.ess,
            "reinitialised": self.reinitialised, "lost": self.lost, "timings": self.timings,
        }


class TrackResult:
    """The frames of a run, with array views of them (``poses (T, 25)``, ``joints (T, 15, 3)``)."""

    def __init__(self, frames: list[FrameResult]):
        self.frames = frames

    def __len__(self) -> int:
        return len(self.frames)

    @property
    def poses(self) -> np.ndarray:
        return np.array([r.pose for r in self.frames]).reshape(-1, N_DOF)

    @property
    def joints(self) -> np.ndarray:
        return np.array([r.joints for r in self.frames]).reshape(-1, len(JOINT_NAMES), 3)

    @property
    def frame_ids(self) -> np.ndarray:
        return np.array([r.frame for r in self.frames], dtype=int)

    @property
    def distance(self) -> np.ndarray:
        return np.array([r.distance for r in self.frames])

    @property
    def seconds(self) -> np.ndarray:
        return np.array([r.seconds for r in self.frames])

    def to_arrays(self) -> dict:
        """The arrays of ``track.npz``."""
        return {
            "joints": self.joints, "joint_names": np.array(JOINT_NAMES), "pose": self.poses,
            "dof_names": np.array(DOF_NAMES), "frames": self.frame_ids, "distance": self.distance,
            "seconds": self.seconds,
            "reinitialised": np.array([r.reinitialised for r in self.frames], dtype=bool),
            "n_points": np.array([r.n_points for r in self.frames], dtype=int),
        }


__all__ = ["Observation", "FrameResult", "TrackResult"]
