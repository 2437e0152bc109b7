"""The scene around the person: cameras' rays, the textured room, lighting and clothing colours."""

from __future__ import annotations

import cv2
import numpy as np


#: Clothing and skin albedos (RGB, 0-255) before the camouflage of the noise level.
PALETTE = np.array([
    (222, 176, 146),  # skin
    (58, 92, 168),    # shirt
    (44, 58, 100),    # trousers (dark denim)
    (36, 30, 30),     # shoes
    (52, 36, 26),     # hair
], dtype=np.float32)

FLOOR_RGB = np.array((142, 128, 110), dtype=np.float32)
#: Direction towards the main light (above, slightly in front of +y and to +x).
LIGHT_DIR = np.array([0.35, -0.3, 1.0]) / np.linalg.norm([0.35, -0.3, 1.0])
AMBIENT, DIFFUSE = 0.45, 0.65


class _View:
    """Per-camera data the renderer precomputes: the rays of all pixels, the empty scene."""

    def __init__(self, camera, index: int, fallback_size: tuple[int, int]):
        self.name = str(camera.name)
        self.index = index
        self.K = np.asarray(camera.K, dtype=np.float64)
        self.dist = np.asarray(camera.dist, dtype=np.float64).reshape(-1)
        self.R = np.asarray(camera.R, dtype=np.float64)
        self.T = np.asarray(camera.T, dtype=np.float64).reshape(3)
        # A calibration without image sizes renders at the configured size.
        self.w, self.h = (int(v) for v in (camera.size or fallback_size))
        self.center = -self.R.T @ self.T
        self.rvec = cv2.Rodrigues(self.R)[0]
        u, v = np.meshgrid(np.arange(self.w, dtype=np.float64), np.arange(self.h, dtype=np.float64))
        pix = np.stack([u.ravel(), v.ravel()], axis=1)
        if np.any(self.dist != 0):
            xy = cv2.undistortPoints(pix.reshape(-1, 1, 2), self.K, self.dist).reshape(-1, 2)
        else:
            xy = (pix - self.K[:2, 2]) @ np.linalg.inv(self.K[:2, :2]).T
        d_cam = np.column_stack([xy, np.ones(len(xy))])
        d_cam /= np.linalg.norm(d_cam, axis=1, keepdims=True)
        # d_world = R^T d_cam, as rows.
        self.rays = (d_cam @ self.R).reshape(self.h, self.w, 3)

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixels ``(n, 2)`` of world points ``(n, 3)`` and their camera depth ``(n,)``."""
        z = points @ self.R[2] + self.T[2]
        px = cv2.projectPoints(points.reshape(-1, 1, 3), self.rvec, self.T, self.K, self.dist)[0].reshape(-1, 2)
        return px, z


def _value_noise(table: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Smooth lattice noise in [-1, 1] at (x, y) in lattice units, from a periodic table."""
    n = table.shape[0]
    xi, yi = np.floor(x), np.floor(y)
    fx, fy = x - xi, y - yi
    fx, fy = fx * fx * (3 - 2 * fx), fy * fy * (3 - 2 * fy)
    xi, yi = xi.astype(np.int64) % n, yi.astype(np.int64) % n
    x1, y1 = (xi + 1) % n, (yi + 1) % n
    top = table[xi, yi] * (1 - fx) + table[x1, yi] * fx
    bot = table[xi, y1] * (1 - fx) + table[x1, y1] * fx
    return top * (1 - fy) + bot * fy


def _fbm(table: np.ndarray, x: np.ndarray, y: np.ndarray, octaves: int = 3) -> np.ndarray:
    out = np.zeros_like(x)
    amp, norm = 1.0, 0.0
    for k in range(octaves):
        out += amp * _value_noise(table, x * 2**k + 17.3 * k, y * 2**k - 9.1 * k)
        norm += amp
        amp *= 0.5
    return out / norm


class _Room:
    """A box room around the rig: textured floor (z = 0), four walls and a ceiling, fixed by the
    seed. Textures are functions of world position, so every camera sees the same room."""

    def __init__(self, centers: np.ndarray, seed: int):
        rng = np.random.default_rng([seed, 0])
        reach = np.abs(centers[:, :2]).max(axis=0)
        self.half = np.maximum(reach + 1500.0, 3000.0)  # walls at x = +-half[0], y = +-half[1]
        self.height = max(float(centers[:, 2].max()) + 800.0, 3000.0)
        self.noise = rng.uniform(-1.0, 1.0, (256, 256))
        self.tile = 500.0 + 100.0 * rng.integers(0, 3)
        base = np.array([[205, 198, 182], [186, 196, 204], [200, 188, 170], [196, 204, 190]], dtype=np.float64)
        self.wall_rgb = base[rng.permutation(4)] * rng.uniform(0.93, 1.05, (4, 1))
        # Posters / doors / panels: per wall, a few rectangles (u0, u1, z0, z1) and colours.
        self.rects = []
        for w in range(4):
            span = 2 * (self.half[1] if w < 2 else self.half[0])
            rs = []
            for _ in range(3):
                cu = rng.uniform(-0.4, 0.4) * span
                wu, hz = rng.uniform(400, 1400), rng.uniform(400, 1600)
                z0 = rng.uniform(300, 1600) if hz < 1200 else 0.0
                rs.append((cu - wu / 2, cu + wu / 2, z0, z0 + hz, rng.uniform(40, 230, 3)))
            self.rects.append(rs)

    def shade(self, o: np.ndarray, D: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Colours ``(n, 3)`` seen along rays, and the floor points ``(n, 2)`` (NaN off the floor)."""
        n = D.shape[0]
        with np.errstate(divide="ignore", invalid="ignore"):
            t_floor = np.where(D[:, 2] < 0, -o[2] / D[:, 2], np.inf)
            t_ceil = np.where(D[:, 2] > 0, (self.height - o[2]) / D[:, 2], np.inf)
            t_wx = np.where(D[:, 0] != 0, (np.sign(D[:, 0]) * self.half[0] - o[0]) / D[:, 0], np.inf)
            t_wy = np.where(D[:, 1] != 0, (np.sign(D[:, 1]) * self.half[1] - o[1]) / D[:, 1], np.inf)
        ts = np.stack([t_floor, t_ceil, t_wx, t_wy], axis=1)
        ts[~(ts > 0)] = np.inf
        which = np.argmin(ts, axis=1)
        t = ts[np.arange(n), which]
        q = o + t[:, None] * D
        rgb = np.empty((n, 3))
        floor_xy = np.full((n, 2), np.nan)
        # Floor: tiles with grout, per-tile tint and fine noise.
        f = which == 0
        x, y = q[f, 0], q[f, 1]
        floor_xy[f] = q[f, :2]
        tx, ty = np.floor(x / self.tile), np.floor(y / self.tile)
        tint = 1.0 + 0.06 * self.noise[tx.astype(np.int64) % 256, ty.astype(np.int64) % 256]
        gx = np.abs(x - (tx + 0.5) * self.tile)
        gy = np.abs(y - (ty + 0.5) * self.tile)
        grout = (np.maximum(gx, gy) > self.tile / 2 - 6.0)
        fine = 1.0 + 0.08 * _fbm(self.noise, x / 90.0, y / 90.0)
        rgb[f] = FLOOR_RGB[None, :] * (tint * fine * np.where(grout, 0.7, 1.0))[:, None]
        # Ceiling.
        c = which == 1
        rgb[c] = np.array([222.0, 222.0, 216.0]) * (1.0 + 0.03 * _fbm(self.noise, q[c, 0] / 400, q[c, 1] / 400))[:, None]
        # Walls: index 0/1 the walls at -x/+x (running along y), 2/3 at -y/+y (along x).
        for axis, k in ((0, 2), (1, 3)):
            m = which == k
            if not np.any(m):
                continue
            wall = np.where(q[m, axis] > 0, 1, 0) + (0 if axis == 0 else 2)
            along = q[m, 1 - axis]
            z = q[m, 2]
            col = self.wall_rgb[wall] * (1.0 + 0.05 * _fbm(self.noise, along / 300.0 + 50 * wall, z / 300.0))[:, None]
            for wi in range(4):
                sel = wall == wi
                for u0, u1, z0, z1, rc in self.rects[wi]:
                    inside = sel & (along > u0) & (along < u1) & (z > z0) & (z < z1)
                    col[inside] = rc
            col[z < 120.0] = (92, 72, 58)  # skirting board
            rgb[m] = col
        return rgb, floor_xy
