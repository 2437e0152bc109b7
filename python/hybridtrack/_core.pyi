"""Type stub of the compiled core (rust/src/bindings.rs). Private: use the Python API.

`.ci/run` checks it against the built module with ``python -m mypy.stubtest hybridtrack._core``
(names, signatures, defaults and classes)."""

from typing import final

import numpy as np
from numpy.typing import NDArray

DOF_NAMES: list[str]
JOINT_NAMES: list[str]
PART_NAMES: list[str]
PART_PARENT: list[int]
PART_DOF_SLICE: list[tuple[int, int]]
N_BODY_PARAMS: int
BODY_LAYOUT: list[tuple[str, int, int]]
__version__: str
__all__ = [
    "BODY_LAYOUT",
    "DOF_NAMES",
    "JOINT_NAMES",
    "LikelihoodConfig",
    "MaskScorer",
    "Mog2",
    "N_BODY_PARAMS",
    "PART_DOF_SLICE",
    "PART_NAMES",
    "PART_PARENT",
    "RefineConfig",
    "__version__",
    "clamp_poses",
    "default_body",
    "distance_terms",
    "forward_kinematics_batch",
    "hull_contour_samples",
    "hull_dense",
    "hull_intervals",
    "hull_intervals_many",
    "hull_offset_polygons",
    "nearest_points",
    "project_points_primitive",
    "refine_boundary",
    "refine_poses",
    "refine_step",
    "time_nearest_passes",
]

_F = NDArray[np.float64]

@final
class LikelihoodConfig:
    """D's and the likelihood's settings (Eqs. 29-31); a field left out takes the Rust default."""

    def __new__(cls, *, epsilon: float | None = None, truncation: float | None = None,
                sigma: float | None = None) -> LikelihoodConfig: ...
    @property
    def epsilon(self) -> float: ...
    @property
    def truncation(self) -> float: ...
    @property
    def sigma(self) -> float: ...

@final
class RefineConfig:
    """The refinement's settings; a field left out takes the Rust default."""

    def __new__(cls, *, max_iter: int | None = None, tol: float | None = None, min_improvement: float | None = None,
                step: float | None = None, max_halvings: int | None = None, damping: float | None = None,
                plane_weight: float | None = None, solver: str | None = None,
                stiffness: float | None = None) -> RefineConfig: ...
    @property
    def max_iter(self) -> int: ...
    @property
    def tol(self) -> float: ...
    @property
    def min_improvement(self) -> float: ...
    @property
    def step(self) -> float: ...
    @property
    def max_halvings(self) -> int: ...
    @property
    def damping(self) -> float: ...
    @property
    def plane_weight(self) -> float: ...
    @property
    def solver(self) -> str: ...
    @property
    def stiffness(self) -> float: ...

def forward_kinematics_batch(poses: _F, body: _F) -> tuple[_F, _F]:
    """poses (N, 25), body (38,) -> transforms (N, 10, 4, 4), joints (N, 15, 3)."""

def nearest_points(pose: _F, body: _F, points: _F) -> tuple[_F, _F, NDArray[np.int64], _F, NDArray[np.bool_]]:
    """pose (25,), points (S, 3) -> points (S, 3), normals (S, 3), part (S,), distance (S,), inside (S,)."""

def project_points_primitive(kind: str, params: _F, points: _F) -> tuple[_F, _F, _F, NDArray[np.bool_]]:
    """One primitive of the rounded model (round_cone, tapered_slab, ellipsoid; params as in
    rust/src/nearest/shapes.rs), points (S, 3) -> points (S, 3), normals (S, 3), distance (S,), inside (S,)."""

def distance_terms(poses: _F, body: _F, points: _F, normals: _F, likelihood: LikelihoodConfig,
                   threads: int = 0) -> _F:
    """poses (N, 25), points/normals (S, 3) -> D (N,) of Eq. 30."""

def clamp_poses(poses: _F, lower: _F, upper: _F) -> _F:
    """poses (N, 25) clamped to [lower, upper] (Eq. 41)."""

def default_body() -> _F:
    """The default body's (38,) parameter array (layout BODY_LAYOUT)."""

def refine_poses(poses: _F, body: _F, points: _F, normals: _F, lower: _F, upper: _F, likelihood: LikelihoodConfig,
                 config: RefineConfig, threads: int = 0) -> tuple[_F, _F, NDArray[np.int64]]:
    """poses (N, 25) -> refined poses (N, 25), D (N,), iterations (N,)."""

def refine_step(pose: _F, body: _F, points: _F, normals: _F, lower: _F, upper: _F, likelihood: LikelihoodConfig,
                config: RefineConfig) -> _F:
    """One refinement iteration of pose (25,), without the line search (parity tests)."""

def time_nearest_passes(pose: _F, body: _F, points: _F, normals: _F, likelihood: LikelihoodConfig,
                        repeats: int = 20) -> tuple[float, float, float, float]:
    """ns per point at pose (25,) over points, normals (S, 3), best of repeats: the scalar twin,
    the pass, the hinted pass, the refinement's pass (nearest points, D and force sums)."""

def hull_contour_samples(points: _F, lengths: NDArray[np.int64], signs: _F, n: int, step: int, offset: float,
                         width: int, height: int) -> tuple[_F, _F, _F, _F]:
    """contours points (L, 2), loop lengths (C,), signs (C,) -> samples, outward, before, after (P, 2)."""

def hull_offset_polygons(vertices: _F, lengths: NDArray[np.int64], signs: _F, offset: float) -> _F:
    """polygons vertices (M, 2), loop lengths (C,), signs (C,) -> (M, 2) moved offset px outwards."""

def hull_dense(points: _F, radius: float, need: int) -> NDArray[np.bool_]:
    """points (S, 3) -> (S,) bool: at least need points (itself included) closer than radius."""

def hull_intervals(origin: _F, directions: _F, rotations: _F, translations: _F, vertices: _F,
                   next: NDArray[np.int64], offsets: NDArray[np.int64], complement: NDArray[np.bool_], need: int,
                   threads: int = 1) -> tuple[_F, _F]:
    """origin (3,), directions (P, 3); V cones: rotations (V, 3, 3), translations (V, 3), vertices (M, 2)
    (normalised), next (M,), offsets (V + 1,), complement (V,) -> first interval t0, t1 (P,) in >= need cones."""

def hull_intervals_many(origins: _F, directions: _F, ray_offsets: NDArray[np.int64], targets: NDArray[np.int64],
                        target_offsets: NDArray[np.int64], rotations: _F, translations: _F, vertices: _F,
                        next: NDArray[np.int64], offsets: NDArray[np.int64], complement: NDArray[np.bool_], need: int,
                        threads: int = 1) -> tuple[_F, _F]:
    """hull_intervals of S sources at once: origins (S, 3), directions (P, 3) split by ray_offsets (S + 1,),
    each against the cones targets[target_offsets[s]:target_offsets[s + 1]] of the V stacked ones -> t0, t1 (P,)."""

def refine_boundary(mask: NDArray[np.uint8], image: NDArray[np.uint8], mean: NDArray[np.float32],
                    variance: NDArray[np.float32] | None, band_px: int, var_threshold: float, shadows: bool,
                    shadow_threshold: float, mixed_pixels: bool, var_min: float, upsample: bool = False) -> NDArray[np.uint8]:
    """mask (h, w) 0/255 with its boundary decided again from image (h, w, c), mean (h, w, c), variance (h, w);
    variance None: mean (h, w, c + 1), each pixel's variance after its mean; upsample: mask (h/2, w/2),
    repeated over 2 x 2 blocks first."""

@final
class Mog2:
    """One camera's MOG2 background model for (h, w, c) uint8 images (rust/src/segment/mog2.rs);
    masks (h, w) uint8: 0 background, 127 shadow, 255 foreground."""

    def __new__(cls, height: int, width: int, channels: int, n_mixtures: int = 5, history: int = 500,
                var_threshold: float = 16.0, shadows: bool = True, shadow_threshold: float = 0.5) -> Mog2: ...
    def learn(self, image: NDArray[np.uint8], learning_rate: float = ...) -> NDArray[np.uint8]:
        """Learn one frame (negative rate, the default -1, = automatic); its mask before the update."""
    def classify(self, image: NDArray[np.uint8]) -> NDArray[np.uint8]:
        """The mask of image against the model, which is left unchanged."""
    def foreground(self, image: NDArray[np.uint8], halve: bool = False) -> NDArray[np.uint8]:
        """255 where classify says foreground, else 0; halve: image (2h, 2w, c), 2 x 2 area-averaged first."""
    @property
    def shape(self) -> tuple[int, int, int]: ...
    @property
    def frames(self) -> int: ...

@final
class MaskScorer:
    """One frame's masks, one per camera, to score the body model's silhouette against
    (rust/src/silhouette.rs): K (V, 3, 3), dist (V, 5), rotations (V, 3, 3), translations (V, 3) mm,
    scales (V,) mask pixels per image pixel, masks: V arrays (h, w) uint8, non-zero = in."""

    def __new__(cls, k: _F, dist: _F, rotations: _F, translations: _F, scales: _F,
                masks: list[NDArray[np.uint8]]) -> MaskScorer: ...
    def iou(self, poses: _F, body: _F, threads: int = 1, base: _F | None = None) -> _F:
        """IoU (P, V) of the model at poses (P, 25) with body (39,) against each mask (NaN: both empty);
        base (25,): a pose most of them share parts with, its parts drawn once (the same numbers)."""
    def silhouette(self, pose: _F, body: _F, view: int) -> NDArray[np.uint8]:
        """The model's silhouette at pose (25,) in view `view`: (h, w) uint8, 0 or 255."""
    @property
    def shapes(self) -> list[tuple[int, int]]: ...
    @property
    def areas(self) -> list[int]: ...
