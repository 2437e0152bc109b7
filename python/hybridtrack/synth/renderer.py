"""The renderer: the person's primitives ray-cast into every camera over the room, with shadow,
clothing patches and sensor noise."""

from __future__ import annotations

import math
from typing import NamedTuple

import cv2
import numpy as np

from ..errors import InputDataError
from .config import SynthConfig
from .figure import body_primitives
from .primitives import HAIR, SHIRT, SKIN, TROUSERS, Primitive, RoundCone, _prim_box, _unit
from .raycast import intersect
from .scene import AMBIENT, DIFFUSE, FLOOR_RGB, LIGHT_DIR, PALETTE, _Room, _View


class RenderedFrame(NamedTuple):
    """One instant seen by every camera: ``images[name] (h, w, 3) uint8 BGR``,
    ``masks[name] (h, w) bool`` (True = person, the renderer's ground truth)."""

    images: dict
    masks: dict


class Renderer:
    """Renders the body surface of :func:`body_primitives` into every camera of ``rig``.

    The room, the per-camera colour gains and the clothing patches are fixed by
    ``config.seed``; the sensor noise of each image is drawn from a stream keyed by
    (seed, frame, camera), so any frame can be re-rendered alone and gives the same image.
    ``scale`` is the body's girth factor (:func:`body_scale`); ``build`` the person's build
    (:class:`hybridtrack.synth.builds.Build`, the default figure when None; only its surface: the
    joints given to :meth:`render_frame` are the skeleton).
    """

    def __init__(self, rig, config: SynthConfig | None = None, scale: float = 1.0, build=None):
        self.config = config or SynthConfig()
        self.profile = self.config.profile
        self.scale = float(scale)
        self.build = build
        cams = [rig[name] for name in rig.names]
        if not cams:
            raise InputDataError("synth: the rig has no cameras")
        self.views = [_View(c, i, self.config.size) for i, c in enumerate(cams)]
        seed = self.config.seed
        self.room = _Room(np.array([v.center for v in self.views]), seed)
        rng = np.random.default_rng([seed, 1])
        self.gains = rng.uniform(0.95, 1.05, (len(self.views), 3)).astype(np.float32)
        self.palette = PALETTE.copy()
        # Camouflage: the trousers' albedo moves towards the floor's colour as a leg (a vertical
        # surface, lit at about AMBIENT + 0.25 DIFFUSE) shows it.
        target = FLOOR_RGB / (AMBIENT + 0.25 * DIFFUSE)
        self.palette[TROUSERS] = (1 - self.profile.camouflage) * PALETTE[TROUSERS] + self.profile.camouflage * target
        # Patches coloured like the background: (primitive name, axial fraction, angle).
        names = ["chest", "waist", "hips", "r_upper_leg", "l_upper_leg", "r_lower_leg", "l_lower_leg",
                 "r_upper_arm", "l_upper_arm"]
        prng = np.random.default_rng([seed, 3])
        self.holes = [(names[int(prng.integers(len(names)))], float(prng.uniform(0.25, 0.75)),
                       float(prng.uniform(0, 2 * np.pi))) for _ in range(self.profile.n_holes)]
        self.backgrounds = []
        self.floor_xy = []
        self.vignette = []
        self._banks: list[np.ndarray | None] = [None] * len(self.views)
        for k, v in enumerate(self.views):
            rgb, fxy = self.room.shade(v.center, v.rays.reshape(-1, 3))
            rgb = rgb.reshape(v.h, v.w, 3)
            # Lens vignetting and the camera's white balance.
            yy, xx = np.mgrid[0:v.h, 0:v.w]
            r2 = ((xx - v.K[0, 2]) ** 2 + (yy - v.K[1, 2]) ** 2) / (0.25 * (v.w**2 + v.h**2))
            self.vignette.append((1.0 - 0.18 * r2).astype(np.float32))
            rgb = rgb * self.vignette[k][..., None] * self.gains[k][None, None, :]
            self.backgrounds.append(np.clip(rgb, 0, 255).astype(np.float32))
            self.floor_xy.append(fxy.reshape(v.h, v.w, 2).astype(np.float32))

    @property
    def names(self) -> list[str]:
        return [v.name for v in self.views]

    # -- per frame ---------------------------------------------------------------------------

    #: Margin of the per-camera noise bank: a frame's noise is the bank shifted by up to this.
    NOISE_MARGIN = 64

    def _noise(self, img: np.ndarray, stream: int, index: int, k: int) -> np.ndarray:
        """Sensor noise and flicker on ``img (h, w, 3) float32 RGB`` -> uint8 BGR.

        Gaussian noise of ``sensor_sigma``; drawing 0.9 M normals per image would cost more than
        rendering the person, so each camera keeps a bank of normals a little larger than its
        image, and each (frame, camera) takes it at its own random shift and sign: every pixel
        still gets N(0, sigma^2) noise, independent between frames unless two shifts coincide
        (1 in 8192).
        """
        rng = np.random.default_rng([self.config.seed, stream, index, k])
        if self.profile.flicker > 0:
            img = img * np.float32(1.0 + self.profile.flicker * rng.standard_normal())
        if self.profile.sensor_sigma > 0:
            v = self.views[k]
            bank = self._noise_bank(k)
            dy, dx = (int(a) for a in rng.integers(0, self.NOISE_MARGIN, 2))
            sign = np.float32(1.0 if rng.random() < 0.5 else -1.0)
            img = img + sign * bank[dy:dy + v.h, dx:dx + v.w]
        else:
            img = img.copy()
        img += np.float32(0.5)
        np.clip(img, 0, 255, out=img)
        return cv2.cvtColor(img.astype(np.uint8), cv2.COLOR_RGB2BGR)

    def _noise_bank(self, k: int) -> np.ndarray:
        if self._banks[k] is None:
            v = self.views[k]
            rng = np.random.default_rng([self.config.seed, 4, k])
            m = self.NOISE_MARGIN
            bank = rng.standard_normal((v.h + m, v.w + m, 3), dtype=np.float32)
            self._banks[k] = bank * np.float32(self.profile.sensor_sigma)
        return self._banks[k]

    def background_frame(self, index: int) -> dict:
        """Frame ``index`` of the empty scene: name -> (h, w, 3) uint8 BGR."""
        return {v.name: self._noise(self.backgrounds[k], 2, index, k) for k, v in enumerate(self.views)}

    def _shadow_map(self, joints: np.ndarray, prims: list[Primitive]) -> tuple[np.ndarray, np.ndarray, float] | None:
        """The floor's light factor under the person on a world grid (computed once per frame,
        sampled by every camera): ``(factor (ny, nx) float32, origin (2,) mm, cell mm)``.

        A soft union of the primitives projected vertically and blurred: lower parts cast darker,
        sharper shadows (light from above, ambient occlusion near the floor).
        """
        if self.profile.shadow <= 0:
            return None
        cell = 20.0
        lo = joints[:, :2].min(axis=0) - 450.0
        hi = joints[:, :2].max(axis=0) + 450.0
        nx, ny = (np.ceil((hi - lo) / cell).astype(int) + 1)
        gx, gy = np.meshgrid(lo[0] + cell * np.arange(nx), lo[1] + cell * np.arange(ny))
        q = np.stack([gx.ravel(), gy.ravel()], axis=1)
        light = np.ones(q.shape[0])
        for p in prims:
            if isinstance(p, RoundCone):
                a, b, r = p.a, p.b, 0.5 * (p.ra + p.rb)
            else:
                a = b = p.centre
                r = float(np.sqrt(p.radii[0] * p.radii[1]))
            height = max(0.5 * (a[2] + b[2]), 0.0)
            sigma = 25.0 + 0.12 * height
            weight = math.exp(-height / 700.0)
            ab = b[:2] - a[:2]
            tt = np.clip(((q - a[:2]) @ ab) / max(ab @ ab, 1e-9), 0.0, 1.0)
            d = np.hypot(*(q - (a[:2] + tt[:, None] * ab)).T)
            light *= 1.0 - weight * np.exp(-0.5 * (np.maximum(d - r, 0.0) / sigma) ** 2)
        factor = 1.0 - self.profile.shadow * (1.0 - light)
        return factor.reshape(ny, nx).astype(np.float32), lo, cell

    def _apply_shadow(self, img: np.ndarray, k: int, shadow) -> None:
        """Darken camera ``k``'s floor pixels in place with the frame's shadow map."""
        factor, lo, cell = shadow
        v = self.views[k]
        ny, nx = factor.shape
        hi = lo + cell * np.array([nx - 1, ny - 1])
        corners = np.array([[lo[0], lo[1], 0], [hi[0], lo[1], 0], [lo[0], hi[1], 0], [hi[0], hi[1], 0]], dtype=np.float64)
        px, z = v.project(corners)
        if np.any(z <= 1.0):
            x0, y0, x1, y1 = 0, 0, v.w, v.h
        else:
            x0, y0 = np.floor(px.min(axis=0)).astype(int)
            x1, y1 = np.ceil(px.max(axis=0)).astype(int) + 1
            x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, v.w), min(y1, v.h)
        if x1 <= x0 or y1 <= y0:
            return
        fxy = self.floor_xy[k][y0:y1, x0:x1]
        map_x = (fxy[..., 0] - np.float32(lo[0])) / np.float32(cell)
        map_y = (fxy[..., 1] - np.float32(lo[1])) / np.float32(cell)
        # Off the floor (NaN) and outside the grid: no shadow.
        map_x = np.nan_to_num(map_x, nan=-10.0)
        map_y = np.nan_to_num(map_y, nan=-10.0)
        f = cv2.remap(factor, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=1.0)
        img[y0:y1, x0:x1] *= f[..., None]

    def _hole_centres(self, prims: list[Primitive]) -> list[np.ndarray]:
        by_name = {p.name: p for p in prims}
        forward = by_name["waist"].axes[:, 1]
        out = []
        for name, s, phi in self.holes:
            p = by_name[name]
            if isinstance(p, RoundCone):
                axis = _unit(p.b - p.a, (0.0, 0.0, 1.0))
                e1 = _unit(forward - np.dot(forward, axis) * axis, np.cross(axis, (1.0, 0.0, 0.0)))
                e2 = np.cross(axis, e1)
                r = p.ra + s * (p.rb - p.ra)
                out.append(p.a + s * (p.b - p.a) + r * (math.cos(phi) * e1 + math.sin(phi) * e2))
            else:
                d = np.array([math.cos(phi), math.sin(phi), 2 * s - 1.0])
                d /= np.linalg.norm(d)
                out.append(p.centre + p.axes @ (p.radii * d))
        return out

    def render_frame(self, joints, extras: dict | None = None, index: int = 0) -> RenderedFrame:
        """Render ``joints (15, 3)`` (+ ``extras`` name -> (3,)) as frame ``index``."""
        joints = np.asarray(joints, dtype=np.float64)
        prims = body_primitives(joints, extras, self.scale, self.build)
        boxes_world = [_prim_box(p) for p in prims]
        corners = np.array([[lo[0] if i & 1 else hi[0], lo[1] if i & 2 else hi[1], lo[2] if i & 4 else hi[2]]
                            for lo, hi in boxes_world for i in range(8)])
        holes = self._hole_centres(prims) if self.holes else []
        hole_r2 = (self.profile.hole_radius * self.scale) ** 2
        shadow = self._shadow_map(joints, prims)
        images, masks = {}, {}
        for k, v in enumerate(self.views):
            img = self.backgrounds[k].copy()
            if shadow is not None:
                self._apply_shadow(img, k, shadow)
            mask = np.zeros((v.h, v.w), dtype=bool)
            px, z = v.project(corners)
            px, z = px.reshape(-1, 8, 2), z.reshape(-1, 8)
            rects = []
            for i in range(len(prims)):
                if np.any(z[i] <= 1.0):
                    rects.append((0, 0, v.w, v.h))
                    continue
                x0, y0 = np.floor(px[i].min(axis=0)).astype(int) - 1
                x1, y1 = np.ceil(px[i].max(axis=0)).astype(int) + 2
                rects.append((max(x0, 0), max(y0, 0), min(x1, v.w), min(y1, v.h)))
            live = [i for i, r in enumerate(rects) if r[2] > r[0] and r[3] > r[1]]
            if live:
                cx0 = min(rects[i][0] for i in live)
                cy0 = min(rects[i][1] for i in live)
                cx1 = max(rects[i][2] for i in live)
                cy1 = max(rects[i][3] for i in live)
                self._raster(img, mask, k, prims, [(i, rects[i]) for i in live], (cx0, cy0, cx1, cy1), holes, hole_r2)
            images[v.name] = self._noise(img, 1, index, k)
            masks[v.name] = mask
        return RenderedFrame(images, masks)

    def _raster(self, img, mask, k, prims, rects, crop, holes, hole_r2) -> None:
        v = self.views[k]
        cx0, cy0, cx1, cy1 = crop
        ch, cw = cy1 - cy0, cx1 - cx0
        depth = np.full((ch, cw), np.inf)
        normal = np.zeros((ch, cw, 3))
        pid = np.full((ch, cw), -1, dtype=np.int16)
        o = v.center
        for i, (x0, y0, x1, y1) in rects:
            D = v.rays[y0:y1, x0:x1].reshape(-1, 3)
            hits = intersect(o, D, prims[i])
            t = hits.t.reshape(y1 - y0, x1 - x0)
            sl = (slice(y0 - cy0, y1 - cy0), slice(x0 - cx0, x1 - cx0))
            d = depth[sl]
            upd = t < d
            if not np.any(upd):
                continue
            d[upd] = t[upd]
            normal[sl][upd] = hits.normal.reshape(y1 - y0, x1 - x0, 3)[upd]
            pid[sl][upd] = i
        person = pid >= 0
        if not np.any(person):
            return
        mask[cy0:cy1, cx0:cx1] = person
        n = normal[person]
        ids = pid[person]
        material = np.array([p.material for p in prims])[ids]
        rays = v.rays[cy0:cy1, cx0:cx1][person]
        hit = o + depth[person][:, None] * rays
        # Hair: the top and back of the head.
        head_i = next(i for i, p in enumerate(prims) if p.name == "head")
        hp = prims[head_i]
        on_head = ids == head_i
        if np.any(on_head):
            nh = n[on_head]
            up, fw = nh @ hp.axes[:, 2], nh @ hp.axes[:, 1]
            material[on_head] = np.where((up > 0.35) | ((fw < -0.2) & (up > -0.45)), HAIR, SKIN)
        albedo = self.palette[material].astype(np.float64)
        # Shirt stripes, 40 mm apart along the spine (fabric texture, not segmentation noise).
        shirt = material == SHIRT
        if np.any(shirt):
            spine_u = prims[1].axes[:, 2]
            albedo[shirt] *= (0.93 + 0.07 * np.sign(np.sin(hit[shirt] @ spine_u * (2 * np.pi / 40.0))))[:, None]
        # Lambert + ambient.
        shade = AMBIENT + DIFFUSE * np.maximum(n @ LIGHT_DIR, 0.0)
        rgb = albedo * shade[:, None] * self.gains[k][None, :] * self.vignette[k][cy0:cy1, cx0:cx1][person][:, None]
        crop_bg = img[cy0:cy1, cx0:cx1]
        behind = crop_bg[person].astype(np.float64)
        for c in holes:
            inside = np.einsum("ij,ij->i", hit - c, hit - c) < hole_r2
            rgb[inside] = 0.9 * behind[inside] + 0.1 * rgb[inside]
        out = crop_bg.copy()
        out[person] = np.clip(rgb, 0, 255).astype(np.float32)
        if self.config.antialias:
            m8 = person.astype(np.uint8)
            kernel = np.ones((3, 3), np.uint8)
            band = (cv2.dilate(m8, kernel) > 0) & ~(cv2.erode(m8, kernel) > 0)
            soft = cv2.GaussianBlur(out, (3, 3), 0.7)
            out[band] = soft[band]
        img[cy0:cy1, cx0:cx1] = out
