"""Slow NumPy twins of the rounded body model's primitives (``rust/src/nearest/round_cone.rs``,
``tapered_slab.rs``, ``ellipsoid.rs``), for parity tests and benchmarks only.

Each returns, for query points ``p (S, 3)`` in the primitive's local frame, ``(point (S, 3),
normal (S, 3), distance (S,), inside (S,))``: the nearest surface point, the outward unit normal
there, the unsigned distance and whether the query lies inside the solid. Where there is one,
they take another route than the Rust code: the round cone as the nearest of its three boundary
pieces (two sphere arcs and the tangent segment, Rust classifies the query by its coordinate
along the tangent), the ellipsoid by bisection on the Lagrange multiplier (Rust: Newton on a
transformed function, with Eberly's case analysis on the coordinate planes).
"""

from __future__ import annotations

import numpy as np


def _unit_rows(v: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.where(n > 1e-12, v / np.where(n > 0, n, 1.0), fallback)


def _orthogonal(u: np.ndarray) -> np.ndarray:
    t = np.array([1.0, 0.0, 0.0]) if abs(u[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    v = t - u * (u @ t)
    return v / np.linalg.norm(v)


def project_round_cone(p, a, b, ra: float, rb: float):
    """The round cone (convex hull of the spheres ``(a, ra)`` and ``(b, rb)``)."""
    p = np.atleast_2d(np.asarray(p, dtype=np.float64))
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    ab = b - a
    length = float(np.linalg.norm(ab))
    if length <= abs(ra - rb):
        c, r = (a, ra) if ra >= rb else (b, rb)
        fallback = ab / length if length > 0 else np.array([0.0, 0.0, 1.0])
        n = _unit_rows(p - c, fallback)
        d = np.linalg.norm(p - c, axis=1)
        return c + r * n, n, np.abs(d - r), d < r
    u = ab / length
    h = (p - a) @ u
    q = (p - a) - h[:, None] * u
    rho = np.linalg.norm(q, axis=1)
    e = _unit_rows(q, _orthogonal(u))
    sin_t = (ra - rb) / length
    cos_t = np.sqrt(1.0 - sin_t**2)
    # In the half-plane (h, rho): the boundary's three pieces.
    c2 = np.stack([h, rho], axis=1)
    nrm = np.array([sin_t, cos_t])
    ta, tb = ra * nrm, np.array([length, 0.0]) + rb * nrm  # the tangent points
    cands = []
    for centre, r, tangent, beyond in ((np.zeros(2), ra, ta, -1.0), (np.array([length, 0.0]), rb, tb, 1.0)):
        # The arc from the tangent point round the end (directions past the tangent's along the axis).
        v = c2 - centre
        dist = np.linalg.norm(v, axis=1)
        dirs = v / np.maximum(dist, 1e-300)[:, None]
        d_dir = np.array([cos_t, -sin_t])
        on_arc = (beyond * (dirs @ d_dir) >= 0.0) & (dist > 1e-12)
        foot = np.where(on_arc[:, None], centre + r * dirs, tangent)
        cands.append(foot)
    seg = tb - ta
    s = np.clip(((c2 - ta) @ seg) / (seg @ seg), 0.0, 1.0)
    cands.append(ta + s[:, None] * seg)
    feet = np.stack(cands, axis=1)  # (S, 3 pieces, 2)
    d = np.linalg.norm(feet - c2[:, None, :], axis=2)
    best = np.argmin(d, axis=1)
    foot = feet[np.arange(len(p)), best]
    point = a + foot[:, :1] * u + foot[:, 1:] * e
    # Normals: radial on a sphere piece, the tangent's normal on the lateral piece.
    n2 = np.where((best == 2)[:, None], nrm,
                  np.where((best == 0)[:, None], foot, foot - [length, 0.0]) / np.where(best == 0, ra, rb)[:, None])
    normal = n2[:, :1] * u + n2[:, 1:] * e
    # Inside: in front of the tangent line's back side and within the spheres' slab.
    signed_lat = c2 @ nrm - ra
    s_coord = c2 @ np.array([cos_t, -sin_t])
    inside = np.where(s_coord < 0, np.linalg.norm(c2, axis=1) < ra,
                      np.where(s_coord > length * cos_t, np.linalg.norm(c2 - [length, 0.0], axis=1) < rb, signed_lat < 0))
    return point, normal, d[np.arange(len(p)), best], inside


def project_tapered_slab(p, z0: float, z1: float, w0: float, w1: float, cy: float, t: float, r: float):
    """The tapered slab: the core ``z0 <= z <= z1, |x| <= w(z), |y - cy| <= t`` swept by a
    ball of radius ``r``."""
    p = np.atleast_2d(np.asarray(p, dtype=np.float64))
    x, y, z = p.T
    corners = np.array([[w0, z0], [w1, z1], [-w1, z1], [-w0, z0]])
    xz = np.stack([x, z], axis=1)
    feet, signed, normals = [], [], []
    for i in range(4):
        A, B = corners[i], corners[(i + 1) % 4]
        D = B - A
        L2 = float(D @ D)
        # The top and bottom edges are horizontal: their normals stay defined at zero length.
        n = {1: np.array([0.0, 1.0]), 3: np.array([0.0, -1.0])}.get(i)
        if n is None:
            n = np.array([D[1], -D[0]]) / np.sqrt(L2)
        s = np.clip(((xz - A) @ D) / L2, 0.0, 1.0) if L2 > 0 else np.zeros(len(xz))
        feet.append(A + s[:, None] * D)
        signed.append((xz - A) @ n)
        normals.append(n)
    feet, signed = np.stack(feet, axis=1), np.stack(signed, axis=1)
    normals = np.array(normals)
    # Within rounding of an edge counts as on the trapezoid (as in Rust).
    in_plane = np.all(signed <= 1e-9 * (1.0 + np.abs(x) + np.abs(z))[:, None], axis=1)
    dfeet = np.linalg.norm(feet - xz[:, None, :], axis=2)
    k2 = feet[np.arange(len(p)), np.argmin(dfeet, axis=1)]
    k2 = np.where(in_plane[:, None], xz, k2)
    dy = y - cy
    core = np.stack([k2[:, 0], cy + np.clip(dy, -t, t), k2[:, 1]], axis=1)
    diff = p - core
    dd = np.linalg.norm(diff, axis=1)
    out_n = diff / np.where(dd > 0, dd, 1.0)[:, None]
    point = core + r * out_n
    distance = np.abs(dd - r)
    inside = dd < r
    normal = out_n
    # Inside the core: out through the nearest face (a y face or a trapezoid edge), then r on.
    in_core = in_plane & (np.abs(dy) <= t)
    if np.any(in_core):
        edge = np.argmax(signed, axis=1)  # the least negative: the nearest edge line
        edge_d = -signed[np.arange(len(p)), edge]
        to_face = t - np.abs(dy)
        use_y = to_face < edge_d
        side = np.where(dy >= 0, 1.0, -1.0)
        ny = np.stack([np.zeros_like(x), side, np.zeros_like(x)], axis=1)
        ne = np.stack([normals[edge, 0], np.zeros_like(x), normals[edge, 1]], axis=1)
        n_in = np.where(use_y[:, None], ny, ne)
        d_in = np.where(use_y, to_face, edge_d) + r
        p_in = p + n_in * d_in[:, None]
        point = np.where(in_core[:, None], p_in, point)
        normal = np.where(in_core[:, None], n_in, normal)
        distance = np.where(in_core, d_in, distance)
        inside = inside | in_core
    return point, normal, distance, inside


def project_ellipsoid(p, centre, radii, iterations: int = 200):
    """The ellipsoid ``sum ((x - c) / radii)^2 = 1``, by bisection on the Lagrange multiplier
    ``t`` of ``x_i = e_i^2 y_i / (t + e_i^2)`` (queries on a coordinate plane nudged off it by
    1e-9 mm, so that the limit gives the nearest point that leaves the plane)."""
    p = np.atleast_2d(np.asarray(p, dtype=np.float64))
    c = np.asarray(centre, dtype=np.float64)
    e = np.asarray(radii, dtype=np.float64)
    v = p - c
    sign = np.where(v >= 0, 1.0, -1.0)
    y = np.maximum(np.abs(v), 1e-9)
    e2 = e * e

    # In u = t + e_min^2 > 0 (so that the pole's neighbourhood keeps its precision), bisected in
    # log u: the root lies in [e_min y_min, |E y| + e_min^2] (F > 0 at the left end, < 0 at the right).
    k = int(np.argmin(e))
    shift = e2 - e2[k]

    def F(u):
        return (((e * y) / (u[:, None] + shift)) ** 2).sum(axis=1) - 1.0

    lo = np.log(0.5 * e[k] * y[:, k])
    hi = np.log(np.linalg.norm(e * y, axis=1) + e2[k])
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        pos = F(np.exp(mid)) > 0
        lo = np.where(pos, mid, lo)
        hi = np.where(pos, hi, mid)
    u = np.exp(0.5 * (lo + hi))
    x = sign * e2 * y / (u[:, None] + shift)
    point = c + x
    g = x / e2
    normal = g / np.linalg.norm(g, axis=1, keepdims=True)
    inside = ((v / e) ** 2).sum(axis=1) < 1.0
    return point, normal, np.linalg.norm(p - point, axis=1), inside


__all__ = ["project_round_cone", "project_tapered_slab", "project_ellipsoid"]
