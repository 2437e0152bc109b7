"""The body model drawn into the cameras: its silhouette, its overlap with the measured masks,
and overlay videos of both over the footage.

The model's silhouette in a view is the union of its ten parts' images. Each part is a convex
(elliptic) cylinder, the convex hull of its two end caps, so its image under a pinhole camera is
the convex hull of the images of the two cap ellipses (exact without lens distortion; with the
demo's lenses the outline moves by under a pixel): 24 points per cap, projected, hulled, filled.
Parts with a point behind the camera are skipped.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from .body import N_PARTS, BodyDimensions, forward_kinematics
from .cameras import Camera
from .errors import InputDataError

_N_CAP = 24


def _cap_outlines(pose, body: BodyDimensions) -> list[np.ndarray]:
    """World points (2 * _N_CAP, 3) of the two cap ellipses of each part."""
    tf = forward_kinematics(np.asarray(pose, dtype=np.float64).reshape(1, -1), body).transforms[0]
    phi = np.linspace(0.0, 2.0 * np.pi, _N_CAP, endpoint=False)
    out = []
    for k in range(N_PARTS):
        r = body.radii[k]
        ry = body.torso_radius_y if k == 0 else r
        sign = 1.0 if k in (0, 9) else -1.0  # torso and head extend along +z, limbs along -z
        ring = np.stack([r * np.cos(phi), ry * np.sin(phi), np.zeros_like(phi)], axis=1)
        far = ring + [0.0, 0.0, sign * body.surface_length(k)]
        local = np.concatenate([ring, far])
        out.append(local @ tf[k, :3, :3].T + tf[k, :3, 3])
    return out


def model_silhouette(pose, camera: Camera, body: BodyDimensions | None = None, scale: float = 1.0) -> np.ndarray:
    """The model's silhouette at ``pose (25,)`` in ``camera``: uint8 0/255, (h, w) of the camera's
    size times ``scale``. An all-zero image when the pose is not finite."""
    if camera.size is None:
        raise InputDataError(f"camera {camera.name!r} has no image size")
    body = body or BodyDimensions()
    w, h = (max(1, int(round(s * scale))) for s in camera.size)
    out = np.zeros((h, w), np.uint8)
    if not np.all(np.isfinite(pose)):
        return out
    for pts in _cap_outlines(pose, body):
        if np.any(camera.depth(pts) <= 1.0):
            continue
        uv = camera.project(pts)
        # Pixel centres map as u' = s (u + 0.5) - 0.5 (cv2.resize's convention).
        uv = scale * (uv + 0.5) - 0.5
        hull = cv2.convexHull(np.round(uv * 16).astype(np.int32))
        cv2.fillConvexPoly(out, hull, 255, lineType=cv2.LINE_8, shift=4)
    return out


def iou(a: np.ndarray, b: np.ndarray) -> float:
    """Intersection over union of two masks (non-zero = in); ``nan`` when both are empty."""
    a, b = np.asarray(a) > 0, np.asarray(b) > 0
    if a.shape != b.shape:
        raise InputDataError(f"iou: masks of shapes {a.shape} and {b.shape}")
    union = np.count_nonzero(a | b)
    return float("nan") if union == 0 else float(np.count_nonzero(a & b) / union)


def draw_overlay(image: np.ndarray, model_mask: np.ndarray, mask: np.ndarray | None, label: str = "") -> np.ndarray:
    """``image`` (BGR, any size) with the model's silhouette tinted green and outlined, and the
    measured mask's outline in red; the masks are resized to the image. Returns a new image."""
    h, w = image.shape[:2]
    out = image.copy()
    mm = cv2.resize(model_mask, (w, h), interpolation=cv2.INTER_NEAREST) > 0
    out[mm] = (0.55 * out[mm] + np.array([0, 115, 0])).astype(np.uint8)
    contours, _ = cv2.findContours(mm.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    thick = max(1, int(round(min(h, w) / 300)))
    cv2.drawContours(out, contours, -1, (0, 255, 0), thick, cv2.LINE_AA)
    if mask is not None:
        m = cv2.resize(np.asarray(mask, dtype=np.uint8), (w, h), interpolation=cv2.INTER_NEAREST)
        contours, _ = cv2.findContours((m > 0).astype(np.uint8), cv2.RETR_LIST, cv2.CHAIN_APPROX_SIMPLE)
        cv2.drawContours(out, contours, -1, (0, 0, 255), thick, cv2.LINE_AA)
    if label:
        size = max(0.4, min(h, w) / 700)
        (tw, th), base = cv2.getTextSize(label, cv2.FONT_HERSHEY_SIMPLEX, size, thick)
        cv2.rectangle(out, (4, 4), (12 + tw, 12 + th + base), (0, 0, 0), -1)
        cv2.putText(out, label, (8, 8 + th), cv2.FONT_HERSHEY_SIMPLEX, size, (255, 255, 255), thick, cv2.LINE_AA)
    return out


class MaskStore:
    """The silhouettes of a run kept small (at most ``max_height`` pixels high, packed bits) for
    the IoU and the overlays: ``store.put(frame, name, mask)``, ``store.get(frame, name) ->
    uint8 0/255`` at that size; :meth:`scale` gives a camera's factor."""

    def __init__(self, max_height: int = 480) -> None:
        self.max_height = int(max_height)
        self._masks: dict[tuple[int, str], tuple[np.ndarray, tuple[int, int]]] = {}
        self._scales: dict[str, float] = {}

    def scale(self, name: str) -> float | None:
        """The factor from camera ``name``'s images to its stored masks (``None``: none stored)."""
        return self._scales.get(name)

    def put(self, frame: int, name: str, mask: np.ndarray) -> None:
        h, w = mask.shape[:2]
        s = min(1.0, self.max_height / h)
        self._scales[name] = s
        m = np.where(mask > 0, np.uint8(255), np.uint8(0))
        small = m > 0 if s == 1.0 else cv2.resize(m, (max(1, round(w * s)), max(1, round(h * s))), interpolation=cv2.INTER_AREA) >= 128
        self._masks[(int(frame), name)] = (np.packbits(small), small.shape)

    def get(self, frame: int, name: str) -> np.ndarray | None:
        item = self._masks.get((int(frame), name))
        if item is None:
            return None
        bits, shape = item
        return np.unpackbits(bits, count=shape[0] * shape[1]).reshape(shape) * np.uint8(255)

    def __contains__(self, key) -> bool:
        return (int(key[0]), key[1]) in self._masks


def model_mask_iou(track: dict, rig, masks: MaskStore, body: BodyDimensions | None = None) -> dict[str, list[float | None]]:
    """Per camera, per tracked frame, the IoU of the model's silhouette at the estimate and the
    stored mask (``None`` where the frame has no mask or no estimate), at the store's size."""
    frames = np.asarray(track["frames"]).astype(int)
    poses = np.asarray(track["pose"])
    out: dict[str, list[float | None]] = {}
    for cam in rig:
        vals: list[float | None] = []
        for f, pose in zip(frames, poses):
            m = masks.get(int(f), cam.name)
            if m is None or not np.all(np.isfinite(pose)):
                vals.append(None)
                continue
            model = model_silhouette(pose, cam, body, masks.scale(cam.name))
            model = cv2.resize(model, (m.shape[1], m.shape[0]), interpolation=cv2.INTER_NEAREST)
            v = iou(model, m)
            vals.append(None if not np.isfinite(v) else round(v, 4))
        out[cam.name] = vals
    return out


def iou_summary(per_frame: dict[str, list[float | None]], threshold: float = 0.7) -> dict:
    """Mean, minimum and the fraction of frames at or above ``threshold`` per camera."""
    out = {}
    for name, vals in per_frame.items():
        v = np.array([np.nan if x is None else x for x in vals], dtype=float)
        ok = np.isfinite(v)
        out[name] = {
            "mean": float(np.mean(v[ok])) if ok.any() else None,
            "min": float(np.min(v[ok])) if ok.any() else None,
            f"fraction_at_least_{threshold}": float(np.mean(np.where(ok, v, 0.0) >= threshold)) if len(v) else None,
            "frames": int(ok.sum()),
        }
    return out


def write_overlay_videos(sequence, track: dict, out_dir, masks: MaskStore | None = None, body=None,
                         scale: float = 0.5, fps: float | None = None) -> list[Path]:
    """``out_dir/overlay_<camera>.mp4``: every tracked frame of each camera at ``scale`` of its
    size, the model's silhouette in green, the mask's outline in red."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    frames = np.asarray(track["frames"]).astype(int)
    poses = np.asarray(track["pose"])
    fps = float(fps or getattr(sequence, "fps", 30.0) or 30.0)
    written = []
    for cam in sequence.rig:
        w, h = (max(2, int(round(s * scale)) // 2 * 2) for s in cam.size)
        path = out / f"overlay_{cam.name}.mp4"
        vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (w, h))
        if not vw.isOpened():
            raise InputDataError(f"{path}: cannot open a video writer (OpenCV without an mp4v encoder?)")
        try:
            for f, pose in zip(frames, poses):
                try:
                    img = sequence.read_camera(int(f), cam.name)[0]
                except Exception:  # a frame that cannot be read is drawn black, the video keeps its timing
                    img = np.zeros((cam.size[1], cam.size[0], 3), np.uint8)
                img = cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA)
                model = model_silhouette(pose, cam, body, scale)
                vw.write(draw_overlay(img, model, masks.get(int(f), cam.name) if masks else None, f"{cam.name} frame {f}"))
        finally:
            vw.release()
        written.append(path)
    return written


def contact_sheet(sequence, track: dict, frames, path, masks: MaskStore | None = None, body=None,
                  tile_height: int = 480, ious: dict | None = None) -> Path:
    """One PNG: a row per chosen frame, a column per camera, each tile the overlay of
    :func:`draw_overlay` (``tile_height`` pixels high), labelled with the IoU when given."""
    ids = list(np.asarray(track["frames"]).astype(int))
    poses = np.asarray(track["pose"])
    rows = []
    for f in frames:
        k = ids.index(int(f))
        tiles = []
        for cam in sequence.rig:
            img = sequence.read_camera(int(f), cam.name)[0]
            s = tile_height / img.shape[0]
            img = cv2.resize(img, (int(round(img.shape[1] * s)), tile_height), interpolation=cv2.INTER_AREA)
            model = model_silhouette(poses[k], cam, body, s)
            label = f"{cam.name} f{f}"
            if ious and ious.get(cam.name) and ious[cam.name][k] is not None:
                label += f" IoU {ious[cam.name][k]:.2f}"
            tiles.append(draw_overlay(img, model, masks.get(int(f), cam.name) if masks else None, label))
        hmax = max(t.shape[0] for t in tiles)
        rows.append(np.hstack([cv2.copyMakeBorder(t, 0, hmax - t.shape[0], 0, 2, cv2.BORDER_CONSTANT) for t in tiles]))
    wmax = max(r.shape[1] for r in rows)
    sheet = np.vstack([cv2.copyMakeBorder(r, 0, 2, 0, wmax - r.shape[1], cv2.BORDER_CONSTANT) for r in rows])
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), sheet)
    return path


__all__ = ["MaskStore", "contact_sheet", "draw_overlay", "iou", "iou_summary", "model_mask_iou", "model_silhouette",
           "write_overlay_videos"]
