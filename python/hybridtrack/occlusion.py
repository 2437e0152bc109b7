"""Static occluders: where a camera cannot see the person, and a visual hull that knows it.

A static object in front of the person (a pole, a table) belongs to the background: background
subtraction cuts it out of the person's silhouette, and the plain cone intersection then carves
away every part of the body that any view saw only behind it (the legs behind a bollard). The
occlusion-aware visual hull (Guan, Franco and Pollefeys, "3D occlusion inference from
silhouette cues", CVPR 2007) treats each camera's occluder region as "cannot tell": it is OR-ed
into that camera's silhouette before the cones are intersected, so the camera does not carve
there, and the contour pixels of the union that lie on the occluder's outline (the edge of the
object, not of the person) are not used as contour generators.

Occluder masks come from the user (``SEQ/occluders/<camera>.png``, non-zero = the camera cannot
see the person there; :func:`load_occluders`) or from the take (:func:`estimate_occluders`: the
pixels where the other views' hull keeps projecting but the camera's own silhouette is empty).
The likelihood needs nothing more: D (Eq. 30) is a sum over hull points only, so model parts
without points behind an occluder are not penalised.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from .errors import InputDataError, SequenceError


@dataclass(frozen=True)
class OcclusionConfig:
    """``margin_px``: a hull point whose own contour pixel lies within this many pixels of its
    camera's occluder is dropped (it sits on the occluder's outline, not the person's).
    Estimation (:func:`estimate_occluders`): a pixel is an occluder when, over the frames, the
    other views' hull covered it at least ``min_covered`` times and the camera's own silhouette
    was empty there in at least ``min_missing_fraction`` of them, on blocks of ``block_px``
    pixels, a point counting as seen within ``tolerance_px`` of the silhouette; ``dilate_px``
    grows the result. ``min_blocks``: a connected group of fewer qualifying blocks is dropped
    (on the bench's takes without an occluder every false block stood alone or in pairs, the
    bollard's groups held 3-49 blocks). :func:`occluders_for` (what ``track`` runs when the
    sequence has no ``occluders/``) estimates only with at least ``min_cameras`` cameras (with
    3 or 4, the other views' hull is so loose that it projects off every silhouette: 1,000-10,000
    false pixels per camera on takes without an occluder), from at most ``max_frames`` frames
    spread over the take."""

    margin_px: float = 2.5
    min_covered: int = 5
    min_missing_fraction: float = 0.8
    block_px: int = 8
    tolerance_px: int = 4
    dilate_px: int = 4
    min_blocks: int = 3
    min_cameras: int = 6
    max_frames: int = 60

    def __post_init__(self) -> None:
        if not (self.margin_px >= 0):
            raise InputDataError(f"OcclusionConfig: margin_px must be >= 0, got {self.margin_px}")
        if not (isinstance(self.min_covered, (int, np.integer)) and self.min_covered >= 1):
            raise InputDataError(f"OcclusionConfig: min_covered must be a whole number >= 1, got {self.min_covered!r}")
        if not (0 < self.min_missing_fraction <= 1):
            raise InputDataError(f"OcclusionConfig: min_missing_fraction must lie in (0, 1], got {self.min_missing_fraction}")
        for name in ("block_px", "tolerance_px"):
            v = getattr(self, name)
            if not (isinstance(v, (int, np.integer)) and v >= (1 if name == "block_px" else 0)):
                raise InputDataError(f"OcclusionConfig: {name} must be a whole number >= {1 if name == 'block_px' else 0}, got {v!r}")
        for name in ("min_blocks", "min_cameras", "max_frames"):
            v = getattr(self, name)
            if not (isinstance(v, (int, np.integer)) and v >= 1):
                raise InputDataError(f"OcclusionConfig: {name} must be a whole number >= 1, got {v!r}")
        if not (isinstance(self.dilate_px, (int, np.integer)) and self.dilate_px >= 0):
            raise InputDataError(f"OcclusionConfig: dilate_px must be a whole number >= 0, got {self.dilate_px!r}")


def _check(name: str, occ, rig, where: str) -> np.ndarray:
    if name not in rig:
        raise InputDataError(f"{where}: camera {name!r} is not in the rig {list(rig.names)}")
    m = np.asarray(occ)
    size = rig[name].size
    if m.ndim != 2 or (size is not None and (m.shape[1], m.shape[0]) != tuple(size)):
        raise InputDataError(f"{where}: occluder mask of camera {name!r} has shape {m.shape}, expected (h, w) = "
                             f"{None if size is None else (size[1], size[0])}")
    return m != 0


def load_occluders(folder, rig) -> dict[str, np.ndarray]:
    """``SEQ/occluders/<camera>.png`` of the sequence folder ``folder``: camera name -> bool
    (h, w), True where the camera cannot see the person. No folder: ``{}``."""
    root = Path(folder) / "occluders"
    if not root.is_dir():
        return {}
    return load_occluder_folder(root, rig)


def load_occluder_folder(root, rig) -> dict[str, np.ndarray]:
    """``<camera>.png`` of the folder ``root`` (as :func:`load_occluders`); a missing folder is
    an error."""
    root = Path(root)
    if not root.is_dir():
        raise SequenceError(f"{root}: no such occluder folder")
    out = {}
    for path in sorted(root.glob("*.png")):
        img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        if img is None:
            raise SequenceError(f"{path}: not a readable PNG image")
        if path.stem not in rig:
            raise SequenceError(f"{path}: no camera {path.stem!r} in the calibration ({list(rig.names)})")
        try:
            out[path.stem] = _check(path.stem, img, rig, str(path))
        except InputDataError as exc:
            raise SequenceError(str(exc)) from None
    return out


def occlusion_aware_hull(masks: dict, rig, occluders: dict, hull_config=None, config: OcclusionConfig | None = None,
                         prepared: dict | None = None):
    """:func:`hybridtrack.hull.visual_hull` of ``masks`` with each camera's ``occluders`` mask
    (name -> (h, w), non-zero = cannot see) OR-ed into its silhouette, and the points whose own
    contour pixel lies on an occluder's outline dropped. Returns :class:`hybridtrack.hull.HullPoints`.
    ``prepared``: views already prepared from ``masks`` (:func:`hybridtrack.hull.prepare_view`);
    those of occluded cameras are prepared again from the OR-ed mask."""
    from .hull import HullPoints, visual_hull

    config = config or OcclusionConfig()
    occ = {n: _check(n, o, rig, "occlusion_aware_hull") for n, o in occluders.items()}
    occ = {n: o for n, o in occ.items() if n in masks}
    if not occ:
        return visual_hull(masks, rig, hull_config, prepared=prepared)
    carve = {n: ((np.asarray(m) != 0) | occ[n]).astype(np.uint8) if n in occ else m for n, m in masks.items()}
    kept = {n: v for n, v in (prepared or {}).items() if n not in occ}
    hull = visual_hull(carve, rig, hull_config, prepared=kept)
    if len(hull) == 0:
        return hull
    keep = np.ones(len(hull), dtype=bool)
    r = int(np.ceil(config.margin_px))
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1)) if r > 0 else None
    for n, o in occ.items():
        sel = np.nonzero(hull.view == rig.index(n))[0]
        if len(sel) == 0:
            continue
        near = cv2.dilate(o.astype(np.uint8), kernel) if kernel is not None else o.astype(np.uint8)
        px = np.round(rig[n].project(hull.points[sel])).astype(np.int64)
        h, w = near.shape
        inside = (px[:, 0] >= 0) & (px[:, 0] < w) & (px[:, 1] >= 0) & (px[:, 1] < h)
        hit = np.zeros(len(sel), dtype=bool)
        hit[inside] = near[px[inside, 1], px[inside, 0]] > 0
        keep[sel[hit]] = False
    return HullPoints(hull.points[keep], hull.normals[keep], hull.view[keep], hull.interval_mm[keep])


def estimate_occluders(mask_frames, rig, hull_config=None, config: OcclusionConfig | None = None) -> dict[str, np.ndarray]:
    """Occluder masks estimated from a take: ``mask_frames`` an iterable of per-frame dicts
    camera name -> (h, w) silhouette. For each camera and frame, the visual hull of the *other*
    views is projected into it, and the image is cut into blocks of ``block_px``: a block the
    projection falls into is "covered", and "missing" when most of the points falling into it
    lie off the camera's silhouette (grown by ``tolerance_px``: the hull is a little larger
    than the body). A static occluder is missing in most frames that cover it, a segmentation
    error in few: blocks covered >= ``min_covered`` times and missing in >=
    ``min_missing_fraction`` of those are the occluder, grown by ``dilate_px``. Returns camera
    name -> bool (h, w), only for cameras where any block qualified."""
    from .hull import HullConfig, visual_hull

    config = config or OcclusionConfig()
    hull_config = hull_config or HullConfig()
    B = config.block_px
    tol = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * config.tolerance_px + 1,) * 2)
    covered: dict[str, np.ndarray] = {}
    missing: dict[str, np.ndarray] = {}
    for masks in mask_frames:
        names = [n for n in rig.names if n in masks]
        if len(names) < 3:
            continue
        for n in names:
            cam = rig[n]
            w, h = cam.size
            gw, gh = -(-w // B), -(-h // B)
            if n not in covered:
                covered[n] = np.zeros((gh, gw), np.int32)
                missing[n] = np.zeros((gh, gw), np.int32)
            hull = visual_hull({k: masks[k] for k in names if k != n}, rig, hull_config)
            if len(hull) == 0:
                continue
            px = np.round(cam.project(hull.points)).astype(np.int64)
            ok = (px[:, 0] >= 0) & (px[:, 0] < w) & (px[:, 1] >= 0) & (px[:, 1] < h)
            px = px[ok]
            seen = cv2.dilate((np.asarray(masks[n]) != 0).astype(np.uint8), tol)[px[:, 1], px[:, 0]] > 0
            cell = (px[:, 1] // B) * gw + px[:, 0] // B
            n_all = np.bincount(cell, minlength=gw * gh).reshape(gh, gw)
            n_off = np.bincount(cell[~seen], minlength=gw * gh).reshape(gh, gw)
            covered[n] += n_all > 0
            missing[n] += (n_all > 0) & (2 * n_off > n_all)
    out = {}
    disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * config.dilate_px + 1,) * 2) if config.dilate_px else None
    for n, c in covered.items():
        occ = (c >= config.min_covered) & (missing[n] >= config.min_missing_fraction * np.maximum(c, 1))
        if config.min_blocks > 1 and occ.any():
            # Isolated blocks are the hull's noise, not an object: groups under min_blocks go.
            k, lab, stats, _ = cv2.connectedComponentsWithStats(occ.astype(np.uint8), connectivity=8)
            big = np.r_[False, stats[1:, cv2.CC_STAT_AREA] >= config.min_blocks]
            occ = big[lab]
        if not occ.any():
            continue
        w, h = rig[n].size
        full = np.kron(occ.astype(np.uint8), np.ones((B, B), np.uint8))[:h, :w]
        out[n] = (cv2.dilate(full, disc) if disc is not None else full) > 0
    return out


def spread_frames(n: int, max_frames: int) -> list[int]:
    """At most ``max_frames`` of ``n`` frame positions, evenly spread, first and last included
    (the frames :func:`occluders_for` estimates from)."""
    if n <= 0:
        return []
    return sorted({int(k) for k in np.linspace(0, n - 1, min(n, max_frames)).round()})


def occluders_for(front_end, mode="auto", frames=None, config: OcclusionConfig | None = None):
    """The occluder masks the front end's hull uses, by ``mode``: ``"none"`` (the plain hull),
    a folder of ``<camera>.png`` masks, or ``"auto"``: the sequence's ``occluders/`` when it has
    one, else :func:`estimate_occluders` on at most ``config.max_frames`` frames spread over
    ``frames`` (a range of frame indices; default the whole take), segmented as the front end
    segments them, when the rig has ``config.min_cameras`` cameras or more. Sets
    ``front_end.occluders`` and returns ``(masks, info)``: ``info["source"]`` is ``"none"``,
    ``"folder"``, ``"sequence"``, ``"estimated"`` or ``"skipped"``, with ``info["message"]``
    saying what was done (the estimate: cameras, pixels, frames and CPU seconds)."""
    import time

    config = config or OcclusionConfig()
    seq = front_end.sequence
    rig = seq.rig
    if mode == "none":
        front_end.occluders = {}
        return {}, {"source": "none", "message": "occluders: none (--occluders none)"}
    if mode != "auto":
        occ = load_occluder_folder(mode, rig)
        front_end.occluders = occ
        return occ, {"source": "folder", "cameras": sorted(occ),
                     "message": f"occluders: {len(occ)} masks from {mode} ({', '.join(sorted(occ)) or 'none'})"}
    if front_end.occluders:
        occ = front_end.occluders
        return occ, {"source": "sequence", "cameras": sorted(occ),
                     "message": f"occluders: SEQ/occluders/ ({', '.join(sorted(occ))})"}
    n_cams = len(seq.camera_names)
    if n_cams < config.min_cameras:
        return {}, {"source": "skipped", "message": f"occluders: none (not estimated with {n_cams} cameras, "
                    f"fewer than {config.min_cameras}; give SEQ/occluders/ if an object hides the person)"}
    frames = range(seq.n_frames) if frames is None else frames
    picks = [frames[k] for k in spread_frames(len(frames), config.max_frames)]
    c0 = time.process_time()

    def masks_of(i):
        frame = seq.read_frame(i, on_error="skip")
        masks = frame.masks if frame.masks else front_end.background.segment(frame.images)
        if front_end.consistency is not None and len(masks) >= 2:
            masks = front_end.consistency.prune(masks)
        return masks

    occ = estimate_occluders((masks_of(i) for i in picks), rig, front_end.hull_config, config)
    seconds = time.process_time() - c0
    front_end.occluders = occ
    found = ", ".join(f"{n} {int(m.sum())} px" for n, m in sorted(occ.items())) or "none found"
    return occ, {"source": "estimated", "cameras": sorted(occ), "pixels": {n: int(m.sum()) for n, m in occ.items()},
                 "frames": len(picks), "cpu_seconds": round(seconds, 2),
                 "message": f"occluders: estimated from {len(picks)} frames in {seconds:.1f} s CPU: {found} "
                            "(SEQ/occluders/ absent; --occluders none turns this off)"}


__all__ = ["OcclusionConfig", "estimate_occluders", "load_occluder_folder", "load_occluders", "occluders_for",
           "occlusion_aware_hull", "spread_frames"]
