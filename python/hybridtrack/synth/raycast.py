"""Ray casting: one function per primitive; rays from the point ``o (3,)`` along unit ``D (n, 3)``."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .primitives import Ellipsoid, Primitive, RoundCone  # noqa: F401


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
