"""Slow, obviously-correct NumPy twins of the Rust kernels, for parity tests and benchmarks only.

Each function recomputes from the conventions in :mod:`hybridtrack.body` by a different route
than the Rust code where one exists: the torso's ellipse by a dense search over the ellipse
angle refined by Newton's method on the angle (Rust uses Eberly's root finder on the normal's
parameter), one refinement iteration from an explicit per-point 3 x 25 Jacobian (Rust sums
per-part moments), Euler angles back through scipy. The visual hull's ray/cone intervals
(``hull_*``) are the vectorised NumPy form of rust/src/hull.rs (also ``HullConfig(backend="numpy")``).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from ._arrays import cross_rows as _cross
from .body import N_DOF, N_PARTS, PART_DOF_SLICE, PART_PARENT, BodyDimensions, JointLimits

_DOWN = (False, True, True, True, True, True, True, True, True, False)  # limbs hang along -z


def _rx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def _joint_rotation(x, part):
    start, count = PART_DOF_SLICE[part]
    if count == 1:
        return _rx(x[start])
    return _rz(x[start + 2]) @ _ry(x[start + 1]) @ _rx(x[start])


def _offset(body: BodyDimensions, part: int) -> np.ndarray:
    named = {1: body.r_shoulder, 3: body.l_shoulder, 5: body.r_hip, 7: body.l_hip, 9: body.neck}
    if part in named:
        return np.asarray(named[part], dtype=float)
    parent = PART_PARENT[part]
    return np.array([0.0, 0.0, -body.lengths[parent] if _DOWN[parent] else body.lengths[parent]])


def forward_kinematics(x, body: BodyDimensions):
    """``(R (10, 3, 3), t (10, 3), joints (15, 3))`` of one pose ``x: (25,)``."""
    x = np.asarray(x, dtype=float)
    R = np.zeros((N_PARTS, 3, 3))
    t = np.zeros((N_PARTS, 3))
    R[0], t[0] = _joint_rotation(x, 0), x[:3]
    for p in range(1, N_PARTS):
        q = PART_PARENT[p]
        R[p] = R[q] @ _joint_rotation(x, p)
        t[p] = R[q] @ _offset(body, p) + t[q]

    def end(p):
        return R[p] @ np.array([0.0, 0.0, -body.lengths[p] if _DOWN[p] else body.lengths[p]]) + t[p]

    joints = np.array([t[0], end(0), end(9), t[1], t[2], end(2), t[3], t[4], end(4), t[5], t[6], end(6),
                       t[7], t[8], end(8)])
    return R, t, joints


def _ellipse_nearest(a, b, x, y, samples=720, newton=12):
    """Nearest point on the ellipse ``(a cos th, b sin th)`` to each ``(x, y)``: the best of
    ``samples`` angles, then Newton's method on ``d/dth |q(th) - p|^2 = 0``."""
    th = np.linspace(0, 2 * np.pi, samples, endpoint=False)
    d2 = (a * np.cos(th)[None] - x[:, None]) ** 2 + (b * np.sin(th)[None] - y[:, None]) ** 2
    t = th[np.argmin(d2, axis=1)]
    for _ in range(newton):
        s, c = np.sin(t), np.cos(t)
        g = (b * b - a * a) * s * c + a * x * s - b * y * c
        gp = (b * b - a * a) * (c * c - s * s) + a * x * c + b * y * s
        step = np.where(gp > 0, -g / np.where(gp > 0, gp, 1.0), 0.0)
        t = t + np.clip(step, -np.pi / samples, np.pi / samples)
    return a * np.cos(t), b * np.sin(t)


def _project_cylinder(p, length, radius, down):
    """Local-frame projection onto a flat-capped cylinder along -z (down) or +z from 0 to length.
    Returns (point, normal, distance, inside), vectorised over ``p: (S, 3)``."""
    sign = -1.0 if down else 1.0
    h = sign * p[:, 2]
    rho = np.hypot(p[:, 0], p[:, 1])
    safe = np.where(rho > 0, rho, 1.0)
    radial = np.stack([np.where(rho > 0, p[:, 0] / safe, 1.0), np.where(rho > 0, p[:, 1] / safe, 0.0), np.zeros_like(rho)], 1)
    inside = (h >= 0) & (h <= length) & (rho <= radius)
    # Outside: clamp the height and the radius.
    hc = np.clip(h, 0, length)
    rc = np.minimum(rho, radius)
    q_out = np.stack([radial[:, 0] * rc, radial[:, 1] * rc, sign * hc], 1)
    q_out[rho <= radius, :2] = p[rho <= radius, :2]
    # Inside: the nearest of the lateral face and the two caps.
    to_lat, to_base, to_far = radius - rho, h, length - h
    lat = to_lat <= np.minimum(to_base, to_far)
    far = ~lat & (to_far < to_base)
    q_in = p.copy()
    q_in[lat, :2] = radial[lat, :2] * radius
    q_in[~lat, 2] = np.where(far[~lat], sign * length, 0.0)
    n_in = np.where(lat[:, None], radial, np.where(far[:, None], [0, 0, sign], [0, 0, -sign]))
    q = np.where(inside[:, None], q_in, q_out)
    diff = p - q
    dist = np.linalg.norm(diff, axis=1)
    use_diff = ~inside & (dist > 1e-9 * (1 + radius))
    n = np.where(use_diff[:, None], diff / np.where(dist > 0, dist, 1.0)[:, None], n_in)
    return q, n, dist, inside


def _project_torso(p, length, a, b):
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    qx, qy = _ellipse_nearest(a, b, x, y)
    g = np.stack([qx / a**2, qy / b**2, np.zeros_like(qx)], 1)
    n_lat = g / np.linalg.norm(g, axis=1)[:, None]
    in_ell = (x / a) ** 2 + (y / b) ** 2 <= 1.0
    in_h = (z >= 0) & (z <= length)
    inside = in_ell & in_h
    d_lat = np.hypot(qx - x, qy - y)
    lat = d_lat <= np.minimum(z, length - z)
    base = ~lat & (z <= length - z)
    q = np.stack([qx, qy, np.clip(z, 0, length)], 1)
    q[in_ell & ~in_h, :2] = p[in_ell & ~in_h, :2]
    q_in = np.where(lat[:, None], np.stack([qx, qy, z], 1),
                    np.stack([x, y, np.where(base, 0.0, length)], 1))
    q = np.where(inside[:, None], q_in, q)
    n_cap = np.where((z > length)[:, None], [0, 0, 1.0], [0, 0, -1.0])
    n_in = np.where(lat[:, None], n_lat, np.where(base[:, None], [0, 0, -1.0], [0, 0, 1.0]))
    diff = p - q
    dist = np.linalg.norm(diff, axis=1)
    n_out = np.where((dist > 1e-9 * (1 + a))[:, None], diff / np.where(dist > 0, dist, 1.0)[:, None], n_lat)
    n = np.where(inside[:, None], n_in, np.where((in_ell & ~in_h)[:, None], n_cap, n_out))
    return q, n, dist, inside


def project_parts(x, points, body: BodyDimensions):
    """Every scene point projected on every part: ``(points (10, S, 3), normals (10, S, 3),
    distance (10, S), inside (10, S))`` in world coordinates."""
    R, t, _ = forward_kinematics(x, body)
    pts = np.asarray(points, dtype=float)
    S = len(pts)
    Q = np.zeros((N_PARTS, S, 3))
    N = np.zeros((N_PARTS, S, 3))
    D = np.zeros((N_PARTS, S))
    I = np.zeros((N_PARTS, S), dtype=bool)
    for k in range(N_PARTS):
        local = (pts - t[k]) @ R[k]
        if k == 0:
            q, n, d, inside = _project_torso(local, body.lengths[0], body.radii[0], body.torso_radius_y)
        else:
            q, n, d, inside = _project_cylinder(local, body.surface_length(k), body.radii[k], _DOWN[k])
        Q[k], N[k], D[k], I[k] = q @ R[k].T + t[k], n @ R[k].T, d, inside
    return Q, N, D, I


def nearest_points(x, points, body: BodyDimensions):
    """``(points (S, 3), normals (S, 3), part (S,), distance (S,), inside (S,))``: for each scene
    point the nearest point over all ten parts (ties to the lower part index)."""
    Q, N, D, I = project_parts(x, points, body)
    S = D.shape[1]
    part = np.argmin(D, axis=0)
    idx = np.arange(S)
    return Q[part, idx], N[part, idx], part, D[part, idx], I[part, idx]


def distance_term(x, points, normals, body: BodyDimensions, epsilon=0.5, truncation=50.0) -> float:
    """D of Eqs. 30-31 for one pose."""
    nrm = np.asarray(normals, dtype=float)
    nrm = nrm / np.linalg.norm(nrm, axis=1)[:, None]
    _, n_model, _, dist, _ = nearest_points(x, points, body)
    m_d = 1.0 - epsilon * np.sum(nrm * n_model, axis=1)
    return float(np.mean(np.minimum((m_d * dist) ** 2, truncation**2)))


def _skew(v):
    z = np.zeros(len(v))
    return np.stack([np.stack([z, -v[:, 2], v[:, 1]], 1), np.stack([v[:, 2], z, -v[:, 0]], 1),
                     np.stack([-v[:, 1], v[:, 0], z], 1)], 1)


def _euler_near(Rm, near):
    a, b, c = Rotation.from_matrix(Rm).as_euler("xyz")
    best = None
    for cand in ((a, b, c), (a + np.pi, np.pi - b, c + np.pi)):
        s = np.array([v + 2 * np.pi * np.round((n - v) / (2 * np.pi)) for v, n in zip(cand, near)])
        e = np.sum((s - near) ** 2)
        if best is None or e < best[1]:
            best = (s, e)
    return best[0]


def refine_step(x, points, normals, body: BodyDimensions, limits: JointLimits, epsilon=0.5, truncation=50.0,
                step=1.0, damping=0.01, plane_weight=0.99, solver="gauss_newton") -> np.ndarray:
    """One force/moment iteration (Eqs. 32-41) of ``x: (25,)`` without the line search, from an
    explicit Jacobian: the twin of ``hybridtrack.refine.refine_step``. (``epsilon`` only enters
    D, i.e. the line search, so it does not change this step.)"""
    lo, hi = limits.lower_array, limits.upper_array
    x = np.clip(np.asarray(x, dtype=float), lo, hi)
    pts = np.asarray(points, dtype=float)
    nrm = np.asarray(normals, dtype=float)
    nrm = nrm / np.linalg.norm(nrm, axis=1)[:, None]
    R, t, _ = forward_kinematics(x, body)
    q, n_m, part, dist, _ = nearest_points(x, pts, body)
    # Eq. 32: F = rho(m_F |p p'|) a with m_F = cos(n_p, n_p'), zero beyond the truncation.
    m_f = np.sum(nrm * n_m, axis=1)
    keep = (m_f > 0) & (m_f * dist <= truncation)
    w, r, q, n_m, part = m_f[keep], (pts - q)[keep], q[keep], n_m[keep], part[keep]
    if w.sum() <= 0:
        return x
    S = len(w)
    J = np.zeros((S, 3, N_DOF))
    J[:, :, :3] = np.eye(3)
    for j in range(N_PARTS):
        # Points on j or any descendant of j.
        sel = np.array([_is_ancestor(j, k) for k in part], dtype=bool)
        if not sel.any():
            continue
        lever = q[sel] - t[j]
        start, count = PART_DOF_SLICE[j]
        if count == 3:
            J[sel, :, start:start + 3] = -_skew(lever)  # d p' / d omega = omega x L
        else:
            J[sel, :, start] = np.cross(R[j][:, 0][None], lever)
    # Gradient = summed forces and moments (Eqs. 38-40); H blends point-to-point and -plane.
    g = np.einsum("s,sik,si->k", w, J, r)
    JtJ = np.einsum("s,sik,sil->kl", w, J, J)
    Jn = np.einsum("sik,si->sk", J, n_m)
    H = (1 - plane_weight) * JtJ + plane_weight * np.einsum("s,sk,sl->kl", w, Jn, Jn)
    A = H.copy()
    if solver == "jacobi":
        block = np.array([next(jj for jj in range(N_PARTS) if PART_DOF_SLICE[jj][0] <= c < sum(PART_DOF_SLICE[jj])) if c >= 3 else 0
                          for c in range(N_DOF)])
        A[block[:, None] != block[None, :]] = 0.0
    d = np.diag(H)
    A[np.diag_indices(N_DOF)] = np.where(d > 0, np.diag(A) + (damping + 1e-9) * d, 1.0)
    delta = step * np.linalg.solve(A, g)
    out = x.copy()
    out[:3] += delta[:3]
    for j in range(N_PARTS):
        start, count = PART_DOF_SLICE[j]
        if count == 1:
            out[start] += delta[start]
            continue
        R_parent = np.eye(3) if PART_PARENT[j] < 0 else R[PART_PARENT[j]]
        omega_local = R_parent.T @ delta[start:start + 3]
        Rn = Rotation.from_rotvec(omega_local).as_matrix() @ _joint_rotation(x, j)
        out[start:start + 3] = _euler_near(Rn, x[start:start + 3])
    # Eq. 41
    return np.clip(out, lo, hi)


def _is_ancestor(j, k):
    while k >= 0:
        if k == j:
            return True
        k = PART_PARENT[k]
    return False


def sample_surface(x, body: BodyDimensions, count: int, rng: np.random.Generator, noise: float = 0.0,
                   outliers: float = 0.0, box=((-1000, 1000), (-1000, 1000), (0, 2000))):
    """``count`` points with unit outward normals sampled uniformly by area on the model's
    surface at pose ``x`` (lateral faces and caps), with Gaussian ``noise`` (mm, per axis) and a
    fraction ``outliers`` replaced by uniform points in ``box`` with random normals."""
    R, t, _ = forward_kinematics(x, body)
    semi = [(body.radii[0], body.torso_radius_y)] + [(body.radii[k], body.radii[k]) for k in range(1, N_PARTS)]
    lateral = np.array([np.pi * (a + b) * body.surface_length(k) for k, (a, b) in enumerate(semi)])  # approximate for the ellipse
    caps = np.array([2 * np.pi * a * b for a, b in semi])
    prob = (lateral + caps) / np.sum(lateral + caps)
    parts = rng.choice(N_PARTS, size=count, p=prob)
    pts = np.zeros((count, 3))
    nrm = np.zeros((count, 3))
    for k in range(N_PARTS):
        sel = np.flatnonzero(parts == k)
        m = len(sel)
        if m == 0:
            continue
        a, b = semi[k]
        L = body.surface_length(k)
        sign = -1.0 if _DOWN[k] else 1.0
        th = rng.uniform(0, 2 * np.pi, m)
        on_lat = rng.uniform(0, lateral[k] + caps[k], m) < lateral[k]
        h = rng.uniform(0, L, m)
        rad = np.sqrt(rng.uniform(0, 1, m))
        far = rng.uniform(0, 1, m) < 0.5
        local = np.where(on_lat[:, None], np.stack([a * np.cos(th), b * np.sin(th), sign * h], 1),
                         np.stack([a * rad * np.cos(th), b * rad * np.sin(th), np.where(far, sign * L, 0.0)], 1))
        n_lat = np.stack([np.cos(th) / a, np.sin(th) / b, np.zeros(m)], 1)
        n_lat /= np.linalg.norm(n_lat, axis=1)[:, None]
        n_cap = np.stack([np.zeros(m), np.zeros(m), np.where(far, sign, -sign)], 1)
        n_loc = np.where(on_lat[:, None], n_lat, n_cap)
        pts[sel] = local @ R[k].T + t[k]
        nrm[sel] = n_loc @ R[k].T
    pts += noise * rng.standard_normal(pts.shape)
    bad = rng.uniform(0, 1, count) < outliers
    nb = int(bad.sum())
    if nb:
        pts[bad] = np.stack([rng.uniform(lo, hi, nb) for lo, hi in box], 1)
        v = rng.standard_normal((nb, 3))
        nrm[bad] = v / np.linalg.norm(v, axis=1)[:, None]
    return pts, nrm


# --- The visual hull's ray/cone intervals (rust/src/hull.rs), in NumPy. The views are
# hybridtrack.hull's private _View objects (camera, polygon vertices W, successors nxt, ...).


def hull_inside_even_odd(point: np.ndarray, view) -> bool:
    """Whether the normalised image point (2,) is inside view's polygons (even-odd rule)."""
    a, b = view.W[:, :2], view.W[view.nxt, :2]
    straddle = (a[:, 1] > point[1]) != (b[:, 1] > point[1])
    with np.errstate(divide="ignore", invalid="ignore"):
        x_cross = a[:, 0] + (point[1] - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
    return bool(np.count_nonzero(straddle & (x_cross > point[0])) % 2)


def hull_crossings(origin_w: np.ndarray, dirs_w: np.ndarray, view):
    """Ray parameters where the rays ``origin_w + t dirs_w`` cross the boundary of view's cone,
    computed in camera ``j``'s frame (the readable form; :func:`hull_crossings_all` is the fast one).

    Returns (ray index (E,), t (E,), initial state (bool): the rays start inside the cone)."""
    cam = view.cam
    o = cam.R @ origin_w + cam.T  # ray origin in camera j's frame
    v = dirs_w @ cam.R.T  # (P, 3) directions in camera j's frame
    # The epipolar line of each ray, in undistorted normalised homogeneous coordinates.
    lines = np.cross(o[None, :], v)  # (P, 3)
    side = (lines @ np.ascontiguousarray(view.W.T)) >= 0.0  # (P, M)
    cross = side != side[:, view.nxt]
    ray, edge = np.nonzero(cross)
    n = view.edge_normals[edge]
    denom = np.einsum("ij,ij->i", n, v[ray])
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -(n @ o) / denom
    z = o[2] + t * v[ray, 2]
    ok = np.isfinite(t) & (t > 0.0) & (t < 1e7) & (z > 0.0)
    start_inside = bool(o[2] > 0.0 and hull_inside_even_odd(o[:2] / o[2], view))
    return ray[ok], t[ok], start_inside


def _wrap_pi(a: np.ndarray) -> np.ndarray:
    """Angles to (-pi, pi]."""
    return np.pi - np.mod(np.pi - a, 2.0 * np.pi)


def hull_crossings_all(origin_w: np.ndarray, dirs_w: np.ndarray, targets: list):
    """:func:`hull_crossings` for several target views, by an angular sweep instead of testing every
    (ray, edge) pair.

    In world axes, with ``dC = C_i - C_j``, ``d`` a ray's direction and ``u`` a vertex's viewing
    direction from camera ``j``, the side of the vertex with respect to the ray's epipolar line is
    ``(o x v) . w = det[dC, d, u] = d . g`` with ``g = u x dC``. Both ``g`` and the part of ``d``
    that matters lie in the plane orthogonal to ``dC``; with angles ``theta`` (of ``d``) and
    ``phi`` (of ``g``) in that plane the side is the sign of ``cos(theta - phi)``. An edge with end
    angles ``a, b`` therefore separates exactly the rays whose ``theta mod pi`` lies in an arc of
    length ``|b - a|`` starting at ``a + pi/2`` (mod pi): the rays, sorted by angle, give each
    edge's crossing rays by two binary searches. The crossing parameter is
    ``t = -(N . dC) / (N . d)``, ``N`` the edge's plane normal. Returns (ray (E,), t (E,),
    target slot (E,), start_inside (V,)); the same crossings as :func:`hull_crossings`, up to ties.
    """
    V, P = len(targets), len(dirs_w)
    start_inside = np.zeros(V, dtype=bool)
    centers = np.array([v.cam.center for v in targets])
    dC = origin_w - centers  # (V, 3)
    axes = np.array([v.cam.R[2] for v in targets])  # (V, 3) optical axes
    for k, v in enumerate(targets):
        o = v.cam.R @ origin_w + v.cam.T
        inside = bool(o[2] > 0.0 and hull_inside_even_odd(o[:2] / o[2], v))
        # A complement polygon (the image frame): the state is "outside the image", which is
        # also where the ray starts when it starts behind the camera (not seen either).
        start_inside[k] = (not inside) if v.complement else inside
    # A basis (e1, e2) of the plane orthogonal to each dC.
    c = dC / np.linalg.norm(dC, axis=1, keepdims=True)
    helper = np.where(np.abs(c[:, :1]) < 0.9, np.array([[1.0, 0.0, 0.0]]), np.array([[0.0, 1.0, 0.0]]))
    e1 = _cross(c, helper)
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    e2 = _cross(c, e1)
    # All target views' vertices and edges stacked; `slot` says whose they are.
    sizes = [len(v.W) for v in targets]
    offsets = np.cumsum([0] + sizes[:-1])
    slot = np.repeat(np.arange(V), sizes)
    U = np.concatenate([v.U_world for v in targets])
    Nw = np.concatenate([v.N_world for v in targets])
    nxt = np.concatenate([v.nxt + o for v, o in zip(targets, offsets)])
    g = _cross(U, dC[slot])
    phi = np.arctan2(np.sum(g * e2[slot], axis=1), np.sum(g * e1[slot], axis=1))  # (M,)
    # Ray line angles mod pi per target, sorted within each target by the key slot * 4 + psi.
    psi = np.mod(np.arctan2(dirs_w @ e2.T, dirs_w @ e1.T), np.pi)  # (P, V)
    keys = (np.arange(V)[None, :] * 4.0 + psi).T.ravel()  # index k * P + p
    order = np.argsort(keys)
    keys_s = keys[order]
    delta = _wrap_pi(phi[nxt] - phi)
    lo = np.mod(phi + 0.5 * np.pi + np.minimum(delta, 0.0), np.pi)
    hi = lo + np.abs(delta)
    base = slot * 4.0
    # Arc [lo, min(hi, pi)) and, when it wraps, [0, hi - pi), within the edge's own target.
    i0 = np.searchsorted(keys_s, base + lo)
    i1 = np.searchsorted(keys_s, base + np.minimum(hi, np.pi))
    j0 = np.searchsorted(keys_s, base)
    j1 = np.searchsorted(keys_s, base + np.maximum(hi - np.pi, 0.0))
    starts = np.concatenate([i0, j0])
    counts = np.concatenate([i1 - i0, j1 - j0])
    total = int(counts.sum())
    if total == 0:
        empty = np.zeros(0, dtype=np.int64)
        return empty, np.zeros(0), empty, start_inside
    edges = np.arange(len(phi))
    first = np.cumsum(counts) - counts
    pos = np.repeat(starts - first, counts) + np.arange(total)
    ray = order[pos] % P
    edge = np.repeat(np.concatenate([edges, edges]), counts)
    sl = slot[edge]
    # Per-edge and per-(ray, target) scalars first, so that only scalars are gathered per crossing.
    h = np.sum(Nw * dC[slot], axis=1)  # (M,) N . dC
    z0 = np.sum(dC * axes, axis=1)  # (V,) depth of camera i's centre in camera j
    dz = dirs_w @ axes.T  # (P, V) depth rate along each ray
    d = dirs_w[ray]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -h[edge] / np.sum(Nw[edge] * d, axis=1)
    z = z0[sl] + t * dz[ray, sl]  # depth in camera j
    ok = np.isfinite(t) & (t > 0.0) & (t < 1e7) & (z > 0.0)
    return ray[ok], t[ok], sl[ok], start_inside


def hull_first_intervals(n_rays: int, ray: np.ndarray, t: np.ndarray, view: np.ndarray, start_inside: np.ndarray, need: int):
    """Sweep: for each ray, the first interval of t in at least ``need`` cones.

    Crossings ``ray, t, view (E,)`` with ``view`` in ``range(V)``; ``start_inside (V,)``: whether
    the rays start (t = 0+) inside each view's cone. Returns (t0, t1) (n_rays,), NaN where no
    closed interval survives."""
    n_groups = len(start_inside)
    base = int(np.count_nonzero(start_inside))
    t0 = np.full(n_rays, np.nan)
    t1 = np.full(n_rays, np.nan)
    if len(ray) == 0:
        return t0, t1
    init = start_inside[view].astype(np.int64)
    # One sort by (ray, t); t < 1e7 mm, so ray * 1e8 + t keeps the rays apart.
    order = np.argsort(ray * 1e8 + t, kind="stable")
    ray, t, view, init = ray[order], t[order], view[order], init[order]
    E = len(ray)
    ray_start = np.r_[0, np.flatnonzero(np.diff(ray)) + 1]
    group_len = np.diff(np.r_[ray_start, E])
    # Within each (ray, view), crossings alternate enter/leave from the initial state: the rank
    # of a crossing among its ray's crossings of the same view, from running counts per view.
    seen = np.zeros((E + 1, n_groups), dtype=np.int32)
    seen[np.arange(1, E + 1), view] = 1
    seen = np.cumsum(seen, axis=0)  # seen[e + 1, g]: crossings of view g among events 0..e
    first_of_ray = np.repeat(ray_start, group_len)
    rank = seen[np.arange(1, E + 1), view] - seen[first_of_ray, view] - 1
    delta = np.where((init + rank) % 2 == 0, 1, -1)
    # Across views: count the cones the ray is in, in order of t.
    csum = np.cumsum(delta)
    before_group = np.repeat(np.r_[0, csum[ray_start[1:] - 1]], group_len)
    count_after = base + csum - before_group
    count_before = count_after - delta
    enters = (count_before < need) & (count_after >= need)
    leaves = (count_before >= need) & (count_after < need)
    # First enter of each ray (rays that start inside all cones start at t = 0).
    # (Events are sorted by ray, so a ray's first event of a kind is where the ray changes.)
    ie = np.flatnonzero(enters)
    ie = ie[np.r_[True, np.diff(ray[ie]) != 0]] if len(ie) else ie
    t0[ray[ie]] = t[ie]
    if base >= need:
        t0[:] = 0.0
    # First leave after that enter: leaves of a ray come after its first enter unless the ray
    # started inside, in which case the first leave closes the interval starting at 0.
    il = np.flatnonzero(leaves)
    il = il[np.r_[True, np.diff(ray[il]) != 0]] if len(il) else il
    t1[ray[il]] = t[il]
    bad = ~(t1 >= t0)
    t0[bad] = np.nan
    t1[bad] = np.nan
    return t0, t1
