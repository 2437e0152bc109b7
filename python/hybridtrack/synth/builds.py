"""Builds: how a rendered person differs from the default figure (issue 11).

A :class:`Build` changes two things, both independent of the tracker's body models:

* **the skeleton** (so the ground truth changes with it): the stature (a uniform scale of the
  whole clip about the floor below the middle of the pelvis path) and per-segment length factors
  (spine, neck, shoulder and hip width, arms, legs, hands, feet), applied to the clip's own
  joints by :func:`apply_build` - the true joints stay the mocap skeleton's, resized;
* **the surface** the renderer draws around those joints (:func:`hybridtrack.synth.figure.body_primitives`):
  girth factors of limbs, torso, head and neck, a belly, muscle bulges on the limbs (each limb
  becomes two round cones through a thicker middle, so that no straight tapered part fits it
  exactly), loose trousers that widen towards the ankles, a skirt, and the shoes' size.

:data:`BUILDS` holds the named builds ``synth --shape NAME`` accepts; ``--shape FILE`` reads a
JSON file of the same fields (:meth:`Build.load`), every field optional, defaults those of
``default``::

    {"name": "my build", "stature_mm": 1820,
     "spine": 1.0, "neck": 1.0, "shoulders": 1.1, "hips": 1.0, "arms": 1.0, "legs": 1.0,
     "hands": 1.0, "feet": 1.0,
     "arm_girth": 1.1, "leg_girth": 1.1, "torso_width": 1.05, "torso_depth": 1.1, "belly": 20,
     "head": 1.0, "neck_girth": 1.0, "bulge": 0.1, "trousers_flare": 0, "skirt": false, "shoes": 1.0}

``stature_mm`` (or null: keep the clip's) is the standing height the skeleton is scaled to, as
estimated by :func:`stature`; the length factors are relative (1 = the mocap skeleton's); girth
factors multiply the default figure's radii; ``belly`` (mm) pushes the waist forward;
``bulge`` (0-0.5) is the limbs' extra radius at mid-length as a fraction of the thicker end's;
``trousers_flare`` (mm) widens the trouser legs towards the ankles; ``shoes`` multiplies the
feet's size and reach.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path

import numpy as np

from ..body import JOINT_INDEX, N_JOINTS
from ..errors import InputDataError

_J = JOINT_INDEX
#: What :func:`stature` adds to the skeleton's chain: ankle above the sole, crown above the head joint (mm).
_SOLE_AND_CROWN = 100.0

#: What a length factor moves: (joint or extra, parent, factor field). Order: parents first.
_CHAIN = (
    ("thorax", "pelvis", "spine"), ("head", "thorax", "neck"),
    ("r_shoulder", "thorax", "shoulders"), ("l_shoulder", "thorax", "shoulders"),
    ("r_elbow", "r_shoulder", "arms"), ("r_wrist", "r_elbow", "arms"), ("r_hand", "r_wrist", "hands"),
    ("l_elbow", "l_shoulder", "arms"), ("l_wrist", "l_elbow", "arms"), ("l_hand", "l_wrist", "hands"),
    ("r_hip", "pelvis", "hips"), ("l_hip", "pelvis", "hips"),
    ("r_knee", "r_hip", "legs"), ("r_ankle", "r_knee", "legs"), ("r_toe", "r_ankle", "feet"),
    ("l_knee", "l_hip", "legs"), ("l_ankle", "l_knee", "legs"), ("l_toe", "l_ankle", "feet"),
)
#: Shoulders and hips: only their width changes (the across-body component of the offset).
_ACROSS = {"shoulders": ("r_shoulder", "l_shoulder"), "hips": ("r_hip", "l_hip")}
_LENGTHS = ("spine", "neck", "shoulders", "hips", "arms", "legs", "hands", "feet")
_GIRTHS = ("arm_girth", "leg_girth", "torso_width", "torso_depth", "head", "neck_girth", "shoes")


@dataclass(frozen=True)
class Build:
    """A person's build for the renderer (fields in the module docstring)."""

    name: str = "default"
    stature_mm: float | None = None
    spine: float = 1.0
    neck: float = 1.0
    shoulders: float = 1.0
    hips: float = 1.0
    arms: float = 1.0
    legs: float = 1.0
    hands: float = 1.0
    feet: float = 1.0
    arm_girth: float = 1.0
    leg_girth: float = 1.0
    torso_width: float = 1.0
    torso_depth: float = 1.0
    belly: float = 0.0
    head: float = 1.0
    neck_girth: float = 1.0
    bulge: float = 0.0
    trousers_flare: float = 0.0
    skirt: bool = False
    shoes: float = 1.0

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise InputDataError(f"build: name must be a non-empty string, got {self.name!r}")

        def number(name: str, lo: float, hi: float) -> None:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) \
                    or not math.isfinite(v) or not lo <= v <= hi:
                raise InputDataError(f"build {self.name!r}: {name} must be a number in [{lo:g}, {hi:g}], got {v!r}")
            object.__setattr__(self, name, float(v))

        if self.stature_mm is not None:
            number("stature_mm", 900.0, 2300.0)
        for name in _LENGTHS:
            number(name, 0.6, 1.6)
        for name in _GIRTHS:
            number(name, 0.5, 2.0)
        number("belly", 0.0, 200.0)
        number("bulge", 0.0, 0.5)
        number("trousers_flare", 0.0, 80.0)
        if not isinstance(self.skirt, bool):
            raise InputDataError(f"build {self.name!r}: skirt must be true or false, got {self.skirt!r}")

    @property
    def changes_skeleton(self) -> bool:
        return self.stature_mm is not None or any(getattr(self, n) != 1.0 for n in _LENGTHS)

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d, *, source: str = "build") -> "Build":
        if not isinstance(d, dict):
            raise InputDataError(f"{source}: a build is a JSON object of fields, got {type(d).__name__}")
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise InputDataError(f"{source}: unknown build field(s) {', '.join(unknown)} "
                                 f"(known: {', '.join(sorted(known))})")
        try:
            return cls(**d)
        except TypeError as exc:
            raise InputDataError(f"{source}: {exc}") from None
        except InputDataError as exc:
            raise InputDataError(f"{source}: {exc}") from None

    def save(self, path) -> None:
        Path(path).write_text(json.dumps(self.to_dict(), indent=2))

    @classmethod
    def load(cls, path) -> "Build":
        path = Path(path)
        try:
            d = json.loads(path.read_text())
        except FileNotFoundError:
            raise InputDataError(f"{path}: no such build file") from None
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise InputDataError(f"{path}: not a readable JSON build file ({exc})") from None
        if isinstance(d, dict):
            d.setdefault("name", path.stem)
        return cls.from_dict(d, source=str(path))


#: Named builds that differ as people do (``synth --shape NAME``).
BUILDS: dict[str, Build] = {b.name: b for b in (
    Build(),
    Build("slim", arm_girth=0.8, leg_girth=0.8, torso_width=0.86, torso_depth=0.8, neck_girth=0.9, bulge=0.06),
    Build("heavy", arm_girth=1.3, leg_girth=1.3, torso_width=1.22, torso_depth=1.4, belly=60.0, neck_girth=1.25,
          head=1.05, bulge=0.1),
    Build("tall", stature_mm=1950.0, bulge=0.08),
    Build("short", stature_mm=1500.0, bulge=0.08),
    Build("child", stature_mm=1300.0, legs=0.9, arms=0.94, spine=0.96, shoulders=0.85, hips=0.85, head=1.25,
          arm_girth=0.85, leg_girth=0.85, torso_width=0.88, torso_depth=0.9, bulge=0.04),
    Build("broad_shoulders", shoulders=1.25, arm_girth=1.15, torso_width=1.15, torso_depth=1.05, bulge=0.12),
    Build("long_torso", spine=1.15, legs=0.94, bulge=0.08),
    Build("loose_trousers", leg_girth=1.2, trousers_flare=40.0, bulge=0.05),
    Build("skirt", skirt=True, bulge=0.08),
    Build("large_shoes", shoes=1.35, feet=1.3, bulge=0.08),
)}


def resolve_build(spec) -> Build:
    """A :class:`Build` from a name of :data:`BUILDS`, a JSON file's path, or a Build."""
    if isinstance(spec, Build):
        return spec
    if spec is None:
        return BUILDS["default"]
    text = str(spec)
    if text in BUILDS:
        return BUILDS[text]
    path = Path(text)
    if path.suffix.lower() == ".json" or path.exists():
        return Build.load(path)
    raise InputDataError(f"unknown build {text!r}: use one of {', '.join(BUILDS)} or a JSON build file")


def stature(joints: np.ndarray) -> float:
    """The standing height (mm) of the skeleton ``joints (T, 15, 3)``, from its segment lengths
    (medians over frames, so the pose does not matter): legs, the hips below the pelvis, spine,
    thorax to head joint, plus 100 mm for the ankle above the sole and the crown above the head
    joint."""
    j = np.asarray(joints, dtype=np.float64)

    def seg(a: str, b: str) -> float:
        return float(np.median(np.linalg.norm(j[:, _J[a]] - j[:, _J[b]], axis=-1)))

    legs = 0.5 * sum(seg(f"{s}_hip", f"{s}_knee") + seg(f"{s}_knee", f"{s}_ankle") for s in "rl")
    # The hips' drop below the pelvis, along the spine.
    up = j[:, _J["thorax"]] - j[:, _J["pelvis"]]
    up /= np.maximum(np.linalg.norm(up, axis=-1, keepdims=True), 1e-9)
    hip_mid = 0.5 * (j[:, _J["r_hip"]] + j[:, _J["l_hip"]])
    drop = float(np.median(np.einsum("ti,ti->t", j[:, _J["pelvis"]] - hip_mid, up)))
    return legs + max(drop, 0.0) + seg("pelvis", "thorax") + seg("thorax", "head") + _SOLE_AND_CROWN


def apply_build(joints, extras: dict | None, build: Build) -> tuple[np.ndarray, dict, float]:
    """The skeleton of ``build``: ``joints (T, 15, 3)`` and ``extras`` (name -> (T, 3)) resized
    segment by segment from the pelvis outwards (each segment keeps its direction in every
    frame), lifted so that the feet's lowest point over the clip stays where it was, then scaled
    to ``build.stature_mm`` about the floor below the middle of the pelvis path. Returns
    ``(joints, extras, scale)``; ``scale`` is the stature factor (1 without one). A build that
    changes no length returns the inputs unchanged."""
    j = np.asarray(joints, dtype=np.float64)
    if j.ndim != 3 or j.shape[1:] != (N_JOINTS, 3) or j.shape[0] == 0:
        raise InputDataError(f"apply_build: joints must be (T, {N_JOINTS}, 3) with T >= 1, got {j.shape}")
    extras = {k: np.asarray(v, dtype=np.float64) for k, v in (extras or {}).items()}
    if not build.changes_skeleton:
        return j, extras, 1.0
    old = {name: j[:, i] for name, i in _J.items()}
    old.update(extras)
    new = {"pelvis": old["pelvis"].copy()}
    across = {}
    for key, (r, l) in _ACROSS.items():
        a = old[r] - old[l]
        across[key] = a / np.maximum(np.linalg.norm(a, axis=-1, keepdims=True), 1e-9)
    for name, parent, factor in _CHAIN:
        if name not in old:
            continue
        f = getattr(build, factor)
        v = old[name] - old[parent]
        if factor in across:
            a = across[factor]
            v = v + (f - 1.0) * np.einsum("ti,ti->t", v, a)[:, None] * a
        else:
            v = f * v
        new[name] = new[parent] + v

    def lowest(d: dict) -> float:
        feet = [d[k][:, 2] for k in ("r_ankle", "l_ankle", "r_toe", "l_toe") if k in d]
        return float(np.min(np.concatenate(feet)))

    lift = lowest(old) - lowest(new)
    for v in new.values():
        v[:, 2] += lift
    out = np.stack([new[name] for name in _J], axis=1)
    scale = 1.0
    if build.stature_mm is not None:
        # The skeleton scales; the 100 mm of sole and crown in stature() are part of it too.
        scale = (build.stature_mm - _SOLE_AND_CROWN) / (stature(out) - _SOLE_AND_CROWN)
        pelvis = out[:, _J["pelvis"], :2]
        centre = np.zeros(3)
        centre[:2] = 0.5 * (pelvis.min(axis=0) + pelvis.max(axis=0))
        out = centre + scale * (out - centre)
        new = {k: centre + scale * (v - centre) for k, v in new.items()}
    out_extras = {k: new[k] for k in extras if k in new}
    out_extras.update({k: v for k, v in extras.items() if k not in new})
    return out, out_extras, scale


def build_clip(clip, build: Build, *, retarget_poses: bool = True):
    """``clip`` (a :class:`hybridtrack.mocap.MocapClip`) with the skeleton of ``build``
    (:func:`apply_build`); its poses and body are retargeted to the new skeleton when it had
    them (``retarget_poses``), else dropped. The clip itself when the build changes no length."""
    if not build.changes_skeleton:
        return clip
    joints, extras, _ = apply_build(clip.joints, clip.extras, build)
    poses, body, err = None, None, None
    if retarget_poses and clip.poses is not None:
        from ..mocap.retarget import retarget

        poses, body, err = retarget(joints, extras)
    return replace(clip, joints=joints, extras=extras, poses=poses, body=body, retarget_error=err,
                   name=f"{clip.name}:{build.name}")


__all__ = ["Build", "BUILDS", "resolve_build", "stature", "apply_build", "build_clip"]
