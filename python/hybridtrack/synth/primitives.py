"""The renderer's surface primitives (round cones and ellipsoids), their materials and bounding
boxes."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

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


def _prim_box(p: Primitive) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned bounding box (lo, hi) of a primitive in the world."""
    if isinstance(p, RoundCone):
        lo = np.minimum(p.a - p.ra, p.b - p.rb)
        hi = np.maximum(p.a + p.ra, p.b + p.rb)
        return lo, hi
    half = np.sqrt(((p.axes * p.radii[None, :]) ** 2).sum(axis=1))
    return p.centre - half, p.centre + half
