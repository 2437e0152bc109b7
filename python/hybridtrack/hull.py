"""Visual-hull surface points with normals, from silhouettes seen by a calibrated rig.

Method (paper Section III, refs [29] Franco & Boyer, [30] Niskanen et al.): the visual hull is
the intersection of the silhouettes' viewing cones. Its surface contains the *contour
generators*: for each pixel on the contour of view ``i``'s silhouette, the viewing ray touches the
object somewhere, and the touching point lies on the part of the ray that is inside every other
view's cone. So, for each sampled contour pixel of each view:

1. cast its undistorted viewing ray ``X(t) = C_i + t d`` (``t`` in mm from the camera centre);
2. in every other view ``j``, find the exact intervals of ``t`` inside cone ``j``: the ray
   projects onto an epipolar line of view ``j`` (straight in undistorted normalised coordinates),
   whose crossings with the edges of view ``j``'s silhouette polygons are the cone's boundary
   crossings. For the edge ``(a, b)`` the crossing is where the ray meets the plane through
   camera ``j`` and the edge: ``t = -(n . o) / (n . v)`` with ``n = a x b``, ``o, v`` the ray's
   origin and direction in camera ``j``'s frame. Inside/outside alternates at the crossings
   (even-odd rule, so holes are handled), starting from whether camera ``i``'s centre, the
   epipole, is inside view ``j``'s silhouette. Which edges a ray's line crosses is found by an
   angular sweep around the epipole (all of view ``i``'s rays' lines pass through it), not by
   testing every (ray, edge) pair (``_reference.hull_crossings_all``; ``_reference.hull_crossings``
   is the direct form, kept as the reference the tests compare against);
3. intersect the intervals of all views (a sweep over the sorted crossings counting in how many
   cones the ray is) and keep the first surviving interval, the one nearest the camera; the point
   is its middle. The true contact point lies somewhere in the interval; for a sphere seen by the
   default rig the middle is within a few mm of the surface (tests/test_hull.py states the
   figures), and the intervals of a well-covered body are short.

The normal is perpendicular both to the viewing ray and to the back-projected contour tangent,
i.e. the normal of the plane through the camera centre that contains the contour's rays (that
plane is tangent to the surface at the contour generator), oriented away from the silhouette's
interior in that view.

A view whose silhouette touches its image border sees only part of the person; by default
(``HullConfig.beyond_image = "unknown"``) the space outside its image counts as inside its cone,
so it does not carve away what it cannot see, and its contour pixels on the border (where the
image ends, not the person) cast no rays.

Outliers: a surviving interval longer than ``max_interval_mm`` (a ray grazing a phantom volume
or seen by few cameras) is dropped, as are points with fewer than ``min_neighbours`` other points
within ``isolation_radius_mm``. An empty silhouette in a required view gives an empty result
(``S = 0``), never an exception.

Steps 2 and 3 run in the Rust core by default (``hybridtrack._core.hull_intervals``,
rust/src/hull.rs: the exact side test of ``_reference.hull_crossings``, applied to each edge only for the
rays whose angle about the epipole can reach it); ``HullConfig(backend="numpy")`` selects the
vectorised NumPy form (``_reference.hull_crossings_all`` + ``hull_first_intervals``), kept as the parity
reference (tests/test_hull.py: the same points to 1e-6 mm). The isolation rule runs in the core
too (``_core.hull_dense``: a grid of radius-sized cells, the same test as ``cKDTree``'s k-th
neighbour within the radius, which the numpy backend keeps), and so does each view's contour
sampling and polygon offset (``_core.hull_contour_samples``, ``_core.hull_offset_polygons``:
the NumPy form's operations in its order, the same bits; ``_samples_numpy`` is the reference).
The rest is NumPy and OpenCV;
``bench/bench_hull.py`` gives the time per frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.spatial import cKDTree

from . import _core
from ._arrays import cross_rows as _cross
from .cameras import Camera, Rig
from .errors import InputDataError


@dataclass(frozen=True)
class HullConfig:
    """Parameters of :func:`visual_hull`.

    ``points_per_view``: contour pixels sampled per view (evenly along the contours), so at most
    ``points_per_view * n_views`` points. ``min_views``: in how many views (the ray's own view
    included) a point must be inside the silhouette; ``None`` = all views. ``polygon_tolerance_px``:
    the other views' silhouettes are polygons simplified to this many pixels
    (``cv2.approxPolyDP``; 0 = every contour pixel). ``tangent_step_px``: the contour tangent at a
    pixel is the chord between the contour pixels this many steps before and after.
    ``boundary_offset_px``: a mask's contour runs through the centres of its boundary pixels, about
    half a pixel inside the edge of the silhouette it samples; the sampled contour points and the
    polygons are moved outwards by this much to compensate. ``min_contour_area_px``: contours (and holes) smaller than this are ignored, in pixels.
    ``max_interval_mm``: longest surviving ray interval accepted. ``depth_range_mm``: the point
    must be this far from its camera (near, far). ``isolation_radius_mm`` / ``min_neighbours``:
    a point needs this many other hull points within this radius (``min_neighbours = 0`` turns the
    rule off). ``beyond_image``: what a view says about space it does not see, outside its image,
    when its silhouette touches the image border (the person is partly out of frame):
    ``"unknown"`` (default) counts it as inside that view's cone, so a clipped view does not carve
    the parts of the body it cannot see; ``"carve"`` treats it as background (the plain cone
    intersection). Contour pixels on the image border are never used as contour generators.
    ``backend``: where the rays' intervals are computed, ``"rust"`` (default, the compiled core)
    or ``"numpy"`` (the vectorised reference; the same intervals, to rounding). ``threads``: the
    core's workers for the crossings (over the target views; 1 = the calling thread, 0 = one per
    core); the points are the same bits for any number.
    """

    points_per_view: int = 300
    min_views: int | None = None
    polygon_tolerance_px: float = 0.5
    boundary_offset_px: float = 0.5
    tangent_step_px: int = 3
    min_contour_area_px: float = 30.0
    max_interval_mm: float = 300.0
    depth_range_mm: tuple[float, float] = (300.0, 20000.0)
    isolation_radius_mm: float = 60.0
    min_neighbours: int = 2
    beyond_image: str = "unknown"
    backend: str = "rust"
    threads: int = 1

    def __post_init__(self) -> None:
        def bad(msg):
            raise InputDataError(f"HullConfig: {msg}")

        if not (isinstance(self.points_per_view, (int, np.integer)) and self.points_per_view >= 1):
            bad(f"points_per_view must be a whole number >= 1, got {self.points_per_view!r}")
        if self.min_views is not None and not (isinstance(self.min_views, (int, np.integer)) and self.min_views >= 1):
            bad(f"min_views must be None (all views) or >= 1, got {self.min_views!r}")
        if not (self.polygon_tolerance_px >= 0):
            bad(f"polygon_tolerance_px must be >= 0, got {self.polygon_tolerance_px}")
        if not (isinstance(self.tangent_step_px, (int, np.integer)) and self.tangent_step_px >= 1):
            bad(f"tangent_step_px must be a whole number >= 1, got {self.tangent_step_px!r}")
        if not (0 <= self.boundary_offset_px <= 2):
            bad(f"boundary_offset_px must lie in [0, 2], got {self.boundary_offset_px}")
        if not (self.min_contour_area_px >= 0):
            bad(f"min_contour_area_px must be >= 0, got {self.min_contour_area_px}")
        if not (self.max_interval_mm > 0):
            bad(f"max_interval_mm must be > 0, got {self.max_interval_mm}")
        near, far = self.depth_range_mm
        if not (0 <= near < far):
            bad(f"depth_range_mm must be (near, far) with 0 <= near < far, got {self.depth_range_mm}")
        if self.beyond_image not in ("unknown", "carve"):
            bad(f"beyond_image must be 'unknown' or 'carve', got {self.beyond_image!r}")
        if self.backend not in ("rust", "numpy"):
            bad(f"backend must be 'rust' or 'numpy', got {self.backend!r}")
        if not (self.isolation_radius_mm > 0) or not (isinstance(self.min_neighbours, (int, np.integer)) and self.min_neighbours >= 0):
            bad("isolation_radius_mm must be > 0 and min_neighbours a whole number >= 0")
        if not (isinstance(self.threads, (int, np.integer)) and not isinstance(self.threads, bool) and 0 <= self.threads <= 256):
            bad(f"threads must be a whole number in [0, 256] (0 = one per core), got {self.threads!r}")


@dataclass(frozen=True, eq=False)
class HullPoints:
    """Visual-hull surface points: ``points (S, 3)`` float64 world mm; ``normals (S, 3)`` unit,
    outward; ``view (S,)`` int, the index in the rig of the camera whose contour produced the
    point; ``interval_mm (S,)`` the length of the surviving ray interval (a confidence: short is
    well constrained). ``S`` may be 0."""

    points: np.ndarray
    normals: np.ndarray
    view: np.ndarray
    interval_mm: np.ndarray

    def __len__(self) -> int:
        return int(self.points.shape[0])

    @classmethod
    def empty(cls) -> "HullPoints":
        return cls(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, dtype=np.int64), np.zeros(0))


@dataclass
class _View:
    """One view's silhouette, prepared: sampled contour pixels and the polygon for crossings."""

    cam: Camera
    index: int
    samples: np.ndarray  # (P, 2) pixels
    outward: np.ndarray  # (P, 2) unit image directions away from the silhouette
    before: np.ndarray  # (P, 2) contour pixels tangent_step before ...
    after: np.ndarray  # ... and after each sample
    W: np.ndarray  # (M, 3) polygon vertices, undistorted normalised homogeneous (x, y, 1)
    nxt: np.ndarray  # (M,) index of each vertex's successor in its polygon
    edge_normals: np.ndarray  # (M, 3) a x b of each edge (a = W[k], b = W[nxt[k]])
    U_world: np.ndarray  # (M, 3) the vertices' viewing directions in world axes, R^T W
    N_world: np.ndarray  # (M, 3) the edges' plane normals in world axes, R^T (a x b)
    complement: bool = False  # the polygon bounds the region that counts as outside
    frame: "_View | None" = None  # the image border, when the silhouette touches it
    rays: np.ndarray | None = None  # (P, 3) the samples' viewing directions, world axes
    normals: np.ndarray | None = None  # (P, 3) the samples' unit outward normals (zero: none)


def _polygon_view(cam: Camera, index: int, pixels: np.ndarray, nxt: np.ndarray, complement: bool = False) -> _View:
    """A :class:`_View` holding only a polygon (vertices in pixels) for the crossing tests."""
    V = cam.pixels_to_normalized(pixels)
    W = np.concatenate([V, np.ones((len(V), 1))], axis=1)
    edge_normals = np.cross(W, W[nxt])
    R = np.asarray(cam.R)
    none = np.zeros((0, 2))
    return _View(cam, index, none, none, none, none, W, nxt, edge_normals, W @ R, edge_normals @ R, complement)


def _image_frame(cam: Camera, w: int, h: int, per_side: int = 16) -> _View:
    """The image's outer edge (pixel centres -0.5 .. size - 0.5) as a polygon, each side cut into
    ``per_side`` edges so that, undistorted, it follows the lens's curved image of the border."""
    s = np.linspace(0.0, 1.0, per_side, endpoint=False)
    x0, y0, x1, y1 = -0.5, -0.5, w - 0.5, h - 0.5
    pts = np.concatenate([
        np.c_[x0 + s * (x1 - x0), np.full(per_side, y0)],
        np.c_[np.full(per_side, x1), y0 + s * (y1 - y0)],
        np.c_[x1 - s * (x1 - x0), np.full(per_side, y1)],
        np.c_[np.full(per_side, x0), y1 - s * (y1 - y0)],
    ])
    return _polygon_view(cam, -1, pts, (np.arange(len(pts)) + 1) % len(pts), complement=True)


def _check_mask(mask, name: str, cam: Camera) -> np.ndarray:
    m = np.asarray(mask)
    if m.ndim != 2:
        raise InputDataError(f"mask of camera {name!r}: expected a 2-D (height, width) array, got shape {m.shape}")
    if cam.size is not None and (m.shape[1], m.shape[0]) != cam.size:
        raise InputDataError(
            f"mask of camera {name!r}: shape {m.shape} (h, w) does not match the calibrated image size {cam.size} (w, h); "
            "for masks at another resolution pass rig.scaled(factor)"
        )
    if m.dtype != np.uint8:
        m = (m != 0).astype(np.uint8)
    return m


def _contours(mask: np.ndarray, min_area: float):
    """Contours of the silhouette as (points (L, 2) float, outward sign) per kept contour."""
    found, hierarchy = cv2.findContours(mask, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_NONE)
    out = []
    if hierarchy is None:
        return out
    for c, h in zip(found, hierarchy[0]):
        if len(c) < 3:
            continue
        # Shoelace: A > 0 means the region is to the left of travel, i.e. at (-dy, dx).
        # (cv2.contourArea's oriented area is the same sum, exact on integer pixels; most
        # contours are specks below min_area, dropped before any array is made for them.)
        area = cv2.contourArea(c, oriented=True)
        if abs(area) < min_area:
            continue
        pts = c.reshape(-1, 2).astype(np.float64)
        is_hole = h[3] >= 0
        # The silhouette's interior is the polygon's interior for an outer contour, its exterior for a hole.
        interior_left = (area > 0) != is_hole
        out.append((pts, 1.0 if interior_left else -1.0, c))
    return out


def _outward(tangent: np.ndarray, sign: float) -> np.ndarray:
    """Unit image normals (N, 2) of travel directions ``tangent (N, 2)``: the travel direction
    (dx, dy) has its left at (-dy, dx); with the interior on the left (sign = +1) outward is (dy, -dx)."""
    nrm = sign * np.stack([tangent[:, 1], -tangent[:, 0]], axis=1)
    norm = np.linalg.norm(nrm, axis=1, keepdims=True)
    return nrm / np.where(norm > 0, norm, 1.0)


def _polygon(raw: np.ndarray, config: HullConfig) -> np.ndarray:
    """The contour ``raw (L, 1, 2)`` int32 simplified to a polygon ``(M, 2)`` float64 pixels."""
    poly = cv2.approxPolyDP(raw, config.polygon_tolerance_px, True).reshape(-1, 2) if config.polygon_tolerance_px > 0 else raw.reshape(-1, 2)
    if len(poly) < 3:
        poly = raw.reshape(-1, 2)
    return poly.astype(np.float64)


def _samples_numpy(contours: list, polys: list, config: HullConfig, w: int, h: int):
    """``(samples, outward, before, after, vertices)`` of one view's contours (the NumPy form of
    ``_core.hull_contour_samples`` and ``_core.hull_offset_polygons``, kept as their reference)."""
    lengths = np.array([len(p) for p, _, _ in contours])
    total = int(lengths.sum())
    n = min(config.points_per_view, total)
    # Even sampling over the concatenated contours (unit steps along CHAIN_APPROX_NONE chains).
    flat = np.floor((np.arange(n) + 0.5) * total / n).astype(np.int64)
    starts = np.concatenate([[0], np.cumsum(lengths)[:-1]])
    which = np.searchsorted(starts, flat, side="right") - 1
    local = flat - starts[which]
    k = config.tangent_step_px
    samples = np.empty((n, 2))
    before = np.empty((n, 2))
    after = np.empty((n, 2))
    outward = np.empty((n, 2))
    verts = []
    for ci, ((pts, sign, _), poly) in enumerate(zip(contours, polys)):
        sel = which == ci
        L = len(pts)
        idx = local[sel]
        b, a = pts[(idx - k) % L], pts[(idx + k) % L]
        out_dir = _outward(a - b, sign)
        shift = config.boundary_offset_px * out_dir
        samples[sel] = pts[idx] + shift
        before[sel], after[sel] = b + shift, a + shift
        outward[sel] = out_dir
        if config.boundary_offset_px > 0:
            # Vertex normal: the mean of the two adjacent edges' outward normals.
            e_out = _outward(np.roll(poly, -1, axis=0) - poly, sign)
            v_out = e_out + np.roll(e_out, 1, axis=0)
            nv = np.linalg.norm(v_out, axis=1, keepdims=True)
            poly = poly + config.boundary_offset_px * v_out / np.where(nv > 1e-9, nv, 1.0)
        verts.append(poly)
    # Contour pixels on the image border are where the image ends, not where the person does.
    raw_samples = samples - config.boundary_offset_px * outward
    on_border = (raw_samples[:, 0] < 0.5) | (raw_samples[:, 1] < 0.5) | (raw_samples[:, 0] > w - 1.5) | (raw_samples[:, 1] > h - 1.5)
    keep = ~on_border
    return samples[keep], outward[keep], before[keep], after[keep], np.concatenate(verts)


def _samples_rust(contours: list, polys: list, config: HullConfig, w: int, h: int):
    """:func:`_samples_numpy` in the core: the same operations, the same bits."""
    signs = np.array([sign for _, sign, _ in contours])
    pts = contours[0][0] if len(contours) == 1 else np.concatenate([p for p, _, _ in contours])
    samples, outward, before, after = _core.hull_contour_samples(
        pts, np.array([len(p) for p, _, _ in contours], dtype=np.int64), signs, int(config.points_per_view),
        int(config.tangent_step_px), float(config.boundary_offset_px), w, h)
    verts = polys[0] if len(polys) == 1 else np.concatenate(polys)
    if config.boundary_offset_px > 0:
        verts = _core.hull_offset_polygons(verts, np.array([len(p) for p in polys], dtype=np.int64), signs,
                                           float(config.boundary_offset_px))
    return samples, outward, before, after, verts


def _prepare(cam: Camera, index: int, mask: np.ndarray, config: HullConfig) -> _View | None:
    contours = _contours(mask, config.min_contour_area_px)
    if not contours:
        return None
    h, w = mask.shape
    polys = [_polygon(raw, config) for _, _, raw in contours]
    sampler = _samples_rust if config.backend == "rust" else _samples_numpy
    samples, outward, before, after, verts = sampler(contours, polys, config, w, h)
    sizes = np.array([len(p) for p in polys])
    ends = np.cumsum(sizes)
    nxt = np.arange(int(ends[-1])) + 1
    nxt[ends - 1] = ends - sizes            # each loop's last vertex goes back to its first
    view = _polygon_view(cam, index, verts, nxt)
    view.samples, view.outward, view.before, view.after = samples, outward, before, after
    # The four rays of each sample in one undistortion: its own, the tangent's ends, and the
    # pixel moved outwards (for the normal's orientation). They need no other view, so they
    # are made here, on the camera's own thread in a front end (row by row: the same bits as
    # for the surviving samples alone).
    P = len(samples)
    d, rb, ra, r_out = np.split(cam.rays(np.concatenate([samples, before, after, samples + outward])),
                                [P, 2 * P, 3 * P])
    view.rays, view.normals = d, _normals(d, rb, ra, r_out)
    touches = bool(mask[0].any() or mask[-1].any() or mask[:, 0].any() or mask[:, -1].any())
    if touches and config.beyond_image == "unknown":
        view.frame = _image_frame(cam, w, h)
    return view


def _first_intervals_rust(origin_w: np.ndarray, dirs_w: np.ndarray, targets: list[_View], need: int, threads: int = 1):
    """``_reference.hull_crossings_all`` + ``hull_first_intervals`` in the Rust core: (t0, t1) (P,) of the
    rays ``origin_w + t dirs_w (P, 3)``, NaN where no interval in at least ``need`` of
    ``targets``' cones survives; ``threads`` workers over the targets (the same bits for any number)."""
    return _core.hull_intervals(
        np.ascontiguousarray(origin_w, dtype=np.float64),
        np.ascontiguousarray(dirs_w, dtype=np.float64),
        *_stacked_cones(targets),
        int(max(need, 0)),
        int(threads),
    )


def _stacked_cones(views: list[_View]) -> tuple:
    """The core's stacked form of ``views``' cones: ``(rotations (V, 3, 3), translations (V, 3),
    vertices (M, 2), next (M,) int64 into the stack, offsets (V + 1,), complement (V,))``."""
    sizes = np.array([len(v.W) for v in views], dtype=np.int64)
    offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    return (
        np.ascontiguousarray(np.stack([v.cam.R for v in views]), dtype=np.float64),
        np.ascontiguousarray(np.stack([v.cam.T for v in views]), dtype=np.float64),
        np.ascontiguousarray(np.concatenate([v.W[:, :2] for v in views]), dtype=np.float64),
        np.concatenate([v.nxt + o for v, o in zip(views, offsets[:-1])]).astype(np.int64),
        offsets,
        np.array([v.complement for v in views], dtype=bool),
    )


def _first_intervals_many(sources: list[_View], cones: list[_View], targets: list[list[int]], need: int, threads: int):
    """:func:`_first_intervals_rust` of every source view's rays (``sources[i].rays``) against the
    cones ``targets[i]`` (indices into ``cones``), in one call of the core: ``(t0, t1)`` lists of
    (P_i,) arrays, each the bits :func:`_first_intervals_rust` gives."""
    n_rays = np.array([len(v.rays) for v in sources], dtype=np.int64)
    ray_offsets = np.concatenate([[0], np.cumsum(n_rays)]).astype(np.int64)
    t0, t1 = _core.hull_intervals_many(
        np.ascontiguousarray(np.stack([v.cam.center for v in sources]), dtype=np.float64),
        np.ascontiguousarray(np.concatenate([v.rays for v in sources]), dtype=np.float64),
        ray_offsets,
        np.array([j for t in targets for j in t], dtype=np.int64),
        np.concatenate([[0], np.cumsum([len(t) for t in targets])]).astype(np.int64),
        *_stacked_cones(cones),
        int(max(need, 0)),
        int(threads),
    )
    return np.split(t0, ray_offsets[1:-1]), np.split(t1, ray_offsets[1:-1])


def _normals(rays_p: np.ndarray, rb: np.ndarray, ra: np.ndarray, r_out: np.ndarray) -> np.ndarray:
    """Unit outward normals of samples from their viewing rays ``rays_p``, the rays of the contour
    pixels before (``rb``) and after (``ra``) them, and of the pixels moved outwards (``r_out``),
    all ``(N, 3)``."""
    n = _cross(rays_p, ra - rb)
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    # Orient away from the silhouette's interior: moving the pixel outwards moves the ray along n.
    flip = np.einsum("ij,ij->i", n, r_out - rays_p) < 0
    n[flip] *= -1.0
    return n


def prepare_view(name: str, mask, rig: Rig, config: HullConfig | None = None):
    """One view's part of :func:`visual_hull` that needs no other view (its contours, samples
    and polygons), for ``prepared=``: a front end can run it on each camera's worker as soon as
    the camera's mask is ready. ``None`` when the silhouette is empty."""
    config = config or HullConfig()
    if name not in rig:
        raise InputDataError(f"mask given for camera {name!r} that is not in the rig {list(rig.names)}")
    cam = rig[name]
    return _prepare(cam, rig.index(name), _check_mask(mask, name, cam), config)


def visual_hull(masks: dict, rig: Rig, config: HullConfig | None = None, prepared: dict | None = None) -> HullPoints:
    """Surface points and outward normals of the visual hull of ``masks``.

    ``masks``: camera name -> (height, width) array, non-zero = person, for some or all of the
    rig's cameras (views without a mask are left out). ``rig``: the cameras, at the masks'
    resolution. Returns :class:`HullPoints`; empty (``S = 0``) when fewer than two views (or
    fewer than ``min_views``) see anyone. With ``min_views=None`` a view whose silhouette is
    empty is left out rather than carving everything away. ``prepared``: camera name ->
    :func:`prepare_view` of that camera's mask (with the same rig and config), done already.
    """
    config = config or HullConfig()
    prepared = prepared or {}
    unknown = [n for n in masks if n not in rig]
    if unknown:
        raise InputDataError(f"masks given for cameras {unknown} that are not in the rig {list(rig.names)}")
    names = [n for n in rig.names if n in masks]
    n_views = len(names)
    need_total = n_views if config.min_views is None else config.min_views
    if n_views < 2 or need_total > n_views:
        if n_views < 2:
            raise InputDataError(f"the visual hull needs masks from at least 2 cameras, got {n_views}")
        raise InputDataError(f"HullConfig.min_views = {config.min_views} but only {n_views} views have masks")
    views: list[_View | None] = []
    for name in names:
        views.append(prepared[name] if name in prepared else prepare_view(name, masks[name], rig, config))
    present = [v for v in views if v is not None]
    if config.min_views is None and len(present) >= 2:
        # "All views" means all the views that see the person: an empty silhouette (the person
        # outside that camera's field, or its segmentation failing outright) would carve the
        # whole hull away, so such a view is left out; two views that see someone are the least.
        need_total = len(present)
    if len(present) < need_total:
        return HullPoints.empty()
    near, far = config.depth_range_mm
    pts_all, nrm_all, view_all, len_all = [], [], [], []
    # A clipped view's "outside the image" region adds to its cone (the two are disjoint, so the
    # sweep's count still says in how many views the point may be).
    cones = present + [v.frame for v in present if v.frame is not None]
    frame_of = {id(v): len(present) + k for k, v in enumerate(v for v in present if v.frame is not None)}
    targets = [[j for j, vj in enumerate(present) if j != i] + [frame_of[id(vj)] for vj in present
                if vj is not vi and id(vj) in frame_of] for i, vi in enumerate(present)]
    if config.backend == "rust":
        # Every source view in one call: the (source, target) pairs on the core's threads. The
        # ray's own view counts as one of the views it is inside.
        t0_all, t1_all = _first_intervals_many(present, cones, targets, need_total - 1, config.threads)
    for i, vi in enumerate(present):
        C = vi.cam.center
        d = vi.rays  # made by _prepare with the samples
        if config.backend == "rust":
            t0, t1 = t0_all[i], t1_all[i]
        else:
            from ._reference import hull_crossings_all, hull_first_intervals

            ray, t, slot, start_inside = hull_crossings_all(C, d, [cones[j] for j in targets[i]])
            t0, t1 = hull_first_intervals(len(d), ray, t, slot, start_inside, need_total - 1)
        length = t1 - t0
        t_mid = 0.5 * (t0 + t1)
        keep = np.isfinite(t_mid) & (length <= config.max_interval_mm) & (t_mid >= near) & (t_mid <= far)
        if not np.any(keep):
            continue
        pts_all.append(C + t_mid[keep, None] * d[keep])
        nrm_all.append(vi.normals[keep])
        view_all.append(np.full(int(keep.sum()), vi.index, dtype=np.int64))
        len_all.append(length[keep])
    if not pts_all:
        return HullPoints.empty()
    points = np.concatenate(pts_all)
    normals = np.concatenate(nrm_all)
    view = np.concatenate(view_all)
    interval = np.concatenate(len_all)
    # A contour pixel whose tangent chord is degenerate (a one-pixel spur, before == after) has
    # no normal: drop it rather than hand on a zero vector.
    ok = np.linalg.norm(normals, axis=1) > 0.5
    points, normals, view, interval = points[ok], normals[ok], view[ok], interval[ok]
    if config.min_neighbours > 0 and len(points) > 0:
        # The min_neighbours-th other point (k + 1 with the point itself) within the radius.
        k = config.min_neighbours + 1
        if len(points) < k:
            return HullPoints.empty()
        if config.backend == "rust":
            keep = _core.hull_dense(points, config.isolation_radius_mm, k)
        else:
            dist, _ = cKDTree(points).query(points, k=k, distance_upper_bound=config.isolation_radius_mm)
            keep = np.isfinite(dist[:, -1])
        points, normals, view, interval = points[keep], normals[keep], view[keep], interval[keep]
    return HullPoints(np.ascontiguousarray(points), np.ascontiguousarray(normals), view, interval)


__all__ = ["HullConfig", "HullPoints", "visual_hull", "prepare_view"]
