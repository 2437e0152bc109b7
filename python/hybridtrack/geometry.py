"""Nearest points on the body model and the distance term D / likelihood (Eqs 29-31).

All the work happens in the Rust core with the GIL released; this module checks inputs and
names the results.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from . import _core
from ._validate import as_float_array, as_threads
from .body import N_DOF, BodyDimensions
from .errors import InputDataError


@dataclass(frozen=True)
class LikelihoodConfig:
    """Parameters of D (Eqs 30-31) and the likelihood (Eq 29).

    ``epsilon``: normal modulation ``m_d = 1 - epsilon * cos(n_p, n_p')``, in [0, 1).
    ``truncation``: the truncated quadratic ``rho(u^2) = min(u^2, truncation^2)``, in mm; a
    scene point farther than this from the model (after modulation) counts as an outlier.
    ``sigma``: ``p(I | x) ~ exp(-D / sigma^2)``, in mm.
    """

    epsilon: float = 0.5
    truncation: float = 50.0
    sigma: float = 10.0

    def __post_init__(self) -> None:
        if not (0.0 <= self.epsilon < 1.0):
            raise InputDataError(f"LikelihoodConfig.epsilon must lie in [0, 1), got {self.epsilon}")
        if not (np.isfinite(self.truncation) and self.truncation > 0):
            raise InputDataError(f"LikelihoodConfig.truncation must be a positive distance in mm, got {self.truncation}")
        if not (np.isfinite(self.sigma) and self.sigma > 0):
            raise InputDataError(f"LikelihoodConfig.sigma must be positive, got {self.sigma}")


class NearestPoints(NamedTuple):
    """For each of ``S`` scene points: ``points (S, 3)`` nearest model point, ``normals (S, 3)``
    unit model normal there, ``part (S,)`` the part index, ``distance (S,)`` in mm and
    ``inside (S,)`` whether the scene point lies inside that part."""

    points: np.ndarray
    normals: np.ndarray
    part: np.ndarray
    distance: np.ndarray
    inside: np.ndarray


def _pose(pose) -> np.ndarray:
    return as_float_array(pose, "pose", (N_DOF,))


def _poses(poses) -> np.ndarray:
    p = np.asarray(poses)
    return as_float_array(p.reshape(1, -1) if p.ndim == 1 else p, "poses", (-1, N_DOF))


def _scene(points, normals=None):
    pts = as_float_array(points, "points", (-1, 3))
    if normals is None:
        return pts, None
    nrm = as_float_array(normals, "normals", (-1, 3))
    if nrm.shape != pts.shape:
        raise InputDataError(f"normals: shape {nrm.shape} does not match points {pts.shape}")
    lengths = np.linalg.norm(nrm, axis=1)
    if np.any(lengths < 1e-12):
        raise InputDataError(f"normals: normal {int(np.argmin(lengths))} has zero length")
    return pts, nrm


def nearest_points(pose, points, body: BodyDimensions | None = None) -> NearestPoints:
    """Nearest point on the model surface, at ``pose: (25,)``, for each of ``points: (S, 3)``."""
    body = body or BodyDimensions()
    pts, _ = _scene(points)
    return NearestPoints(*_core.nearest_points(_pose(pose), body.to_array(), pts))


def distance_term(poses, points, normals, body: BodyDimensions | None = None,
                  config: LikelihoodConfig | None = None, threads: int = 0) -> np.ndarray | float:
    """D (Eq 30) of ``poses: (25,)`` or ``(N, 25)`` against ``points, normals: (S, 3)``.

    Returns a float for one pose, ``(N,)`` for many. Identical for any ``threads``.
    """
    body = body or BodyDimensions()
    config = config or LikelihoodConfig()
    single = np.asarray(poses).ndim == 1
    pts, nrm = _scene(points, normals)
    d = _core.distance_terms(_poses(poses), body.to_array(), pts, nrm, config.epsilon, config.truncation,
                             config.sigma, as_threads(threads))
    return float(d[0]) if single else d


def log_likelihood(d, config: LikelihoodConfig | None = None):
    """Eq 29 up to its constant: ``log p(I | x) = -D / sigma^2``."""
    config = config or LikelihoodConfig()
    return -np.asarray(d) / config.sigma**2


__all__ = ["LikelihoodConfig", "NearestPoints", "nearest_points", "distance_term", "log_likelihood"]
