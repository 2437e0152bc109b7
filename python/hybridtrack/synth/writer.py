"""Clips into sequence folders: centring, checking, and writing images, masks, ground truth and
``synth.json``."""

from __future__ import annotations

import json
import time
from dataclasses import asdict, replace
from pathlib import Path
from typing import Callable

import cv2
import numpy as np

from ..body import JOINT_INDEX, JOINT_NAMES, N_JOINTS
from ..errors import InputDataError
from ..mocap.clip import EXTRA_NAMES, MocapClip
from .config import SynthConfig
from .builds import build_clip, resolve_build, stature
from .figure import body_scale
from .renderer import Renderer


def resample_clip(clip: MocapClip, fps: float) -> MocapClip:
    """``clip`` at ``fps`` frames per second: :meth:`MocapClip.resample` (kept under this name)."""
    return clip.resample(fps)


def center_clip(clip: MocapClip) -> tuple[MocapClip, np.ndarray]:
    """``clip`` moved horizontally so that its pelvis path's bounding box is centred on the
    vertical axis (the middle of the default rig's capture volume). Returns the moved clip and
    the offset ``(3,)`` mm that was added to every position (its z is 0)."""
    j = _check_clip(clip)
    pelvis = j[:, JOINT_INDEX["pelvis"], :2]
    offset = np.zeros(3)
    offset[:2] = -0.5 * (pelvis.min(axis=0) + pelvis.max(axis=0))
    poses = None
    if clip.poses is not None:
        poses = np.array(clip.poses, dtype=np.float64)
        poses[:, :2] += offset[:2]  # torso_tx, torso_ty: the pelvis in the world
    extras = {k: np.asarray(v, dtype=np.float64) + offset for k, v in clip.extras.items()}
    moved = replace(clip, joints=j + offset, extras=extras, poses=poses)
    return moved, offset


def _check_clip(clip: MocapClip) -> np.ndarray:
    j = np.asarray(clip.joints, dtype=np.float64)
    if j.ndim != 3 or j.shape[1:] != (N_JOINTS, 3):
        raise InputDataError(f"clip {clip.name!r}: joints must be (T, {N_JOINTS}, 3), got {j.shape}")
    if j.shape[0] == 0:
        raise InputDataError(f"clip {clip.name!r} has no frames")
    if not np.all(np.isfinite(j)):
        bad = int(np.argwhere(~np.isfinite(j))[0][0])
        raise InputDataError(f"clip {clip.name!r}: frame {bad} has non-finite joint positions")
    for k, v in clip.extras.items():
        if k not in EXTRA_NAMES:
            continue
        if np.shape(v) != (j.shape[0], 3) or not np.all(np.isfinite(v)):
            raise InputDataError(f"clip {clip.name!r}: extra landmark {k!r} must be ({j.shape[0]}, 3) finite values")
    return j


def _write_jpeg(path: Path, bgr: np.ndarray, quality: int) -> None:
    ok, buf = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise InputDataError(f"{path}: JPEG encoding failed")
    path.write_bytes(buf.tobytes())


def render_sequence(clip: MocapClip, out_dir, rig=None, config: SynthConfig | None = None, *,
                    overwrite: bool = False, progress: Callable[[int, int], None] | None = None,
                    info: dict | None = None, build=None) -> Path:
    """Render ``clip`` into the sequence folder ``out_dir`` (layout in the module docstring).

    ``rig``: a :class:`hybridtrack.cameras.Rig`; by default ``Rig.default(config.n_cameras,
    config.size)``. Every frame of the clip is rendered (slice and resample it first:
    :meth:`MocapClip.slice`, :meth:`MocapClip.resample`). An existing non-empty ``out_dir`` is
    refused unless ``overwrite``. ``progress(done, total)`` is called after each frame; ``info``
    (JSON-serialisable) is stored in ``synth.json`` under ``"motion"`` (how the clip was made).
    ``build``: the person's build (a :class:`hybridtrack.synth.builds.Build`, a name of
    :data:`hybridtrack.synth.builds.BUILDS` or a JSON build file; the default figure when None):
    its skeleton is applied to the clip first (:func:`hybridtrack.synth.builds.build_clip`; the
    ground truth is that resized skeleton's joints, its poses retargeted), then its surface drawn.
    Returns ``out_dir`` as a :class:`Path`.
    """
    config = config or SynthConfig()
    _check_clip(clip)
    build = resolve_build(build)
    clip = build_clip(clip, build)
    joints = _check_clip(clip)
    if rig is None:
        from ..cameras import Rig

        rig = Rig.default(n_cameras=config.n_cameras, size=config.size)
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputDataError(f"{out}: exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not overwrite:
        raise InputDataError(f"{out}: the folder is not empty; choose another, or pass --overwrite (overwrite=True)")
    start = time.perf_counter()
    scale = body_scale(joints)
    renderer = Renderer(rig, config, scale=scale, build=build)
    out.mkdir(parents=True, exist_ok=True)
    rig.save(out)
    for sub in ("images", "background") + (("masks",) if config.write_masks else ()):
        for name in renderer.names:
            (out / sub / name).mkdir(parents=True, exist_ok=True)
    for b in range(config.n_background):
        for name, im in renderer.background_frame(b).items():
            _write_jpeg(out / "background" / name / f"{b:06d}.jpg", im, config.jpeg_quality)
    extras = {k: np.asarray(v, dtype=np.float64) for k, v in clip.extras.items() if k in EXTRA_NAMES}
    T = joints.shape[0]
    for t in range(T):
        frame = renderer.render_frame(joints[t], {k: v[t] for k, v in extras.items()}, t)
        for name in renderer.names:
            _write_jpeg(out / "images" / name / f"{t:06d}.jpg", frame.images[name], config.jpeg_quality)
            if config.write_masks:
                cv2.imwrite(str(out / "masks" / name / f"{t:06d}.png"), frame.masks[name].astype(np.uint8) * 255)
        if progress is not None:
            progress(t + 1, T)
    gt = {"joints": joints, "joint_names": np.array(JOINT_NAMES), "fps": np.float64(clip.fps),
          "frames": np.arange(T, dtype=np.int64)}
    if clip.poses is not None and np.shape(clip.poses) == (T, 25):
        # The motion retargeted to the cylinder model, for joint-angle errors (not the truth of
        # the joints: those come from the source skeleton itself).
        gt["poses"] = np.asarray(clip.poses, dtype=np.float64)
    np.savez(out / "ground_truth.npz", **gt)
    meta = {
        "config": asdict(config),
        "noise_profile": asdict(config.profile),
        "clip": {"name": clip.name, "source": clip.source, "fps": float(clip.fps), "n_frames": T,
                 "extras": sorted(extras)},
        "motion": info or {},
        "seed": config.seed,
        "body_scale": scale,
        "build": build.to_dict(),
        "stature_mm": round(stature(joints), 1),
        "cameras": renderer.names,
        "image_size": {v.name: [v.w, v.h] for v in renderer.views},
        "render_seconds": round(time.perf_counter() - start, 3),
    }
    (out / "synth.json").write_text(json.dumps(meta, indent=2))
    return out
