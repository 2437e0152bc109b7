"""Nearest points on the body and the distance term D: geometric properties of the Rust core."""

import numpy as np
import pytest
from hypothesis import given, strategies as st

import hybridtrack as ht
from hybridtrack import _core
from hybridtrack.body import N_DOF, BodyDimensions
from hybridtrack.errors import InputDataError
from hybridtrack.geometry import LikelihoodConfig, distance_term, nearest_points, sample_surface

from strategies import points, poses


@given(poses(), points())
def test_nearest_point_lies_on_the_surface(x, q):
    q = q + x[:3]
    r = nearest_points(x, q)
    again = nearest_points(x, r.points)
    assert np.all(again.distance < 1e-7)
    np.testing.assert_allclose(np.linalg.norm(r.points - q, axis=1), r.distance, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(r.normals, axis=1), 1.0, atol=1e-12)
    # Outside the model the normal points from the surface to the query.
    out = (~r.inside) & (r.distance > 1e-6)
    d = (q[out] - r.points[out]) / r.distance[out, None]
    np.testing.assert_allclose(d, r.normals[out], atol=1e-9)


@given(poses(), points(n_max=20, scale=800.0), st.integers(0, 2**32 - 1))
def test_no_surface_sample_is_closer_than_the_nearest_point(x, q, seed):
    q = q + x[:3]
    r = nearest_points(x, q)
    s = sample_surface(x, 3000, rng=seed, visible_only=False).points
    brute = np.min(np.linalg.norm(q[:, None, :] - s[None, :, :], axis=2), axis=1)
    assert np.all(r.distance <= brute + 1e-9)


def test_a_point_inside_the_torso_a_rounding_error_off_its_major_axis_projects_to_the_side():
    """Regression (found by the property above): a torso tilt of 4e-195 rad put an interior
    point 1e-193 mm off the ellipse's major axis, Newton's start landed on F's pole, and the
    NaN sent the point to the base cap 100.2 mm away instead of the side 99.4 mm away."""
    x = np.zeros(25)
    x[3], x[4] = 4.09967171e-195, 0.125
    q = np.array([[0.0, 0.0, 101.0]])
    r = nearest_points(x, q)
    s = sample_surface(x, 3000, rng=0, visible_only=False).points
    assert np.isfinite(r.points).all()
    assert r.distance[0] <= np.min(np.linalg.norm(s - q, axis=1)) + 1e-9
    assert r.points[0, 2] > 50.0  # on the lateral face, not the base cap at the pelvis


@given(poses(), points(n_max=30), st.floats(-np.pi, np.pi), st.lists(st.floats(-1000, 1000), min_size=3, max_size=3))
def test_distances_are_unchanged_by_a_rigid_motion_of_pose_and_points(x, q, heading, shift):
    q = q + x[:3]
    base = nearest_points(x, q).distance
    # Turn about world z and shift: the torso's heading composes with Rz, the pelvis moves.
    c, s = np.cos(heading), np.sin(heading)
    Rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    moved = x.copy()
    moved[:3] = Rz @ x[:3] + shift
    moved[5] = x[5] + heading
    np.testing.assert_allclose(nearest_points(moved, q @ Rz.T + shift).distance, base, atol=1e-7)


@given(poses(), st.integers(0, 2**32 - 1))
def test_d_is_zero_on_the_model_and_grows_with_displacement(x, seed):
    s = sample_surface(x, 400, rng=seed)
    cfg = LikelihoodConfig(truncation=1e6)
    assert distance_term(x, s.points, s.normals, config=cfg) < 1e-18
    # Push every point outwards along its normal: D grows with the push (the nearest surface can
    # only be as far as the push), and strictly so overall.
    ds = [distance_term(x, s.points + delta * s.normals, s.normals, config=cfg) for delta in (0.0, 2.0, 5.0, 10.0)]
    assert all(b > a for a, b in zip(ds, ds[1:]))
    # Eq. 31: d <= ((1 + epsilon) * push)^2 for every point.
    assert ds[1] <= ((1 + cfg.epsilon) * 2.0) ** 2 + 1e-9


def test_d_follows_eqs_30_31_on_a_hand_made_case():
    x = np.zeros(N_DOF)
    # Beside the right upper arm (x = 195 + 45 at height 300): 60 mm out, normals aligned.
    p = np.array([[300.0, 0.0, 300.0], [300.0, 0.0, 300.0], [0.0, 0.0, 5000.0]])
    n = np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    cfg = LikelihoodConfig(epsilon=0.5, truncation=70.0)
    # Eq. 31: aligned -> ((1 - 0.5) * 60)^2; opposed -> ((1 + 0.5) * 60)^2 = 8100 > 70^2 -> truncated;
    # far away -> truncated.
    expected = ((0.5 * 60.0) ** 2 + 70.0**2 + 70.0**2) / 3
    assert distance_term(x, p, n, config=cfg) == pytest.approx(expected)
    assert ht.log_likelihood(expected, cfg) == pytest.approx(-expected / cfg.sigma**2)


def test_batched_d_is_identical_for_one_and_two_threads():
    rng = np.random.default_rng(11)
    truth = np.zeros(N_DOF)
    truth[2] = 950
    s = sample_surface(truth, 2000, rng=1)
    X = truth + rng.normal(0, 0.2, (40, N_DOF)) * np.r_[[200] * 3, [1] * 22]
    d1 = distance_term(X, s.points, s.normals, threads=1)
    d2 = distance_term(X, s.points, s.normals, threads=2)
    np.testing.assert_array_equal(d1, d2)
    for i in (0, 17, 39):
        assert d1[i] == distance_term(X[i], s.points, s.normals)


def test_non_contiguous_inputs_give_the_same_results():
    s = sample_surface(np.zeros(N_DOF), 500, rng=2)
    q = s.points + 7.0
    wide = np.zeros((len(q), 6))
    wide[:, ::2] = q
    a = nearest_points(np.zeros(N_DOF), q)
    b = nearest_points(np.zeros(N_DOF), wide[:, ::2])
    c = nearest_points(np.zeros(N_DOF), np.asfortranarray(q))
    for u, v, w in zip(a, b, c):
        np.testing.assert_array_equal(u, v)
        np.testing.assert_array_equal(u, w)
    assert distance_term(np.zeros(N_DOF), q[::-1][::-1], s.normals) == distance_term(np.zeros(N_DOF), q, s.normals)


GOOD = np.zeros((4, 3))
NORMALS = np.tile([0.0, 0.0, 1.0], (4, 1))


@pytest.mark.parametrize("points_, normals_, pose, message", [
    (np.array([[np.nan, 0, 0]] + [[0.0, 0, 0]] * 3), NORMALS, np.zeros(25), "finite"),
    (np.array([[np.inf, 0, 0]] + [[0.0, 0, 0]] * 3), NORMALS, np.zeros(25), "finite"),
    (np.zeros((4, 2)), NORMALS, np.zeros(25), "shape"),
    (GOOD.astype(np.float32), NORMALS, np.zeros(25), "float64"),
    (np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(25), "empty"),
    (GOOD, NORMALS, np.zeros(24), "shape"),
    (GOOD, np.zeros((4, 3)), np.zeros(25), "zero length"),
    (GOOD, NORMALS[:3], np.zeros(25), "does not match"),
    (GOOD, NORMALS, np.full(25, np.nan), "finite"),
])
def test_bad_input_gets_a_clear_error(points_, normals_, pose, message):
    with pytest.raises(InputDataError, match=message):
        distance_term(pose, points_, normals_)


def test_bad_config_and_threads_are_refused():
    with pytest.raises(InputDataError, match="epsilon"):
        LikelihoodConfig(epsilon=1.0)
    with pytest.raises(InputDataError, match="truncation"):
        LikelihoodConfig(truncation=0.0)
    with pytest.raises(InputDataError, match="threads"):
        distance_term(np.zeros(25), GOOD, NORMALS, threads=-1)


def test_the_rust_core_itself_never_panics_on_bad_arrays():
    """Bypassing the Python checks, the core still answers with InputDataError."""
    body = BodyDimensions().to_array()
    LK = _core.LikelihoodConfig()
    nan_points = GOOD.copy()
    nan_points[1, 2] = np.nan
    cases = [
        lambda: _core.distance_terms(np.zeros((2, 25)), body, nan_points, NORMALS, LK, 1),
        lambda: _core.distance_terms(np.zeros((2, 24)), body, GOOD, NORMALS, LK, 1),
        lambda: _core.distance_terms(np.zeros((2, 25)), body, GOOD, NORMALS[:2], LK, 1),
        lambda: _core.LikelihoodConfig(epsilon=1.5),
        lambda: _core.distance_terms(np.zeros((2, 25)), body, np.zeros((0, 3)), np.zeros((0, 3)), LK, 1),
        lambda: _core.nearest_points(np.zeros(7), body, GOOD),
        lambda: _core.nearest_points(np.zeros(25), body[:5], GOOD),
        lambda: _core.clamp_poses(np.zeros((1, 25)), np.ones(25), np.zeros(25)),
    ]
    for case in cases:
        with pytest.raises(InputDataError):
            case()
    # An empty query is no error for nearest points: it returns empty arrays.
    r = _core.nearest_points(np.zeros(25), body, np.zeros((0, 3)))
    assert r[0].shape == (0, 3)


def test_the_likelihood_defaults_are_the_cores():
    """LikelihoodConfig's defaults are read from the Rust core, which checks its own fields."""
    core = _core.LikelihoodConfig()
    assert LikelihoodConfig() == LikelihoodConfig(core.epsilon, core.truncation, core.sigma)
    c = LikelihoodConfig(epsilon=0.25, truncation=30.0, sigma=5.0)._as_core()
    assert (c.epsilon, c.truncation, c.sigma) == (0.25, 30.0, 5.0)
    with pytest.raises(TypeError):
        _core.LikelihoodConfig(0.5)  # keywords only
