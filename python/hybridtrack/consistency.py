"""Multi-view consistency of silhouettes: what one camera marks as the person must agree with
the other cameras.

Background subtraction on real footage marks more than the person: flicker, reflections on a
shiny floor, compression blocks, a bystander who shifts her weight. A blob that only one view
sees is not the person: the person is the one object whose silhouettes in all the views are the
projections of one body. :class:`MultiViewConsistency` tests that on a voxel grid:

1. a grid of ``voxel_mm`` cubes over the capture volume (by default the box around the point
   nearest all the cameras' optical axes, ``half_width_mm`` on each side, ``z_range_mm`` high),
   projected once into every view at ``scale`` of its resolution;
2. a voxel is occupied when it falls inside the (slightly dilated, ``slack_px``: calibration
   error) silhouette of every view that sees it, and at least two views do (a view whose
   silhouette is empty is left out, as in :func:`hybridtrack.hull.visual_hull`);
3. the occupied voxels' largest connected cluster (and clusters of comparable size) is the
   person; those voxels, projected back and grown by a voxel's footprint, are each view's
   *support*; the view's mask is cut to its support, and a connected component that loses more
   than ``min_kept_fraction`` of its area goes entirely.

``bench/real_footage.py`` measures what it removes on the Pose2Sim demo.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .cameras import Rig
from .errors import InputDataError


@dataclass(frozen=True)
class ConsistencyConfig:
    """Parameters of :class:`MultiViewConsistency`: ``voxel_mm`` grid spacing; ``half_width_mm``
    the box's horizontal half-width around the cameras' common target; ``z_range_mm`` its
    height (world z up); ``scale`` resolution of the test (of the masks'); ``slack_px`` dilation
    of the silhouettes for the calibration's error and ``grow_px`` of the support beyond the
    voxels' footprint, both in full-resolution pixels; ``min_kept_fraction``: a component keeps
    at least this fraction of its area inside the support or is dropped. ``min_views``: views
    that must see a voxel (``None``: all the rig's but one, at least 2). ``largest_only``: keep
    only the occupied voxels' largest connected cluster and those at least
    ``min_cluster_fraction`` of its size (the phantom volume where a bystander's cones meet the
    person's is usually a cluster of its own)."""

    voxel_mm: float = 50.0
    half_width_mm: float = 2500.0
    z_range_mm: tuple[float, float] = (-200.0, 2400.0)
    scale: float = 0.25
    slack_px: int = 12
    grow_px: int = 16
    min_kept_fraction: float = 0.5
    min_views: int | None = None
    largest_only: bool = True
    fill_holes: bool = True
    min_cluster_fraction: float = 0.1

    def __post_init__(self) -> None:
        if not (self.voxel_mm > 0 and self.half_width_mm > self.voxel_mm):
            raise InputDataError(f"ConsistencyConfig: need 0 < voxel_mm < half_width_mm, got {self.voxel_mm}, {self.half_width_mm}")
        if not (self.z_range_mm[1] - self.z_range_mm[0] > self.voxel_mm):
            raise InputDataError(f"ConsistencyConfig: z_range_mm {self.z_range_mm} is empty")
        if not (0.05 <= self.scale <= 1.0):
            raise InputDataError(f"ConsistencyConfig: scale must lie in [0.05, 1], got {self.scale}")
        if not (0.0 <= self.min_kept_fraction <= 1.0):
            raise InputDataError(f"ConsistencyConfig: min_kept_fraction must lie in [0, 1], got {self.min_kept_fraction}")


def common_target(rig: Rig) -> np.ndarray:
    """The world point (mm, (3,)) nearest all the cameras' optical axes, in least squares."""
    A = np.zeros((3, 3))
    b = np.zeros(3)
    for cam in rig:
        d = cam.axis
        P = np.eye(3) - np.outer(d, d)  # projector onto the plane normal to the axis
        A += P
        b += P @ cam.center
    return np.linalg.lstsq(A, b, rcond=None)[0]


def _disc(diameter: int) -> np.ndarray | None:
    d = 2 * (max(int(diameter), 0) // 2) + 1
    return None if d < 3 else cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (d, d))


class MultiViewConsistency:
    """Voxel test of the silhouettes of ``rig`` (cameras with sizes, at the masks' resolution)."""

    def __init__(self, rig: Rig, config: ConsistencyConfig | None = None, center=None) -> None:
        c = config or ConsistencyConfig()
        self.config = c
        self.rig = rig
        missing = [cam.name for cam in rig if cam.size is None]
        if missing:
            raise InputDataError(f"MultiViewConsistency: cameras {missing} have no image size")
        target = common_target(rig) if center is None else np.asarray(center, dtype=np.float64)
        self.center_ = target
        hw, v = c.half_width_mm, c.voxel_mm
        xs = np.arange(target[0] - hw, target[0] + hw + 1e-9, v)
        ys = np.arange(target[1] - hw, target[1] + hw + 1e-9, v)
        zs = np.arange(c.z_range_mm[0], c.z_range_mm[1] + 1e-9, v)
        self.grid_shape_ = (len(xs), len(ys), len(zs))
        X, Y, Z = np.meshgrid(xs, ys, zs, indexing="ij")
        voxels = np.stack([X.ravel(), Y.ravel(), Z.ravel()], axis=1)
        self.small_sizes_ = {}
        self.pixels_ = {}  # name -> flat pixel index per voxel at the test's scale, -1 outside the image
        seen_by = np.zeros(len(voxels), np.int16)
        for cam in rig:
            w, h = cam.size
            ws, hs = max(1, int(round(w * c.scale))), max(1, int(round(h * c.scale)))
            # X_cam = R X + T on the grid, as the sum of one term per axis (separable; a plain
            # (N, 3) product is 20x slower here).
            R, T = np.asarray(cam.R), np.asarray(cam.T)
            pc = (xs[:, None, None, None] * R[:, 0] + ys[None, :, None, None] * R[:, 1]
                  + zs[None, None, :, None] * R[:, 2] + T).reshape(-1, 3)
            in_front = pc[:, 2] > 100.0
            xy = pc[:, :2] / np.where(in_front, pc[:, 2], 1.0)[:, None]
            if np.any(cam.dist):
                uv = cam.normalized_to_pixels(xy)
            else:
                K = cam.K
                uv = np.stack([K[0, 0] * xy[:, 0] + K[0, 1] * xy[:, 1] + K[0, 2], K[1, 1] * xy[:, 1] + K[1, 2]], axis=1)
            # Pixel centres map as u' = s (u + 0.5) - 0.5 (cv2.resize's convention).
            us = np.floor(c.scale * (uv[:, 0] + 0.5)).astype(np.int64)
            vs = np.floor(c.scale * (uv[:, 1] + 0.5)).astype(np.int64)
            inside = in_front & (us >= 0) & (us < ws) & (vs >= 0) & (vs < hs)
            flat = np.where(inside, vs * ws + us, -1).astype(np.int64)
            self.pixels_[cam.name] = flat
            self.small_sizes_[cam.name] = (ws, hs)
            seen_by += inside
        need = max(2, len(rig) - 1) if c.min_views is None else c.min_views
        keep = seen_by >= need
        self.grid_index_ = np.flatnonzero(keep)
        self.voxels_ = voxels[keep]
        self.pixels_ = {n: p[keep] for n, p in self.pixels_.items()}
        self.occupied_ = np.zeros(0, bool)

    def _small(self, name: str, mask: np.ndarray) -> np.ndarray:
        ws, hs = self.small_sizes_[name]
        return cv2.resize(np.where(mask > 0, np.uint8(255), np.uint8(0)), (ws, hs), interpolation=cv2.INTER_AREA) > 0

    def occupancy(self, masks: dict, missing: int = 0) -> np.ndarray:
        """Occupied voxels (bool, one per :attr:`voxels_` row) of ``masks`` (name -> (h, w)):
        inside the silhouettes of all the views that see them but ``missing``."""
        c = self.config
        slack = _disc(c.slack_px * c.scale * 2)
        out = np.zeros(len(self.voxels_), np.int16)
        n_in = np.zeros(len(self.voxels_), np.int16)
        for name, mask in masks.items():
            if name not in self.pixels_:
                raise InputDataError(f"MultiViewConsistency: no camera {name!r} in the rig {list(self.rig.names)}")
            small = self._small(name, mask)
            if not small.any():
                continue  # an empty view is left out rather than carving everything away
            if slack is not None:
                small = cv2.dilate(small.view(np.uint8), slack).view(bool)
            p = self.pixels_[name]
            seen = p >= 0
            hit = np.zeros(len(p), bool)
            hit[seen] = small.ravel()[p[seen]]
            out += seen & ~hit
            n_in += hit
        occ = (out <= missing) & (n_in >= 2)
        if c.largest_only and occ.any():
            occ = self._largest(occ)
        return occ

    def _largest(self, occ: np.ndarray) -> np.ndarray:
        """The occupied voxels' largest 26-connected cluster, and the clusters at least
        ``min_cluster_fraction`` of its size (a hand the hull cut off at the wrist)."""
        from scipy import ndimage

        grid = np.zeros(int(np.prod(self.grid_shape_)), bool)
        grid[self.grid_index_[occ]] = True
        labels, n = ndimage.label(grid.reshape(self.grid_shape_), structure=np.ones((3, 3, 3), bool))
        if n <= 1:
            return occ
        sizes = np.bincount(labels.ravel())[1:]
        keep = np.concatenate([[False], sizes >= self.config.min_cluster_fraction * sizes.max()])
        return keep[labels.ravel()[self.grid_index_]] & occ

    def support(self, name: str, occupied: np.ndarray, grow: bool = True) -> np.ndarray:
        """The image region (bool, the test's scale) of camera ``name`` the occupied voxels cover
        (``grow``: and ``grow_px`` beyond)."""
        c = self.config
        ws, hs = self.small_sizes_[name]
        p = self.pixels_[name]
        out = np.zeros(ws * hs, np.uint8)
        out[p[occupied & (p >= 0)]] = 255
        out = out.reshape(hs, ws)
        cam = self.rig[name]
        depth = np.median(cam.depth(self.voxels_[occupied])) if occupied.any() else 3000.0
        footprint = cam.K[0, 0] * c.voxel_mm / max(depth, 1.0) * c.scale
        k = _disc(footprint * 1.5 + (2 * c.grow_px * c.scale if grow else 0.0))
        if k is not None:
            out = cv2.dilate(out, k)
        return out > 0

    def reprojection_iou(self, masks: dict) -> dict[str, float]:
        """A mask-quality measure that needs no ground truth: per view, the IoU (at the test's
        scale) of its mask with the reprojection of the voxels inside every view's silhouette
        (:meth:`occupancy`, no slack beyond ``slack_px``, no growth). Masks that are the
        projections of one body give the grid's own discretisation error (measured on a rendered
        walk's true masks, 4 views at 320 x 240, ``scale`` 1: 0.82-0.85 with 20 mm voxels and
        ``slack_px`` 1; 0.66-0.72 with 25 mm and 2 px; 0.30-0.36 with the pruning's 50 mm and 12
        px, too coarse for this); a false blob
        in one view, a hole, or a view that disagrees with the others lowers it (``nan`` for an
        empty view or when no voxel is occupied)."""
        occ = self.occupancy(masks)
        out = {}
        for name, mask in masks.items():
            small = self._small(name, mask)
            if not occ.any() or not small.any():
                out[name] = float("nan")
                continue
            ws, hs = self.small_sizes_[name]
            p = self.pixels_[name]
            rep = np.zeros(ws * hs, np.uint8)
            rep[p[occ & (p >= 0)]] = 255
            rep = rep.reshape(hs, ws)
            depth = np.median(self.rig[name].depth(self.voxels_[occ]))
            k = _disc(self.rig[name].K[0, 0] * self.config.voxel_mm / max(depth, 1.0) * self.config.scale)
            if k is not None:
                rep = cv2.dilate(rep, k)
            rep = rep > 0
            out[name] = float(np.count_nonzero(rep & small) / max(1, np.count_nonzero(rep | small)))
        return out

    def prune(self, masks: dict) -> dict:
        """``masks`` cut to their multi-view support; components mostly outside it dropped.
        Returns ``name -> uint8 0/255`` at the masks' resolution."""
        occ = self.occupancy(masks)
        self.occupied_ = occ
        fill = None
        if self.config.fill_holes and len(masks) >= 3 and occ.any():
            fill = self._largest(self.occupancy(masks, missing=1)) if self.config.largest_only else self.occupancy(masks, 1)
        out = {}
        for name, mask in masks.items():
            m = np.where(mask > 0, np.uint8(255), np.uint8(0))
            if not m.any() or not occ.any():
                out[name] = m if occ.any() else np.zeros_like(m)
                continue
            h, w = m.shape
            sup = cv2.resize(self.support(name, occ).view(np.uint8) * 255, (w, h), interpolation=cv2.INTER_NEAREST)
            cut = cv2.bitwise_and(m, sup)
            n, labels, stats, _ = cv2.connectedComponentsWithStats(m, connectivity=8)
            if n > 1:
                kept = np.bincount(labels.ravel(), weights=(cut.ravel() > 0), minlength=n)
                ok = kept >= self.config.min_kept_fraction * stats[:, cv2.CC_STAT_AREA]
                ok[0] = False
                cut = np.where(ok[labels], cut, np.uint8(0)).astype(np.uint8)
            if fill is not None and fill.any():
                # Holes the other views contradict: inside this mask's outer outline, covered by
                # the voxels all views but (at most) one agree on.
                outline = np.zeros_like(cut)
                contours, _ = cv2.findContours(cut, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
                cv2.drawContours(outline, contours, -1, 255, thickness=cv2.FILLED)
                add = cv2.resize(self.support(name, fill, grow=False).view(np.uint8) * 255, (w, h), interpolation=cv2.INTER_NEAREST)
                cut = cv2.bitwise_or(cut, cv2.bitwise_and(outline, add))
            out[name] = cut
        return out


__all__ = ["ConsistencyConfig", "MultiViewConsistency", "common_target"]
