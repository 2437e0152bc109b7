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


# The rounded body model (rust/src/body/rounded.rs), rebuilt from its description: each part's
# primitives in its local frame, derived from the cylinder model's dimensions.
TAPER = {1: 0.8, 3: 0.8, 2: 0.65, 4: 0.65, 5: 0.72, 7: 0.72, 6: 0.6, 8: 0.6}
FOOT_FORWARD, FOOT_RADIUS = 1.7, 0.55
TORSO_ROUNDING, TORSO_WAIST = 0.7, 0.85
NECK_RADIUS, NECK_START = 0.55, 0.15


def rounded_parts(body) -> list[list[tuple]]:
    """Per part, its primitives as ``("round_cone", a, b, ra, rb)`` or ``("tapered_slab", z0, z1,
    w0, w1, cy, t, r)`` in the part's frame (``body``: a :class:`hybridtrack.body.BodyDimensions`)."""
    out = []
    for k in range(10):
        r = body.radii[k]
        L = body.lengths[k]
        if k == 0:
            rx, ry = body.radii[0], body.torso_radius_y
            rnd = max(min(TORSO_ROUNDING * ry, 0.9 * rx, 0.45 * L), 1e-3)
            z0, z1 = 0.5 * rnd, max(L - rnd, 0.5 * rnd + 1e-3)
            out.append([("tapered_slab", z0, z1, max(TORSO_WAIST * rx - rnd, 0.0), max(rx - rnd, 0.0), 0.0,
                         max(ry - rnd, 0.0), rnd)])
        elif k == 9:
            top = max(L - r, NECK_START * L + 1e-3)
            out.append([("round_cone", np.array([0, 0, NECK_START * L]), np.array([0, 0, top]), NECK_RADIUS * r, r)])
        elif k in (1, 3, 5, 7):
            out.append([("round_cone", np.zeros(3), np.array([0, 0, -L]), r, TAPER[k] * r)])
        else:
            rb = TAPER[k] * r
            end = body.surface_length(k)
            cone = ("round_cone", np.zeros(3), np.array([0, 0, -max(end - rb, 1e-3)]), r, rb)
            if k in (2, 4):
                out.append([cone])
            else:
                rf = min(FOOT_RADIUS * r, 0.5 * max(body.foot_height, 1.0))
                heel = np.array([0.0, 0.0, -(end - rf)])
                toe = np.array([0.0, FOOT_FORWARD * body.foot_height, -(end - rf)])
                out.append([cone, ("round_cone", heel, toe, rf, rf)])
    return out


def nearest_rounded(pose, points, body):
    """Nearest points of ``points (S, 3)`` (world) on the rounded body at ``pose``: the nearest
    part's nearest primitive, by brute force over every part. Returns ``(point, normal, part,
    distance)``."""
    from ._reference import forward_kinematics

    R, t, _ = forward_kinematics(np.asarray(pose, dtype=np.float64), body)
    p = np.atleast_2d(np.asarray(points, dtype=np.float64))
    best = (np.full(len(p), np.inf), np.zeros((len(p), 3)), np.zeros((len(p), 3)), np.zeros(len(p), int))
    for k, prims in enumerate(rounded_parts(body)):
        local = (p - t[k]) @ R[k]
        for prim in prims:
            fn = project_round_cone if prim[0] == "round_cone" else project_tapered_slab
            q, n, d, _ = fn(local, *prim[1:])
            better = d < best[0]
            best[0][better] = d[better]
            best[1][better] = (q @ R[k].T + t[k])[better]
            best[2][better] = (n @ R[k].T)[better]
            best[3][better] = k
    return best[1], best[2], best[3], best[0]
