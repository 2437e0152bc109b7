"""Nearest points on the body model and the distance term D / likelihood (Eqs. 29-31).

All the work happens in the Rust core with the GIL released; this module checks inputs and
names the results.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from . import _core
from ._validate import as_float_array, as_scene as _scene, as_threads
from .body import N_DOF, BodyDimensions
from .errors import InputDataError


@dataclass(frozen=True)
class LikelihoodConfig:
    """Parameters of D (Eqs. 30-31) and the likelihood (Eq. 29).

    ``epsilon``: normal modulation ``m_d = 1 - epsilon * cos(n_p, n_p')``, in [0, 1).
    ``truncation``: the truncated quadratic ``rho(u^2) = min(u^2, truncation^2)``, in mm; a
    scene point farther than this from the model (after modulation) counts as an outlier.
    ``sigma``: ``p(I | x) ~ exp(-D / sigma^2)``, in mm.
    """

    epsilon: float = _core.LikelihoodConfig().epsilon
    truncation: float = _core.LikelihoodConfig().truncation
    sigma: float = _core.LikelihoodConfig().sigma

    def __post_init__(self) -> None:
        if not (0.0 <= self.epsilon < 1.0):
            raise InputDataError(f"LikelihoodConfig.epsilon must lie in [0, 1), got {self.epsilon}")
        if not (np.isfinite(self.truncation) and self.truncation > 0):
            raise InputDataError(f"LikelihoodConfig.truncation must be a positive distance in mm, got {self.truncation}")
        if not (np.isfinite(self.sigma) and self.sigma > 0):
            raise InputDataError(f"LikelihoodConfig.sigma must be positive, got {self.sigma}")

    def _as_core(self) -> _core.LikelihoodConfig:
        """The settings as the Rust core takes them (defaults defined there)."""
        return _core.LikelihoodConfig(epsilon=float(self.epsilon), truncation=float(self.truncation), sigma=float(self.sigma))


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


def nearest_points(pose, points, body: BodyDimensions | None = None) -> NearestPoints:
    """Nearest point on the model surface, at ``pose: (25,)``, for each of ``points: (S, 3)``."""
    body = body or BodyDimensions()
    pts, _ = _scene(points)
    return NearestPoints(*_core.nearest_points(_pose(pose), body.to_array(), pts))


def distance_term(poses, points, normals, body: BodyDimensions | None = None,
                  config: LikelihoodConfig | None = None, threads: int = 0) -> np.ndarray | float:
    """D (Eq. 30) of ``poses: (25,)`` or ``(N, 25)`` against ``points, normals: (S, 3)``.

    Returns a float for one pose, ``(N,)`` for many. Identical for any ``threads``.
    """
    body = body or BodyDimensions()
    config = config or LikelihoodConfig()
    single = np.asarray(poses).ndim == 1
    if normals is None:
        raise InputDataError("normals: D needs the scene's normals (S, 3), got None")
    pts, nrm = _scene(points, normals)
    d = _core.distance_terms(_poses(poses), body.to_array(), pts, nrm, config._as_core(), as_threads(threads))
    return float(d[0]) if single else d


def log_likelihood(d, config: LikelihoodConfig | None = None):
    """Eq. 29 up to its constant: ``log p(I | x) = -D / sigma^2``."""
    config = config or LikelihoodConfig()
    return -np.asarray(d) / config.sigma**2


class SurfaceSample(NamedTuple):
    """Points on the model's surface: ``points (S, 3)``, outward unit ``normals (S, 3)`` and
    the ``part (S,)`` each lies on."""

    points: np.ndarray
    normals: np.ndarray
    part: np.ndarray


def _part_inside(p_local: np.ndarray, part: int, body: BodyDimensions, margin: float) -> np.ndarray:
    """Whether local points lie strictly inside ``part`` (shrunk by ``margin`` mm)."""
    length = body.surface_length(part)
    h = -p_local[:, 2] if part not in (0, 9) else p_local[:, 2]
    within = (h > margin) & (h < length - margin)
    if part == 0:
        a, b = body.radii[0] - margin, body.torso_radius_y - margin
        return within & ((p_local[:, 0] / a) ** 2 + (p_local[:, 1] / b) ** 2 < 1.0)
    return within & (np.hypot(p_local[:, 0], p_local[:, 1]) < body.radii[part] - margin)


def sample_surface(pose, n_points: int, body: BodyDimensions | None = None, rng=None,
                   visible_only: bool = True, margin: float = 1.0) -> SurfaceSample:
    """About ``n_points`` points spread uniformly (by area) over the model's surface at ``pose``.

    With ``visible_only`` the points buried inside another part (where parts overlap, e.g. the
    top of a thigh inside the torso) are dropped, as a visual hull would never see them, so
    slightly fewer than ``n_points`` may come back. For synthetic tests and initialisation.
    """
    from .body import N_PARTS, forward_kinematics

    body = body or BodyDimensions()
    rng = np.random.default_rng(rng)
    tf = forward_kinematics(_pose(pose), body).transforms
    areas, pieces = [], []
    for k in range(N_PARTS):
        length, r = body.surface_length(k), body.radii[k]
        ry = body.torso_radius_y if k == 0 else r
        # Ramanujan's perimeter of the ellipse (exact for a circle).
        h = ((r - ry) / (r + ry)) ** 2
        perimeter = np.pi * (r + ry) * (1 + 3 * h / (10 + np.sqrt(4 - 3 * h)))
        areas.append(perimeter * length + 2 * np.pi * r * ry)
    counts = rng.multinomial(n_points, np.asarray(areas) / np.sum(areas))
    for k, count in enumerate(counts):
        if count == 0:
            continue
        length, r = body.surface_length(k), body.radii[k]
        ry = body.torso_radius_y if k == 0 else r
        lateral_area = areas[k] - 2 * np.pi * r * ry
        on_lateral = rng.random(count) < lateral_area / areas[k]
        sign = 1.0 if k in (0, 9) else -1.0
        # Lateral face: uniform in height; the angle sampled by arc length (rejection on the
        # ellipse's speed) so the density is uniform in area.
        phi = rng.uniform(0, 2 * np.pi, count)
        if k == 0:
            speed = np.hypot(r * np.sin(phi), ry * np.cos(phi))
            keep = rng.random(count) * max(r, ry) <= speed
            while not np.all(keep):
                redo = ~keep
                phi[redo] = rng.uniform(0, 2 * np.pi, redo.sum())
                speed = np.hypot(r * np.sin(phi), ry * np.cos(phi))
                keep = rng.random(count) * max(r, ry) <= speed
        z = sign * rng.uniform(0, length, count)
        lat_p = np.stack([r * np.cos(phi), ry * np.sin(phi), z], axis=1)
        lat_n = np.stack([np.cos(phi) / r, np.sin(phi) / ry, np.zeros(count)], axis=1)
        lat_n /= np.linalg.norm(lat_n, axis=1, keepdims=True)
        # Caps: uniform on the (elliptic) disc.
        rho = np.sqrt(rng.random(count))
        far = rng.random(count) < 0.5
        cap_p = np.stack([r * rho * np.cos(phi), ry * rho * np.sin(phi), np.where(far, sign * length, 0.0)], axis=1)
        cap_n = np.zeros((count, 3))
        cap_n[:, 2] = np.where(far, sign, -sign)
        p_local = np.where(on_lateral[:, None], lat_p, cap_p)
        n_local = np.where(on_lateral[:, None], lat_n, cap_n)
        R, t = tf[k, :3, :3], tf[k, :3, 3]
        pieces.append((p_local @ R.T + t, n_local @ R.T, np.full(count, k)))
    points = np.concatenate([p[0] for p in pieces])
    normals = np.concatenate([p[1] for p in pieces])
    part = np.concatenate([p[2] for p in pieces])
    if visible_only:
        buried = np.zeros(len(points), bool)
        for k in range(N_PARTS):
            R, t = tf[k, :3, :3], tf[k, :3, 3]
            inside = _part_inside((points - t) @ R, k, body, margin)
            buried |= inside & (part != k)
        points, normals, part = points[~buried], normals[~buried], part[~buried]
    return SurfaceSample(points, normals, part)

__all__ = ["LikelihoodConfig", "NearestPoints", "SurfaceSample", "nearest_points", "distance_term", "log_likelihood", "sample_surface"]
