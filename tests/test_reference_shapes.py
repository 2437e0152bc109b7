"""The rounded body model's primitives (NumPy twins of rust/src/nearest/round_cone.rs,
tapered_slab.rs, ellipsoid.rs): the geometric properties today's parts pass, by hypothesis."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from hybridtrack._reference_shapes import project_ellipsoid, project_round_cone, project_tapered_slab

coord = st.floats(-300.0, 300.0)
queries = st.lists(st.tuples(coord, coord, coord), min_size=1, max_size=24).map(np.array)


def round_cone_sdf(p, a, b, ra, rb, n=2001):
    """Outside: the distance to the union of the swept spheres (exact); inside: negative."""
    s = np.linspace(0.0, 1.0, n)
    c = a[None] + s[:, None] * (b - a)[None]
    r = ra + s * (rb - ra)
    return (np.linalg.norm(p[:, None] - c[None], axis=2) - r[None]).min(axis=1)


def check_common(point, normal, distance, inside, p, project):
    np.testing.assert_allclose(np.linalg.norm(normal, axis=1), 1.0, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(point - p, axis=1), distance, atol=1e-6)
    # The surface point projects onto itself, and a step along the normal leaves the solid by it.
    back = project(point)
    np.testing.assert_allclose(back[2], 0.0, atol=1e-5)
    out = project(point + 2.0 * normal)
    assert not out[3].any()
    np.testing.assert_allclose(out[2], 2.0, atol=1e-5)
    # The query lies on the normal line, behind the surface exactly when inside.
    along = np.einsum("ij,ij->i", p - point, normal)
    np.testing.assert_allclose(np.linalg.norm((p - point) - along[:, None] * normal, axis=1), 0.0, atol=1e-5 * (1 + distance.max()))
    far = distance > 1e-6
    assert np.array_equal((along < 0)[far], inside[far])


@settings(max_examples=30, deadline=None)
@given(a=st.tuples(coord, coord, coord), b=st.tuples(coord, coord, coord), ra=st.floats(5.0, 90.0), rb=st.floats(5.0, 90.0), p=queries)
def test_round_cone(a, b, ra, rb, p):
    a, b = np.array(a), np.array(b)

    def project(q):
        return project_round_cone(q, a, b, ra, rb)

    point, normal, distance, inside = project(p)
    check_common(point, normal, distance, inside, p, project)
    sdf = round_cone_sdf(p, a, b, ra, rb)
    out = ~inside
    # Outside the distance equals the swept spheres' (to their sampling), inside they are negative.
    np.testing.assert_allclose(distance[out], sdf[out], atol=0.05)
    assert np.all(sdf[inside] < 1e-9)
    np.testing.assert_allclose(round_cone_sdf(point, a, b, ra, rb), 0.0, atol=0.05)


@settings(max_examples=30, deadline=None)
@given(z0=st.floats(-100.0, 100.0), h=st.floats(20.0, 400.0), w0=st.floats(0.0, 150.0), w1=st.floats(0.0, 150.0),
       cy=st.floats(-30.0, 30.0), t=st.floats(0.0, 60.0), r=st.floats(10.0, 80.0), p=queries)
def test_tapered_slab(z0, h, w0, w1, cy, t, r, p):
    args = (z0, z0 + h, w0, w1, cy, t, r)
    p = np.vstack([p, [[w0, cy, z0], [0.0, cy, z0 + 0.5 * h]]])  # on the core: a corner, its middle

    def project(q):
        return project_tapered_slab(q, *args)

    point, normal, distance, inside = project(p)
    check_common(point, normal, distance, inside, p, project)
    # No farther than any point of a sampled surface: the core's grid pushed out by r.
    zs = np.linspace(z0, z0 + h, 21)
    ws = w0 + (w1 - w0) * (zs - z0) / h
    core = np.array([(x, yy, z) for z, w in zip(zs, ws) for x in np.linspace(-w, w, 11) for yy in (cy - t, cy + t)])
    dirs = np.random.default_rng(0).normal(size=(32, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    cand = (core[:, None] + r * dirs[None]).reshape(-1, 3)
    cand = cand[project(cand)[2] < 1e-6]  # those on the surface
    nearest = np.linalg.norm(p[:, None] - cand[None], axis=2).min(axis=1)
    assert np.all(distance <= nearest + 1e-6)


@settings(max_examples=30, deadline=None)
@given(c=st.tuples(st.floats(-50.0, 50.0), st.floats(-50.0, 50.0), st.floats(-50.0, 50.0)),
       radii=st.tuples(st.floats(20.0, 150.0), st.floats(20.0, 150.0), st.floats(20.0, 150.0)), p=queries)
def test_ellipsoid(c, radii, p):
    c, e = np.array(c), np.array(radii)

    def project(q):
        return project_ellipsoid(q, c, e)

    point, normal, distance, inside = project(p)
    np.testing.assert_allclose(np.linalg.norm((point - c) / e, axis=1), 1.0, atol=1e-9)
    check_common(point, normal, distance, inside, p, project)
    th, ph = np.meshgrid(np.linspace(0, np.pi, 90), np.linspace(0, 2 * np.pi, 180))
    s = c + e * np.stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)], axis=-1).reshape(-1, 3)
    assert np.all(distance <= np.linalg.norm(p[:, None] - s[None], axis=2).min(axis=1) + 1e-6)


def test_known_cases():
    # A thigh-like cone: beside the middle, beyond the thin end, inside near the thick end.
    a, b = np.zeros(3), np.array([0.0, 0.0, -300.0])
    point, normal, distance, inside = project_round_cone(np.array([[0.0, 0.0, -400.0], [0.0, 0.0, 10.0]]), a, b, 50.0, 30.0)
    np.testing.assert_allclose(point[0], [0.0, 0.0, -330.0], atol=1e-9)
    assert inside[1] and abs(distance[1] - 40.0) < 1e-9
    # The slab's centre: out through the front or back face, t + r away.
    _, _, d, ins = project_tapered_slab(np.array([[0.0, 0.0, 150.0]]), 0.0, 300.0, 100.0, 150.0, 0.0, 40.0, 60.0)
    assert ins[0] and abs(d[0] - 100.0) < 1e-9
    # The ellipsoid's centre: the end of the shortest axis.
    _, _, d, ins = project_ellipsoid(np.array([[0.0, 0.0, 100.0]]), [0.0, 0.0, 100.0], [80.0, 100.0, 120.0])
    assert ins[0] and abs(d[0] - 80.0) < 1e-6


# ---- parity: the Rust primitives (rust/src/nearest/) against these twins ----------------------

def _parity(kind, params, p, twin):
    from hybridtrack import _core

    got = _core.project_points_primitive(kind, np.asarray(params, dtype=np.float64), np.ascontiguousarray(p, dtype=np.float64))
    ref = twin(p)
    np.testing.assert_allclose(got[2], ref[2], atol=1e-6)
    assert np.array_equal(got[3][ref[2] > 1e-6], ref[3][ref[2] > 1e-6])
    # The same point, or where the query has several nearest points (the centre of a sphere,
    # equidistant faces) another one just as near: on the surface at the same distance.
    same = np.linalg.norm(got[0] - ref[0], axis=1) < 1e-5
    other = ~same
    if other.any():
        np.testing.assert_allclose(twin(got[0][other])[2], 0.0, atol=1e-6)
        np.testing.assert_allclose(np.linalg.norm(got[0][other] - p[other], axis=1), ref[2][other], atol=1e-6)
    np.testing.assert_allclose(got[1][same], ref[1][same], atol=1e-6)


@settings(max_examples=40, deadline=None)
@given(a=st.tuples(coord, coord, coord), b=st.tuples(coord, coord, coord), ra=st.floats(5.0, 90.0), rb=st.floats(5.0, 90.0), p=queries)
def test_round_cone_parity(a, b, ra, rb, p):
    _parity("round_cone", [*a, *b, ra, rb], p, lambda q: project_round_cone(q, np.array(a), np.array(b), ra, rb))


@settings(max_examples=40, deadline=None)
@given(z0=st.floats(-100.0, 100.0), h=st.floats(20.0, 400.0), w0=st.floats(0.0, 150.0), w1=st.floats(0.0, 150.0),
       cy=st.floats(-30.0, 30.0), t=st.floats(0.0, 60.0), r=st.floats(10.0, 80.0), p=queries)
def test_tapered_slab_parity(z0, h, w0, w1, cy, t, r, p):
    args = (z0, z0 + h, w0, w1, cy, t, r)
    _parity("tapered_slab", list(args), p, lambda q: project_tapered_slab(q, *args))


@settings(max_examples=40, deadline=None)
@given(c=st.tuples(st.floats(-50.0, 50.0), st.floats(-50.0, 50.0), st.floats(-50.0, 50.0)),
       radii=st.tuples(st.floats(20.0, 150.0), st.floats(20.0, 150.0), st.floats(20.0, 150.0)), p=queries)
def test_ellipsoid_parity(c, radii, p):
    _parity("ellipsoid", [*c, *radii], p, lambda q: project_ellipsoid(q, np.array(c), np.array(radii)))


def test_bad_primitive_parameters_get_the_projects_error():
    import pytest

    from hybridtrack import _core
    from hybridtrack.errors import InputDataError

    with pytest.raises(InputDataError, match="unknown shape"):
        _core.project_points_primitive("cube", np.ones(3), np.zeros((1, 3)))
    with pytest.raises(InputDataError, match="radii must be positive"):
        _core.project_points_primitive("round_cone", np.r_[np.zeros(6), -1.0, 2.0], np.zeros((1, 3)))
    with pytest.raises(InputDataError, match="not finite"):
        _core.project_points_primitive("ellipsoid", np.r_[np.zeros(5), np.nan], np.zeros((1, 3)))
