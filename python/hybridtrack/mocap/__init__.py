"""Motion capture in and out: BVH and ASF/AMC readers, retargeting to the body model, a BVH
writer and procedural motion.

* :func:`load_motion` ``(path, skeleton=None, fps=None) -> MocapClip``: read and retarget a
  ``.bvh`` or ``.amc`` (+ ``.asf``); ground-truth joints from the mocap skeleton, poses and body
  from :func:`retarget`.
* :func:`read_bvh`, :func:`read_asf`, :func:`read_amc`: the files as read (their own units and
  axes); :func:`write_bvh` ``(path, poses, body, fps)``: the model's motion as BVH (Y up, metres).
* :func:`retarget` ``(joints, extras) -> (poses, body, RetargetError)``.
* :func:`procedural.generate` ``(kind, n_frames, fps=60.0, seed=0, body=None) -> MocapClip``.

Every malformed file raises :class:`hybridtrack.errors.MocapFormatError` naming the file and line.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import MocapFormatError
from .asf_amc import AmcMotion, AsfSkeleton, amc_joints_world, read_amc, read_asf
from .bvh import BvhMotion, bvh_joints_world, read_bvh, write_bvh
from .clip import EXTRA_NAMES, MocapClip
from .retarget import RetargetError, estimate_body, retarget
from . import procedural  # noqa: E402  (hybridtrack.mocap.procedural.generate)

#: Frame rate of AMC files, which do not store it (CMU and HDM05 both record at 120 Hz).
AMC_DEFAULT_FPS = 120.0


def find_skeleton(amc_path) -> Path:
    """The ASF for an AMC in the same folder: the one whose name is the AMC's subject prefix
    (``07_05.amc`` -> ``07.asf``, ``HDM_bd_jog..._120.amc`` -> ``HDM_bd.asf``), or the only ASF
    there if the folder has exactly one."""
    amc_path = Path(amc_path)
    candidates = sorted(amc_path.parent.glob("*.asf")) + sorted(amc_path.parent.glob("*.ASF"))
    stem = amc_path.stem
    matches = [a for a in candidates if stem == a.stem or stem.startswith(a.stem + "_")]
    if len(matches) > 1:  # the longest prefix wins (HDM_bd before HDM)
        matches.sort(key=lambda a: -len(a.stem))
        if len(matches[0].stem) == len(matches[1].stem):
            raise MocapFormatError(f"{amc_path}: several skeletons match ({', '.join(a.name for a in matches)}); pass skeleton=")
    if matches:
        return matches[0]
    if len(candidates) == 1:
        return candidates[0]
    raise MocapFormatError(
        f"{amc_path}: no ASF skeleton found whose name is the prefix of this AMC "
        f"({len(candidates)} .asf files in {amc_path.parent}); pass skeleton=PATH.asf")


def load_motion(path, skeleton=None, fps: float | None = None, *, retarget_iterations: int = 8) -> MocapClip:
    """Read a ``.bvh`` or ``.amc`` (with its ``.asf``: ``skeleton``, else :func:`find_skeleton`)
    and retarget it: a :class:`MocapClip` with ground-truth ``joints (T, 15, 3)`` and extras from
    the mocap skeleton (world mm, z up), ``poses (T, 25)`` and ``body`` from retargeting, and
    ``fps`` (``fps`` if given, else the BVH's Frame Time, else 120 for AMC). The retargeting
    figures are in ``clip.retarget_error``."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".bvh":
        if skeleton is not None:
            raise MocapFormatError(f"{path}: a BVH carries its own skeleton; do not pass skeleton=")
        motion = read_bvh(path)
        joints, extras, _ = bvh_joints_world(motion)
        rate = motion.fps
    elif suffix == ".amc":
        asf = skeleton if isinstance(skeleton, AsfSkeleton) else read_asf(skeleton if skeleton is not None else find_skeleton(path))
        motion = read_amc(path, asf)
        joints, extras = amc_joints_world(motion)
        rate = AMC_DEFAULT_FPS
    else:
        raise MocapFormatError(f"{path}: unknown motion format {path.suffix!r} (expected .bvh or .amc)")
    if fps is not None:
        if not fps > 0:
            raise MocapFormatError(f"{path}: fps must be positive, got {fps}")
        rate = float(fps)
    poses, body, err = retarget(joints, extras, iterations=retarget_iterations)
    return MocapClip(name=path.stem, fps=float(rate), joints=joints, extras=extras, poses=poses, body=body,
                     source=str(path), retarget_error=err)


__all__ = [
    "EXTRA_NAMES", "MocapClip", "load_motion", "find_skeleton", "read_bvh", "write_bvh", "read_asf", "read_amc",
    "BvhMotion", "AsfSkeleton", "AmcMotion", "retarget", "estimate_body", "RetargetError", "AMC_DEFAULT_FPS",
    "procedural",
]
