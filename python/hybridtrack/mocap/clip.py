"""A motion clip in the project's own terms: what readers and the procedural generator produce,
and what ``synth`` renders and ``train`` learns from.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from ..body import JOINT_INDEX, BodyDimensions, forward_kinematics
from ..errors import InputDataError

#: Extra surface landmarks the renderer uses to shape hands and feet, when a source has them.
EXTRA_NAMES = ("r_hand", "l_hand", "r_toe", "l_toe")


@dataclass
class MocapClip:
    """A motion in world millimetres, z up.

    ``joints (T, 15, 3)``: the 15 named joints of :data:`hybridtrack.body.JOINT_NAMES`, taken
    from the source skeleton itself (the ground truth). ``extras``: name -> ``(T, 3)`` for the
    landmarks in :data:`EXTRA_NAMES` that the source has (hand ends, toe tips). ``poses (T, 25)``
    and ``body``: the motion retargeted to the cylinder model, when known. ``fps``: frame rate.
    """

    name: str
    fps: float
    joints: np.ndarray
    extras: dict = field(default_factory=dict)
    poses: np.ndarray | None = None
    body: BodyDimensions | None = None
    source: str = ""
    #: Retargeting figures (:class:`hybridtrack.mocap.retarget.RetargetError`) when retargeted.
    retarget_error: object | None = None

    @property
    def n_frames(self) -> int:
        return int(self.joints.shape[0])

    def slice(self, start: int, stop: int) -> "MocapClip":
        return MocapClip(
            name=self.name, fps=self.fps, joints=self.joints[start:stop],
            extras={k: v[start:stop] for k, v in self.extras.items()},
            poses=None if self.poses is None else self.poses[start:stop],
            body=self.body, source=self.source, retarget_error=self.retarget_error,
        )

    def resample(self, fps: float) -> "MocapClip":
        """This clip at ``fps`` frames per second, joints and extras linearly interpolated (poses
        too, after unwrapping their angles). The span is kept: frames at ``k / fps`` for every
        ``k`` up to the clip's last instant. The clip itself when it already runs at ``fps``."""
        if not (np.isfinite(fps) and fps > 0):
            raise InputDataError(f"fps must be positive, got {fps}")
        if not (np.isfinite(self.fps) and self.fps > 0):
            raise InputDataError(f"clip {self.name!r}: its frame rate {self.fps} is not positive")
        if abs(fps - self.fps) < 1e-9 * fps:
            return self
        T = self.n_frames
        if T == 0:
            raise InputDataError(f"clip {self.name!r} has no frames")
        src = np.arange(T) / self.fps
        n = int(math.floor(src[-1] * fps + 1e-9)) + 1
        dst = np.arange(n) / fps

        def interp(a: np.ndarray) -> np.ndarray:
            flat = a.reshape(T, -1)
            return np.stack([np.interp(dst, src, flat[:, c]) for c in range(flat.shape[1])], axis=1).reshape((n,) + a.shape[1:])

        poses = None
        if self.poses is not None:
            p = np.array(self.poses, dtype=np.float64)
            p[:, 3:] = np.unwrap(p[:, 3:], axis=0)
            poses = interp(p)
        return replace(self, fps=float(fps), joints=interp(np.asarray(self.joints, dtype=np.float64)),
                       extras={k: interp(np.asarray(v, dtype=np.float64)) for k, v in self.extras.items()}, poses=poses)

    @classmethod
    def from_poses(cls, poses, body: BodyDimensions | None = None, fps: float = 60.0, name: str = "poses") -> "MocapClip":
        """A clip whose skeleton is the cylinder model itself (for procedural motion and tests)."""
        body = body or BodyDimensions()
        poses = np.asarray(poses, dtype=np.float64)
        kin = forward_kinematics(poses, body)
        j = kin.joints
        extras = {}
        for side in ("r", "l"):
            elbow, wrist = j[:, JOINT_INDEX[f"{side}_elbow"]], j[:, JOINT_INDEX[f"{side}_wrist"]]
            fore = wrist - elbow
            fore /= np.maximum(np.linalg.norm(fore, axis=-1, keepdims=True), 1e-9)
            extras[f"{side}_hand"] = wrist + 0.7 * body.radius(f"{side}_lower_arm") * 2.5 * fore
            # The foot points along the shank frame's +y (forward at the rest pose).
            shank = kin.transforms[:, 6 if side == "r" else 8]
            ankle = j[:, JOINT_INDEX[f"{side}_ankle"]]
            extras[f"{side}_toe"] = ankle + 0.6 * body.length(f"{side}_lower_leg") * 0.4 * shank[:, :3, 1] \
                - 60.0 * shank[:, :3, 2]
        return cls(name=name, fps=float(fps), joints=j, extras=extras, poses=poses, body=body, source="poses")
