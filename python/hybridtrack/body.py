"""The 10-part cylinder body model (paper Section II): names, dimensions, joint limits and
forward kinematics.

Conventions (the same in Rust, ``rust/src/body``):

* World frame: right-handed, millimetres, **z up**. In the rest pose (the 25-vector of zeros)
  the person stands upright with the pelvis at the origin, facing **+y**, the subject's right
  towards **+x**, arms hanging, legs straight.
* Each part has a local frame whose origin is the joint it rotates about (the cylinder's base).
  Torso and head extend along local +z, the limbs along local -z. The torso is an elliptic
  cylinder (semi-axes ``torso_radius_x`` across, ``torso_radius_y`` front to back), the other
  parts circular cylinders with flat caps.
* Rotations: a joint's angles ``(theta_x, theta_y, theta_z)``, in **radians**, give
  ``R = Rz(theta_z) @ Ry(theta_y) @ Rx(theta_x)`` relative to the parent frame (extrinsic x, y, z;
  ``scipy.spatial.transform.Rotation.from_euler("xyz", ...)``). Elbows and knees have one angle,
  ``Rx``. The torso's translation is the pelvis (torso base centre) in world coordinates.
* Signs at the rest pose: ``*_rx`` > 0 swings a limb forward (shoulder or hip flexion); an elbow
  bends with ``r_elbow_rx`` > 0 and a knee with ``*_knee_rx`` < 0; ``r_shoulder_ry`` < 0 raises
  the right arm sideways, ``l_shoulder_ry`` > 0 the left.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import NamedTuple

import numpy as np

from . import _core
from ._validate import as_float_array
from .errors import ModelFileError

DOF_NAMES: tuple[str, ...] = tuple(_core.DOF_NAMES)
"""The 25 entries of the pose vector ``x``, in order."""
JOINT_NAMES: tuple[str, ...] = tuple(_core.JOINT_NAMES)
"""The 15 named joints returned by forward kinematics, in order."""
PART_NAMES: tuple[str, ...] = tuple(_core.PART_NAMES)
"""The 10 body parts, indexed 0..9."""
PART_PARENT: tuple[int, ...] = tuple(int(p) for p in _core.PART_PARENT)
"""The parent of each part in the kinematic tree, -1 for the root (the torso)."""
N_DOF = len(DOF_NAMES)
N_JOINTS = len(JOINT_NAMES)
N_PARTS = len(PART_NAMES)
DOF_INDEX = {name: i for i, name in enumerate(DOF_NAMES)}
JOINT_INDEX = {name: i for i, name in enumerate(JOINT_NAMES)}

#: Which pose entries belong to each part: (first index, count).
PART_DOF_SLICE: tuple[tuple[int, int], ...] = tuple((int(a), int(b)) for a, b in _core.PART_DOF_SLICE)

#: Pose entries of the global position and heading; the articulation is everything else.
GLOBAL_DOFS = (0, 1, 2, 5)

_ATTACH = ("r_shoulder", "l_shoulder", "r_hip", "l_hip", "neck")
#: The Rust core's flat body array: field name -> slice (rust/src/body/dims.rs, BODY_LAYOUT).
_LAYOUT: dict[str, slice] = {name: slice(start, start + count) for name, start, count in _core.BODY_LAYOUT}


#: The surface models a body can have (the flat array's ``model`` entry is the index): the
#: paper's cylinders, or the rounded model (``rust/src/body/rounded.rs``: round cones, a tapered
#: slab for the torso, feet).
BODY_MODELS: tuple[str, ...] = ("cylinders", "rounded")


def _fields(a: np.ndarray) -> dict:
    """The flat array's fields by name: a float for a one-entry field, else a tuple."""
    out = {name: tuple(float(v) for v in a[sl]) for name, sl in _LAYOUT.items()}
    out = {name: v[0] if len(v) == 1 else v for name, v in out.items()}
    m = out.get("model", 0.0)
    if m not in (0.0, 1.0):
        raise ModelFileError(f"body dimensions: the model entry must be 0 (cylinders) or 1 (rounded), got {m}")
    out["model"] = BODY_MODELS[int(m)]
    return out


#: The default body, defined once in Rust (``BodyDims::default``).
_DEFAULT = _fields(_core.default_body())


def _vec3(v, name: str) -> tuple[float, float, float]:
    a = np.asarray(v, dtype=np.float64).reshape(-1)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ModelFileError(f"body dimensions: {name} must be three finite numbers, got {v!r}")
    return (float(a[0]), float(a[1]), float(a[2]))


@dataclass(frozen=True)
class BodyDimensions:
    """Sizes of the body model, in millimetres, with adult defaults (about 1.75 m tall).

    ``lengths`` and ``radii`` follow :data:`PART_NAMES`; ``radii[0]`` is the torso's semi-axis
    across the body (x) and ``torso_radius_y`` its semi-axis front to back. The attachment points
    are in the torso frame (origin at the pelvis, z up the spine, x to the subject's right).
    """

    lengths: tuple[float, ...] = _DEFAULT["lengths"]
    radii: tuple[float, ...] = _DEFAULT["radii"]
    torso_radius_y: float = _DEFAULT["torso_radius_y"]
    r_shoulder: tuple[float, float, float] = _DEFAULT["r_shoulder"]
    l_shoulder: tuple[float, float, float] = _DEFAULT["l_shoulder"]
    r_hip: tuple[float, float, float] = _DEFAULT["r_hip"]
    l_hip: tuple[float, float, float] = _DEFAULT["l_hip"]
    neck: tuple[float, float, float] = _DEFAULT["neck"]
    #: The lower arms' surfaces run on this far past the wrists (the hand, in line with the
    #: forearm) and the lower legs' past the ankles (the heel, to the sole); the joints stay at
    #: the bones' ends. Departure from the paper's model: without them the points of hands and
    #: feet drag the limbs' end caps onto themselves (the body sank 30 mm onto its feet).
    hand_length: float = _DEFAULT["hand_length"]
    foot_height: float = _DEFAULT["foot_height"]
    #: The parts' surfaces, one of :data:`BODY_MODELS`: ``"cylinders"`` (the paper's) or
    #: ``"rounded"`` (tapered round-ended limbs, a rounded tapering torso, feet reaching forward,
    #: a rounded head; the same dimensions, joints and DoF).
    model: str = "cylinders"

    def __post_init__(self) -> None:
        if self.model not in BODY_MODELS:
            raise ModelFileError(f"body dimensions: model must be one of {', '.join(BODY_MODELS)}, got {self.model!r}")
        for name in ("lengths", "radii"):
            vals = tuple(float(v) for v in getattr(self, name))
            if len(vals) != N_PARTS or not all(math.isfinite(v) and v > 0 for v in vals):
                raise ModelFileError(f"body dimensions: {name} must be {N_PARTS} positive finite numbers, got {vals}")
            object.__setattr__(self, name, vals)
        if not (math.isfinite(self.torso_radius_y) and self.torso_radius_y > 0):
            raise ModelFileError(f"body dimensions: torso_radius_y must be positive, got {self.torso_radius_y}")
        object.__setattr__(self, "torso_radius_y", float(self.torso_radius_y))
        for name in ("hand_length", "foot_height"):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and v >= 0):
                raise ModelFileError(f"body dimensions: {name} must be a finite length >= 0, got {v}")
            object.__setattr__(self, name, v)
        for name in _ATTACH:
            object.__setattr__(self, name, _vec3(getattr(self, name), name))

    def length(self, part: str) -> float:
        return self.lengths[PART_NAMES.index(part)]

    def radius(self, part: str) -> float:
        return self.radii[PART_NAMES.index(part)]

    def surface_length(self, index: int) -> float:
        """Length of part ``index``'s cylinder surface: the bone, plus the hand or heel."""
        extra = {2: self.hand_length, 4: self.hand_length, 6: self.foot_height, 8: self.foot_height}
        return self.lengths[index] + extra.get(index, 0.0)

    def to_array(self) -> np.ndarray:
        """The flat ``(39,)`` layout the Rust core takes (``_core.BODY_LAYOUT``)."""
        out = np.empty(_core.N_BODY_PARAMS, dtype=np.float64)
        for name, sl in _LAYOUT.items():
            out[sl] = BODY_MODELS.index(self.model) if name == "model" else getattr(self, name)
        return out

    @classmethod
    def from_array(cls, a) -> "BodyDimensions":
        a = np.asarray(a)
        if a.dtype.kind not in "iuf":
            raise ModelFileError(f"body dimensions: expected {_core.N_BODY_PARAMS} real numbers, got dtype {a.dtype}")
        a = a.astype(np.float64).reshape(-1)
        if a.shape != (_core.N_BODY_PARAMS,):
            raise ModelFileError(f"body dimensions: expected {_core.N_BODY_PARAMS} numbers, got {a.shape[0]}")
        return cls(**_fields(a))

    def to_dict(self) -> dict:
        d = {
            "lengths": dict(zip(PART_NAMES, self.lengths)),
            "radii": dict(zip(PART_NAMES, self.radii)),
            "torso_radius_y": self.torso_radius_y,
        }
        d.update({name: list(getattr(self, name)) for name in _ATTACH})
        d.update(hand_length=self.hand_length, foot_height=self.foot_height)
        if self.model != "cylinders":  # a cylinder body's file is as it always was
            d["model"] = self.model
        return d

    @classmethod
    def from_dict(cls, d: dict, *, source: str = "body dimensions") -> "BodyDimensions":
        try:
            kwargs = {
                "lengths": tuple(float(d["lengths"][p]) for p in PART_NAMES),
                "radii": tuple(float(d["radii"][p]) for p in PART_NAMES),
                "torso_radius_y": float(d["torso_radius_y"]),
            }
            kwargs.update({name: tuple(d[name]) for name in _ATTACH})
            for name in ("hand_length", "foot_height"):
                if name in d:
                    kwargs[name] = float(d[name])
            if "model" in d:
                kwargs["model"] = str(d["model"])
        except (KeyError, TypeError, ValueError, OverflowError) as exc:
            raise ModelFileError(f"{source}: missing or malformed entry {exc}") from None
        try:
            return cls(**kwargs)
        except (ModelFileError, TypeError, ValueError, OverflowError) as exc:  # name the file
            raise ModelFileError(f"{source}: {exc}" if source not in str(exc) else str(exc)) from None

    def save(self, path) -> None:
        Path(path).write_text(json.dumps(self.to_dict(), indent=2))

    @classmethod
    def load(cls, path) -> "BodyDimensions":
        path = Path(path)
        try:
            d = json.loads(path.read_text())
        except FileNotFoundError:
            raise ModelFileError(f"{path}: body file not found") from None
        except (OSError, json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise ModelFileError(f"{path}: not a readable JSON body file ({exc})") from None
        return cls.from_dict(d, source=str(path))

    def with_model(self, model: str) -> "BodyDimensions":
        """The same dimensions with the surface model ``model`` (one of :data:`BODY_MODELS`)."""
        return replace(self, model=model)

    def scaled(self, factor: float) -> "BodyDimensions":
        """Every length and offset times ``factor``."""
        return replace(
            self,
            lengths=tuple(v * factor for v in self.lengths),
            radii=tuple(v * factor for v in self.radii),
            torso_radius_y=self.torso_radius_y * factor,
            hand_length=self.hand_length * factor,
            foot_height=self.foot_height * factor,
            **{name: tuple(v * factor for v in getattr(self, name)) for name in _ATTACH},
        )


_DEG = math.pi / 180.0
_INF = math.inf

#: Default joint limits (lower, upper) in radians, from ranges of motion in the biomechanics
#: literature (AAOS ranges, rounded outwards a little so that real mocap stays inside them).
#: The paper's example is an elbow bending through 135 degrees; measured active flexion is closer
#: to 145-150, which we allow so that tight boxing guards are not clamped.
_DEFAULT_LIMITS = {
    "torso_tx": (-_INF, _INF), "torso_ty": (-_INF, _INF), "torso_tz": (-_INF, _INF),
    "torso_rx": (-90 * _DEG, 90 * _DEG), "torso_ry": (-90 * _DEG, 90 * _DEG), "torso_rz": (-_INF, _INF),
    # Shoulder: flexion forward up to 180, extension back 60; abduction 180; rotation about the
    # vertical +-100. Adduction alone is about 40, but in this Euler order an arm raised forward
    # and swung across the chest (a karate block, CMU 135) reads as ry near 95: allow 100.
    "r_shoulder_rx": (-60 * _DEG, 180 * _DEG), "r_shoulder_ry": (-180 * _DEG, 100 * _DEG), "r_shoulder_rz": (-100 * _DEG, 100 * _DEG),
    "r_elbow_rx": (0.0, 150 * _DEG),
    "l_shoulder_rx": (-60 * _DEG, 180 * _DEG), "l_shoulder_ry": (-100 * _DEG, 180 * _DEG), "l_shoulder_rz": (-100 * _DEG, 100 * _DEG),
    "l_elbow_rx": (0.0, 150 * _DEG),
    # Hip: flexion 125, extension 30 (40 allowed: CMU 07's walk reaches it); abduction 45,
    # adduction 30; rotation +-50.
    "r_hip_rx": (-40 * _DEG, 125 * _DEG), "r_hip_ry": (-45 * _DEG, 30 * _DEG), "r_hip_rz": (-50 * _DEG, 50 * _DEG),
    "r_knee_rx": (-150 * _DEG, 0.0),
    "l_hip_rx": (-40 * _DEG, 125 * _DEG), "l_hip_ry": (-30 * _DEG, 45 * _DEG), "l_hip_rz": (-50 * _DEG, 50 * _DEG),
    "l_knee_rx": (-150 * _DEG, 0.0),
    # Neck: flexion/extension 50/60, lateral bend 45, rotation 80.
    "neck_rx": (-60 * _DEG, 50 * _DEG), "neck_ry": (-45 * _DEG, 45 * _DEG), "neck_rz": (-80 * _DEG, 80 * _DEG),
}


@dataclass(frozen=True)
class JointLimits:
    """Lower and upper bounds of each pose entry (Eq. 41); infinite where a DoF is free."""

    lower: tuple[float, ...] = field(default_factory=lambda: tuple(_DEFAULT_LIMITS[n][0] for n in DOF_NAMES))
    upper: tuple[float, ...] = field(default_factory=lambda: tuple(_DEFAULT_LIMITS[n][1] for n in DOF_NAMES))

    def __post_init__(self) -> None:
        lo = tuple(float(v) for v in self.lower)
        hi = tuple(float(v) for v in self.upper)
        if len(lo) != N_DOF or len(hi) != N_DOF:
            raise ModelFileError(f"joint limits: need {N_DOF} lower and upper bounds, got {len(lo)} and {len(hi)}")
        for name, a, b in zip(DOF_NAMES, lo, hi):
            if math.isnan(a) or math.isnan(b) or a > b:
                raise ModelFileError(f"joint limits: {name} has lower {a} > upper {b} (or a NaN)")
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", hi)

    @property
    def lower_array(self) -> np.ndarray:
        return np.asarray(self.lower)

    @property
    def upper_array(self) -> np.ndarray:
        return np.asarray(self.upper)

    def clamp(self, poses) -> np.ndarray:
        """Eq. 41: clamp ``poses: (25,)`` or ``(N, 25)`` into the limits."""
        p = np.asarray(poses)
        single = p.ndim == 1
        p2 = as_float_array(p.reshape(1, -1) if single else p, "poses", (-1, N_DOF))
        out = _core.clamp_poses(p2, self.lower_array, self.upper_array)
        return out[0] if single else out

    def contains(self, poses, tol: float = 0.0) -> np.ndarray:
        p = np.atleast_2d(np.asarray(poses, dtype=np.float64))
        return np.all((p >= self.lower_array - tol) & (p <= self.upper_array + tol), axis=-1)

    def to_dict(self) -> dict:
        return {n: [a, b] for n, a, b in zip(DOF_NAMES, self.lower, self.upper)}

    @classmethod
    def from_dict(cls, d: dict) -> "JointLimits":
        try:
            return cls(lower=tuple(float(d[n][0]) for n in DOF_NAMES), upper=tuple(float(d[n][1]) for n in DOF_NAMES))
        except (KeyError, TypeError, ValueError, IndexError) as exc:
            raise ModelFileError(f"joint limits: missing or malformed entry {exc}") from None


class Kinematics(NamedTuple):
    """Forward kinematics of ``N`` poses: ``transforms (N, 10, 4, 4)`` local-to-world per part,
    ``joints (N, 15, 3)`` in world mm (order :data:`JOINT_NAMES`)."""

    transforms: np.ndarray
    joints: np.ndarray


def forward_kinematics(poses, body: BodyDimensions | None = None) -> Kinematics:
    """Forward kinematics of ``poses: (25,)`` or ``(N, 25)``; a single pose gives arrays
    without the leading ``N`` axis."""
    body = body or BodyDimensions()
    p = np.asarray(poses)
    single = p.ndim == 1
    p2 = as_float_array(p.reshape(1, -1) if single else p, "poses", (-1, N_DOF), allow_empty=True)
    tf, joints = _core.forward_kinematics_batch(p2, body.to_array())
    return Kinematics(tf[0], joints[0]) if single else Kinematics(tf, joints)


def joint_positions(poses, body: BodyDimensions | None = None) -> np.ndarray:
    """The 15 named joints of ``poses``: ``(15, 3)`` or ``(N, 15, 3)``."""
    return forward_kinematics(poses, body).joints


def rest_pose(height: float = 0.0) -> np.ndarray:
    """The rest pose with the pelvis raised to ``height`` mm."""
    x = np.zeros(N_DOF)
    x[2] = height
    return x


def standing_height(body: BodyDimensions) -> float:
    """Height of the pelvis above the feet's soles in the rest pose (legs straight)."""
    return -body.r_hip[2] + body.length("r_upper_leg") + body.length("r_lower_leg")


__all__ = [
    "DOF_NAMES", "JOINT_NAMES", "PART_NAMES", "PART_PARENT", "N_DOF", "N_JOINTS", "N_PARTS",
    "DOF_INDEX", "JOINT_INDEX", "PART_DOF_SLICE", "GLOBAL_DOFS",
    "BODY_MODELS", "BodyDimensions", "JointLimits", "Kinematics", "forward_kinematics", "joint_positions",
    "rest_pose", "standing_height",
]
