"""Rust kernels against the slow NumPy reference (hybridtrack._reference), to 1e-9."""

import numpy as np
from hypothesis import given, strategies as st

from hybridtrack import _reference as ref
from hybridtrack.body import N_DOF, BodyDimensions, forward_kinematics
from hybridtrack.geometry import LikelihoodConfig, distance_term, nearest_points

BODY = BodyDimensions()

# Rotations well inside (-pi/2, pi/2) for the middle Euler angle, so nothing sits at gimbal lock.
poses = st.tuples(
    st.lists(st.floats(-800, 800), min_size=3, max_size=3),
    st.lists(st.floats(-1.3, 1.3), min_size=N_DOF - 3, max_size=N_DOF - 3),
).map(lambda t: np.array(t[0] + t[1]))
seeds = st.integers(0, 2**32 - 1)
bodies = st.floats(0.6, 1.4).map(BODY.scaled)


def _query_points(x, seed, count=300):
    """Points all around the posed body: near its surface (inside and out) and far from it."""
    rng = np.random.default_rng(seed)
    near, _ = ref.sample_surface(x, BODY, count, rng, noise=40.0)
    far = x[:3] + rng.uniform(-1200, 1200, (count // 3, 3))
    return np.vstack([near, far])


@given(poses, bodies)
def test_forward_kinematics_matches_reference(x, body):
    kin = forward_kinematics(x, body)
    R, t, joints = ref.forward_kinematics(x, body)
    np.testing.assert_allclose(kin.transforms[:, :3, :3], R, rtol=0, atol=1e-9)
    np.testing.assert_allclose(kin.transforms[:, :3, 3], t, rtol=0, atol=1e-9)
    np.testing.assert_allclose(kin.joints, joints, rtol=0, atol=1e-9)


@given(poses, seeds)
def test_nearest_points_match_reference(x, seed):
    pts = _query_points(x, seed)
    got = nearest_points(x, pts, BODY)
    q, n, part, dist, inside = ref.nearest_points(x, pts, BODY)
    np.testing.assert_allclose(got.distance, dist, rtol=0, atol=1e-9)
    # Where two parts are equally near (within rounding, e.g. where a limb meets its parent),
    # either answer is right; compare the part and its point elsewhere.
    per_part = np.sort(ref.project_parts(x, pts, BODY)[2], axis=0)
    clear = per_part[1] - per_part[0] > 1e-7
    assert clear.mean() > 0.9
    np.testing.assert_array_equal(got.part[clear], part[clear])
    np.testing.assert_allclose(got.points[clear], q[clear], rtol=0, atol=1e-9)
    np.testing.assert_array_equal(got.inside[clear], inside[clear])
    # Normals away from edges: where the query is not within 1e-6 mm of the surface (outside,
    # the normal is the unit displacement; inside, the nearest face's, which only an edge's tie
    # can make ambiguous).
    away = clear & (got.distance > 1e-6)
    np.testing.assert_allclose(got.normals[away], n[away], rtol=0, atol=1e-9)


@given(poses, seeds, st.floats(0.0, 0.95), st.floats(5.0, 200.0))
def test_distance_term_matches_reference(x, seed, epsilon, truncation):
    rng = np.random.default_rng(seed)
    pts, nrm = ref.sample_surface(x, BODY, 400, rng, noise=15.0, outliers=0.1)
    # A point equally near two parts (within rounding) has two valid model normals; keep the
    # points with one nearest part.
    per_part = np.sort(ref.project_parts(x, pts, BODY)[2], axis=0)
    clear = per_part[1] - per_part[0] > 1e-7
    pts, nrm = pts[clear], nrm[clear]
    cfg = LikelihoodConfig(epsilon=epsilon, truncation=truncation)
    got = distance_term(x, pts, nrm, BODY, cfg)
    want = ref.distance_term(x, pts, nrm, BODY, epsilon=epsilon, truncation=truncation)
    assert abs(got - want) <= 1e-9 * max(1.0, want)
