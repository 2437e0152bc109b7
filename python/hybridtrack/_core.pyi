"""Type stub of the compiled core (rust/src/bindings.rs). Private: use the Python API."""

import numpy as np
from numpy.typing import NDArray

DOF_NAMES: list[str]
JOINT_NAMES: list[str]
PART_NAMES: list[str]
N_BODY_PARAMS: int
__version__: str

_F = NDArray[np.float64]
# (max_iter, tol, min_improvement, step, max_halvings, damping, plane_weight, solver, stiffness)
_RefineArgs = tuple[int, float, float, float, int, float, float, str, float]

def forward_kinematics_batch(poses: _F, body: _F) -> tuple[_F, _F]:
    """poses (N, 25), body (38,) -> transforms (N, 10, 4, 4), joints (N, 15, 3)."""

def nearest_points(pose: _F, body: _F, points: _F) -> tuple[_F, _F, NDArray[np.int64], _F, NDArray[np.bool_]]:
    """pose (25,), points (S, 3) -> points (S, 3), normals (S, 3), part (S,), distance (S,), inside (S,)."""

def distance_terms(poses: _F, body: _F, points: _F, normals: _F, epsilon: float, truncation: float, sigma: float,
                   threads: int = 0) -> _F:
    """poses (N, 25), points/normals (S, 3) -> D (N,) of Eq 30."""

def clamp_poses(poses: _F, lower: _F, upper: _F) -> _F:
    """poses (N, 25) clamped to [lower, upper] (Eq 41)."""

def default_body() -> _F:
    """The default body's (38,) parameter array."""

def refine_poses(poses: _F, body: _F, points: _F, normals: _F, lower: _F, upper: _F, epsilon: float,
                 truncation: float, config: _RefineArgs, threads: int = 0) -> tuple[_F, _F, NDArray[np.int64]]:
    """poses (N, 25) -> refined poses (N, 25), D (N,), iterations (N,)."""

def refine_step(pose: _F, body: _F, points: _F, normals: _F, lower: _F, upper: _F, epsilon: float, truncation: float,
                config: _RefineArgs) -> _F:
    """One refinement iteration of pose (25,), without the line search (parity tests)."""

def hull_intervals(origin: _F, directions: _F, rotations: _F, translations: _F, vertices: _F,
                   next: NDArray[np.int64], offsets: NDArray[np.int64], complement: NDArray[np.bool_], need: int,
                   threads: int = 1) -> tuple[_F, _F]:
    """origin (3,), directions (P, 3); V cones: rotations (V, 3, 3), translations (V, 3), vertices (M, 2)
    (normalised), next (M,), offsets (V + 1,), complement (V,) -> first interval t0, t1 (P,) in >= need cones."""
