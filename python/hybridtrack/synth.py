"""Synthetic multi-view sequences with ground truth: a renderer driven by motion capture.

No real multi-view data set ships with the project, so this module turns a :class:`MocapClip`
into a sequence folder like the ones the tracker reads (EasyMocap / ZJU-MoCap layout)::

    SEQ/intri.yml, SEQ/extri.yml        the rig (metres inside the files)
    SEQ/images/<cam>/000000.jpg ...     one image per frame and camera
    SEQ/background/<cam>/000000.jpg ... frames of the empty scene, same sensor noise
    SEQ/masks/<cam>/000000.png ...      optional: the renderer's true silhouettes
    SEQ/ground_truth.npz                joints (T, 15, 3) mm, joint_names, fps, frames, poses (T, 25) when known
    SEQ/synth.json                      the SynthConfig, the noise profile, the clip, the seed

The body surface is deliberately **not** the tracker's cylinder model: it is built around the
clip's 15 joints (plus hand and toe landmarks) from rounded, tapered limbs ("round cones", the
convex hull of two spheres), a torso of three ellipsoids (hips, waist, chest) with shoulder caps,
a neck, a head ellipsoid, hands and feet. Each primitive is ray-cast analytically inside its
projected bounding box, vectorised with NumPy, and a z-buffer keeps the nearest hit.

Frames: world millimetres, z up; a camera maps ``X_cam = R X_world + T``; images are rendered in
RGB and written as BGR (OpenCV's order).
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Callable, NamedTuple

import cv2
import numpy as np

from .body import JOINT_INDEX, JOINT_NAMES, N_JOINTS
from .errors import InputDataError
from .mocap.clip import EXTRA_NAMES, MocapClip

# --------------------------------------------------------------------------------------------
# Configuration
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class NoiseProfile:
    """What makes a synthetic sequence hard to segment, for one noise level.

    ``sensor_sigma``: Gaussian sensor noise, standard deviation in 8-bit grey levels.
    ``shadow``: darkness of the soft shadow under the person (0 = none, 1 = black).
    ``camouflage``: how far the trousers' colour is moved towards the floor's (0 = not, 1 = same).
    ``n_holes``, ``hole_radius``: patches on the clothing (radius in mm) coloured like whatever
    lies behind the person, which punch small holes into a background-subtracted silhouette.
    ``flicker``: per-frame, per-camera illumination gain jitter (standard deviation, relative).
    """

    sensor_sigma: float = 0.0
    shadow: float = 0.0
    camouflage: float = 0.0
    n_holes: int = 0
    hole_radius: float = 25.0
    flicker: float = 0.0


#: The levels ``--noise`` accepts. ``default`` includes realistic segmentation trouble; ``high``
#: more of it.
NOISE_LEVELS: dict[str, NoiseProfile] = {
    "none": NoiseProfile(),
    "low": NoiseProfile(sensor_sigma=2.0, shadow=0.2, camouflage=0.2),
    "default": NoiseProfile(sensor_sigma=4.0, shadow=0.4, camouflage=0.3, n_holes=3, hole_radius=25.0),
    "high": NoiseProfile(sensor_sigma=8.0, shadow=0.5, camouflage=0.45, n_holes=6, hole_radius=35.0, flicker=0.02),
}


@dataclass(frozen=True)
class SynthConfig:
    """Everything that decides a synthetic sequence, besides the motion and the rig.

    ``size``: (width, height) of the default rig's images; ``n_cameras``: cameras of the default
    rig (both ignored when a rig is given). ``noise``: a key of :data:`NOISE_LEVELS`. ``seed``:
    scene textures, clothing patches and sensor noise all derive from it. ``n_background``:
    frames of the empty scene per camera. ``jpeg_quality``: 1-100. ``write_masks``: also write
    the true silhouettes. ``antialias``: soften the person's outline by one pixel.
    """

    size: tuple[int, int] = (640, 480)
    n_cameras: int = 7
    noise: str = "default"
    seed: int = 0
    n_background: int = 20
    jpeg_quality: int = 95
    write_masks: bool = False
    antialias: bool = True

    def __post_init__(self) -> None:
        try:
            w, h = (int(v) for v in self.size)
        except (TypeError, ValueError):
            raise InputDataError(f"SynthConfig.size must be (width, height), got {self.size!r}") from None
        if w < 16 or h < 16:
            raise InputDataError(f"SynthConfig.size must be at least 16 x 16 pixels, got {w} x {h}")
        object.__setattr__(self, "size", (w, h))
        if self.noise not in NOISE_LEVELS:
            raise InputDataError(f"SynthConfig.noise must be one of {', '.join(NOISE_LEVELS)}, got {self.noise!r}")
        for name, lo in (("n_cameras", 1), ("n_background", 0), ("seed", 0)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo:
                raise InputDataError(f"SynthConfig.{name} must be a whole number >= {lo}, got {v!r}")
            object.__setattr__(self, name, int(v))
        if not (1 <= int(self.jpeg_quality) <= 100):
            raise InputDataError(f"SynthConfig.jpeg_quality must lie in 1..100, got {self.jpeg_quality}")

    @property
    def profile(self) -> NoiseProfile:
        return NOISE_LEVELS[self.noise]


# --------------------------------------------------------------------------------------------
# Body surface: primitives built around the joints
# --------------------------------------------------------------------------------------------

# Materials (index into the clothing palette).
SKIN, SHIRT, TROUSERS, SHOES, HAIR = range(5)
MATERIAL_NAMES = ("skin", "shirt", "trousers", "shoes", "hair")


class RoundCone(NamedTuple):
    """The convex hull of two spheres: centres ``a, b (3,)`` mm, radii ``ra, rb`` mm."""

    name: str
    a: np.ndarray
    b: np.ndarray
    ra: float
    rb: float
    material: int


class Ellipsoid(NamedTuple):
    """An ellipsoid: ``centre (3,)`` mm, ``axes (3, 3)`` whose columns are its unit axes in the
    world, ``radii (3,)`` mm semi-axes along them."""

    name: str
    centre: np.ndarray
    axes: np.ndarray
    radii: np.ndarray
    material: int


Primitive = RoundCone | Ellipsoid


def _unit(v: np.ndarray, fallback) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v / n if n > 1e-9 else np.asarray(fallback, dtype=np.float64)


def _frame(up: np.ndarray, right_hint: np.ndarray) -> np.ndarray:
    """Columns (right, forward, up) of a right-handed frame with ``up`` exact."""
    u = _unit(up, (0.0, 0.0, 1.0))
    r = right_hint - np.dot(right_hint, u) * u
    r = _unit(r, np.cross((0.0, 1.0, 0.0), u) if abs(u[1]) < 0.9 else (1.0, 0.0, 0.0))
    f = np.cross(u, r)  # forward = up x right (facing +y when right = +x, up = +z)
    return np.column_stack([r, f, u])


def body_scale(joints: np.ndarray) -> float:
    """A size factor for the body's girth: the clip's leg length over an 850 mm adult's.

    ``joints``: (T, 15, 3). Clamped to [0.75, 1.3] so that odd skeletons stay plausible.
    """
    j = np.asarray(joints, dtype=np.float64)
    legs = []
    for side in "rl":
        hip, knee, ankle = (j[:, JOINT_INDEX[f"{side}_{n}"]] for n in ("hip", "knee", "ankle"))
        legs.append(np.linalg.norm(hip - knee, axis=-1) + np.linalg.norm(knee - ankle, axis=-1))
    return float(np.clip(np.median(np.concatenate(legs)) / 850.0, 0.75, 1.3))


def body_primitives(joints, extras: dict | None = None, scale: float = 1.0) -> list[Primitive]:
    """The body surface at one instant, built around ``joints (15, 3)`` (order
    :data:`JOINT_NAMES`) and the optional landmarks ``extras`` (``r_hand``, ``l_hand``,
    ``r_toe``, ``l_toe`` -> (3,)); missing hands and feet are derived from the limbs.

    Radii are those of an adult (thigh 78 -> knee 52 mm, calf -> ankle 40, upper arm 46 -> elbow
    38 -> wrist 30), times ``scale``. All joints lie strictly inside the surface.
    """
    j = np.asarray(joints, dtype=np.float64)
    if j.shape != (N_JOINTS, 3) or not np.all(np.isfinite(j)):
        raise InputDataError(f"joints: expected ({N_JOINTS}, 3) finite values, got shape {j.shape}")
    extras = extras or {}
    s = float(scale)
    J = {name: j[i] for i, name in enumerate(JOINT_NAMES)}
    pelvis, thorax, head = J["pelvis"], J["thorax"], J["head"]
    spine = thorax - pelvis
    # Sources disagree on where "thorax" is (the cylinder model: the neck's base, CMU: mid-chest
    # below the shoulders), so the torso reaches at least 50 mm above the shoulders' midpoint.
    up = _unit(spine, (0.0, 0.0, 1.0))
    shoulder_mid = 0.5 * (J["r_shoulder"] + J["l_shoulder"])
    L = max(float(np.linalg.norm(spine)), float((shoulder_mid - pelvis) @ up) + 50.0 * s, 1.0)
    hips_frame = _frame(spine, J["r_hip"] - J["l_hip"])
    chest_frame = _frame(spine, J["r_shoulder"] - J["l_shoulder"])
    waist_frame = _frame(spine, (J["r_shoulder"] - J["l_shoulder"]) + (J["r_hip"] - J["l_hip"]))
    u = waist_frame[:, 2]
    forward = waist_frame[:, 1]
    shoulder_half = 0.5 * float(np.linalg.norm(J["r_shoulder"] - J["l_shoulder"]))
    hip_half = 0.5 * float(np.linalg.norm(J["r_hip"] - J["l_hip"]))

    prims: list[Primitive] = [
        # Torso: hips, waist and chest ellipsoids (right, forward, up semi-axes).
        Ellipsoid("hips", pelvis + 0.02 * L * u, hips_frame,
                  np.array([max(hip_half + 55 * s, 140 * s), 102 * s, 0.21 * L]), TROUSERS),
        Ellipsoid("waist", pelvis + 0.38 * L * u, waist_frame,
                  np.array([max(0.72 * shoulder_half, 118 * s), 95 * s, 0.23 * L]), SHIRT),
        Ellipsoid("chest", pelvis + 0.70 * L * u, chest_frame,
                  np.array([max(shoulder_half - 25 * s, 110 * s), 108 * s, 0.27 * L]), SHIRT),
    ]
    # Shoulder caps: from beside the neck out to each shoulder joint (the deltoid's sphere).
    for side in "rl":
        sh = J[f"{side}_shoulder"]
        top = pelvis + 0.94 * L * u
        inner = top + 0.3 * (sh - top)
        prims.append(RoundCone(f"{side}_shoulder", inner, sh, 60 * s, 52 * s, SHIRT))
    # Neck and head: the head's top sits 10 mm above the head joint (hair).
    head_dir = _unit(head - thorax, u)
    head_len = max(float(np.linalg.norm(head - thorax)), 1.0)
    sv = min(115 * s, 0.46 * head_len)
    head_frame = _frame(head_dir, np.cross(forward, head_dir))
    head_centre = head - (sv - 10 * s) * head_dir + 12 * s * head_frame[:, 1]
    prims.append(RoundCone("neck", pelvis + 0.9 * L * u, head_centre - 0.3 * sv * head_dir, 52 * s, 47 * s, SKIN))
    prims.append(Ellipsoid("head", head_centre, head_frame, np.array([76 * s, 96 * s, sv]), SKIN))
    # Arms and hands.
    for side in "rl":
        sh, el, wr = (J[f"{side}_{n}"] for n in ("shoulder", "elbow", "wrist"))
        prims.append(RoundCone(f"{side}_upper_arm", sh, el, 46 * s, 38 * s, SHIRT))
        prims.append(RoundCone(f"{side}_lower_arm", el, wr, 38 * s, 30 * s, SKIN))
        hand = extras.get(f"{side}_hand")
        hand = np.asarray(hand, dtype=np.float64) if hand is not None else wr + 85 * s * _unit(wr - el, -u)
        if np.linalg.norm(hand - wr) < 40 * s:  # a hand end too close to the wrist: lengthen it
            hand = wr + 70 * s * _unit(hand - wr, _unit(wr - el, -u))
        prims.append(RoundCone(f"{side}_hand", wr, hand, 31 * s, 27 * s, SKIN))
    # Legs and feet.
    for side in "rl":
        hp, kn, an = (J[f"{side}_{n}"] for n in ("hip", "knee", "ankle"))
        prims.append(RoundCone(f"{side}_upper_leg", hp, kn, 78 * s, 52 * s, TROUSERS))
        prims.append(RoundCone(f"{side}_lower_leg", kn, an, 52 * s, 40 * s, TROUSERS))
        down = _unit(an - kn, -u)
        toe = extras.get(f"{side}_toe")
        if toe is None:
            fw = forward - np.dot(forward, down) * down
            toe = an + 120 * s * _unit(fw, forward) + 50 * s * down
        toe = np.asarray(toe, dtype=np.float64)
        d = toe - an
        fw = _unit(d - np.dot(d, down) * down, forward)
        heel = an + 42 * s * down - 40 * s * fw
        prims.append(RoundCone(f"{side}_foot", heel, toe, 40 * s, 30 * s, SHOES))
    return prims


def _prim_box(p: Primitive) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned bounding box (lo, hi) of a primitive in the world."""
    if isinstance(p, RoundCone):
        lo = np.minimum(p.a - p.ra, p.b - p.rb)
        hi = np.maximum(p.a + p.ra, p.b + p.rb)
        return lo, hi
    half = np.sqrt(((p.axes * p.radii[None, :]) ** 2).sum(axis=1))
    return p.centre - half, p.centre + half


# --------------------------------------------------------------------------------------------
# Ray casting: one function per primitive; rays from the point o (3,) along unit D (n, 3)
# --------------------------------------------------------------------------------------------


class RayHits(NamedTuple):
    """``t (n,)`` distance along each unit ray to the first hit (inf = miss), ``normal (n, 3)``
    outward unit normal there (undefined on a miss)."""

    t: np.ndarray
    normal: np.ndarray


def intersect_sphere(o: np.ndarray, D: np.ndarray, c: np.ndarray, r: float) -> np.ndarray:
    """Entry distance of unit rays ``o + t D`` into the sphere (c, r), inf when missed or behind."""
    oc = o - c
    b = D @ oc
    h = b * b - (oc @ oc - r * r)
    with np.errstate(invalid="ignore"):
        t = -b - np.sqrt(h)
    return np.where((h >= 0) & (t > 0), t, np.inf)


def intersect_round_cone(o: np.ndarray, D: np.ndarray, p: RoundCone) -> RayHits:
    """First hit of unit rays with a round cone (the union of its two end spheres and the
    frustum of the cone tangent to both).

    The union's entry point is the smallest of the spheres' entries and the frustum's lateral
    hits; the lateral surface is the quadric of I. Quilez's round-cone intersector
    (iquilezles.org/articles/intersectors), of which both roots are tested against the frustum's
    axial range so that rays nearly parallel to the axis are handled too.
    """
    ba = p.b - p.a
    oa = o - p.a
    rr = p.ra - p.rb
    m0 = ba @ ba
    m1 = ba @ oa
    m5 = oa @ oa
    m2 = D @ ba
    m3 = D @ oa
    d2 = m0 - rr * rr
    k2 = d2 - m2 * m2
    k1 = d2 * m3 - m1 * m2 + m2 * rr * p.ra
    k0 = d2 * m5 - m1 * m1 + 2.0 * m1 * rr * p.ra - m0 * p.ra * p.ra
    h = k1 * k1 - k0 * k2
    ok = (h >= 0) & (np.abs(k2) > 1e-9 * d2)
    with np.errstate(invalid="ignore", divide="ignore"):
        sq = np.sqrt(np.where(ok, h, 0.0))
        k2s = np.where(ok, k2, 1.0)
        best = np.full(D.shape[0], np.inf)
        for sign in (-1.0, 1.0):
            t = (-k1 + sign * sq) / k2s
            y = m1 - p.ra * rr + t * m2
            valid = ok & (t > 0) & (y > 0) & (y < d2)
            best = np.where(valid & (t < best), t, best)
    t_body = best
    t_a = intersect_sphere(o, D, p.a, p.ra)
    t_b = intersect_sphere(o, D, p.b, p.rb)
    t = np.minimum(t_body, np.minimum(t_a, t_b))
    hitpt = o + np.where(np.isfinite(t), t, 0.0)[:, None] * D
    # Normals: lateral surface d2 * (q - a) - ba * y (q - a = oa + t D), sphere caps radial.
    y = m1 - p.ra * rr + np.where(np.isfinite(t_body), t_body, 0.0) * m2
    n_body = d2 * (hitpt - p.a) - ba[None, :] * y[:, None]
    n_a = (hitpt - p.a) / p.ra
    n_b = (hitpt - p.b) / p.rb
    normal = np.where((t == t_body)[:, None], n_body, np.where((t == t_a)[:, None], n_a, n_b))
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-12)
    return RayHits(t, normal)


def intersect_ellipsoid(o: np.ndarray, D: np.ndarray, p: Ellipsoid) -> RayHits:
    """First hit of unit rays with an ellipsoid: in its frame scaled to the unit sphere,
    ``|o' + t D'|^2 = 1``; the normal is the gradient ``A (q - c)``, ``A = axes diag(r^-2) axes^T``."""
    o_l = ((o - p.centre) @ p.axes) / p.radii
    D_l = (D @ p.axes) / p.radii[None, :]
    a = np.einsum("ij,ij->i", D_l, D_l)
    b = D_l @ o_l
    c = o_l @ o_l - 1.0
    h = b * b - a * c
    with np.errstate(invalid="ignore"):
        t = (-b - np.sqrt(h)) / a
    t = np.where((h >= 0) & (t > 0), t, np.inf)
    q_l = o_l + np.where(np.isfinite(t), t, 0.0)[:, None] * D_l
    normal = (q_l / p.radii[None, :]) @ p.axes.T
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-12)
    return RayHits(t, normal)


def intersect(o: np.ndarray, D: np.ndarray, p: Primitive) -> RayHits:
    if isinstance(p, RoundCone):
        return intersect_round_cone(o, D, p)
    return intersect_ellipsoid(o, D, p)


# --------------------------------------------------------------------------------------------
# Scene: cameras, background room, lighting
# --------------------------------------------------------------------------------------------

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
    ``scale`` is the body's girth factor (:func:`body_scale`).
    """

    def __init__(self, rig, config: SynthConfig | None = None, scale: float = 1.0):
        self.config = config or SynthConfig()
        self.profile = self.config.profile
        self.scale = float(scale)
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
        prims = body_primitives(joints, extras, self.scale)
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


# --------------------------------------------------------------------------------------------
# Clips and sequences
# --------------------------------------------------------------------------------------------


def resample_clip(clip: MocapClip, fps: float) -> MocapClip:
    """``clip`` at ``fps`` frames per second, joints and extras linearly interpolated (poses
    too, after unwrapping their angles). The span is kept: frames at ``k / fps`` for every
    ``k`` up to the clip's last instant."""
    if not (np.isfinite(fps) and fps > 0):
        raise InputDataError(f"fps must be positive, got {fps}")
    if not (np.isfinite(clip.fps) and clip.fps > 0):
        raise InputDataError(f"clip {clip.name!r}: its frame rate {clip.fps} is not positive")
    if abs(fps - clip.fps) < 1e-9 * fps:
        return clip
    T = clip.n_frames
    if T == 0:
        raise InputDataError(f"clip {clip.name!r} has no frames")
    src = np.arange(T) / clip.fps
    n = int(math.floor(src[-1] * fps + 1e-9)) + 1
    dst = np.arange(n) / fps

    def interp(a: np.ndarray) -> np.ndarray:
        flat = a.reshape(T, -1)
        return np.stack([np.interp(dst, src, flat[:, c]) for c in range(flat.shape[1])], axis=1).reshape((n,) + a.shape[1:])

    poses = None
    if clip.poses is not None:
        p = np.array(clip.poses, dtype=np.float64)
        p[:, 3:] = np.unwrap(p[:, 3:], axis=0)
        poses = interp(p)
    return replace(clip, fps=float(fps), joints=interp(np.asarray(clip.joints, dtype=np.float64)),
                   extras={k: interp(np.asarray(v, dtype=np.float64)) for k, v in clip.extras.items()}, poses=poses)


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
                    info: dict | None = None) -> Path:
    """Render ``clip`` into the sequence folder ``out_dir`` (layout in the module docstring).

    ``rig``: a :class:`hybridtrack.cameras.Rig`; by default ``Rig.default(config.n_cameras,
    config.size)``. Every frame of the clip is rendered (slice and resample it first:
    :meth:`MocapClip.slice`, :func:`resample_clip`). An existing non-empty ``out_dir`` is
    refused unless ``overwrite``. ``progress(done, total)`` is called after each frame; ``info``
    (JSON-serialisable) is stored in ``synth.json`` under ``"motion"`` (how the clip was made).
    Returns ``out_dir`` as a :class:`Path`.
    """
    config = config or SynthConfig()
    joints = _check_clip(clip)
    if rig is None:
        from .cameras import Rig

        rig = Rig.default(n_cameras=config.n_cameras, size=config.size)
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputDataError(f"{out}: exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not overwrite:
        raise InputDataError(f"{out}: the folder is not empty; choose another, or pass --overwrite (overwrite=True)")
    start = time.perf_counter()
    scale = body_scale(joints)
    renderer = Renderer(rig, config, scale=scale)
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
        "cameras": renderer.names,
        "image_size": {v.name: [v.w, v.h] for v in renderer.views},
        "render_seconds": round(time.perf_counter() - start, 3),
    }
    (out / "synth.json").write_text(json.dumps(meta, indent=2))
    return out


__all__ = [
    "NoiseProfile", "NOISE_LEVELS", "SynthConfig", "RoundCone", "Ellipsoid", "RayHits", "RenderedFrame",
    "Renderer", "body_primitives", "body_scale", "intersect", "intersect_ellipsoid", "intersect_round_cone",
    "intersect_sphere", "center_clip", "render_sequence", "resample_clip",
]
