"""Force/moment refinement (Eqs. 32-41): convergence, monotone D, limits, threads, parity of one
iteration with the NumPy reference, bad input, and a recorded case where refinement alone fails."""

import dataclasses

import numpy as np
import pytest
from hypothesis import given, strategies as st

from hybridtrack import _reference as ref
from hybridtrack.body import N_DOF, BodyDimensions, JointLimits, joint_positions
from hybridtrack.errors import InputDataError
from hybridtrack.geometry import LikelihoodConfig, distance_term
from hybridtrack.refine import RefineConfig, RefineResult, refine, refine_step

BODY = BodyDimensions()
LIMITS = JointLimits()
SEED = 20261213


def truth_pose():
    """Standing 1 m up, turned, both arms forward and out, elbows and knees bent."""
    x = np.zeros(N_DOF)
    x[2], x[5] = 1000.0, 0.4
    x[6:10] = (0.5, -0.4, 0.1, 0.8)  # right shoulder rx, ry, rz; elbow
    x[10:14] = (0.2, 0.5, -0.1, 0.6)  # left
    x[14:18] = (0.3, 0.0, 0.05, -0.5)  # right hip, knee
    x[18:22] = (-0.1, 0.05, 0.0, -0.2)  # left
    x[22:25] = (0.1, 0.0, 0.2)
    assert LIMITS.contains(x)
    return x


def scene(x, seed, count=2000, noise=3.0, outliers=0.1):
    rng = np.random.default_rng(seed)
    return ref.sample_surface(x, BODY, count, rng, noise=noise, outliers=outliers)


def perturbed(x, rng, count, deg=15.0, mm=50.0):
    d = np.concatenate([rng.uniform(-mm, mm, (count, 3)), np.radians(rng.uniform(-deg, deg, (count, N_DOF - 3)))], 1)
    return x + d


def mean_joint_error(poses, x):
    return np.linalg.norm(joint_positions(poses, BODY) - joint_positions(x, BODY), axis=-1).mean(axis=-1)


@pytest.fixture(scope="module")
def converged():
    """40 starts perturbed by up to 15 degrees per joint and 50 mm, refined with the defaults."""
    x = truth_pose()
    pts, nrm = scene(x, SEED)
    rng = np.random.default_rng(SEED + 1)
    starts = perturbed(x, rng, 40)
    result = refine(starts, pts, nrm, BODY, LIMITS)
    return x, pts, nrm, starts, result


def test_converges_to_within_a_few_mm(converged):
    x, pts, nrm, starts, result = converged
    err = mean_joint_error(result.poses, x)
    start_err = mean_joint_error(starts, x)
    print(f"seed {SEED}: mean joint error {np.median(start_err):.1f} mm -> median {np.median(err):.2f}, "
          f"90th percentile {np.percentile(err, 90):.2f}, worst {err.max():.1f} mm; iterations {result.iterations.mean():.1f}")
    # Measured: median 1.3 mm (3 mm noise, 10% outliers); about 1 start in 40 ends in another
    # local minimum, which is what sampling is for.
    assert np.median(err) < 2.5
    assert np.mean(err < 5.0) >= 0.9
    assert np.all(result.iterations <= RefineConfig().max_iter)


def test_distance_never_ends_above_the_start_and_limits_hold(converged):
    x, pts, nrm, starts, result = converged
    d0 = distance_term(LIMITS.clamp(starts), pts, nrm, BODY)
    assert np.all(result.distance <= d0)
    assert np.all(result.distance < d0 - 1.0)  # and every start improved
    np.testing.assert_allclose(result.distance, distance_term(result.poses, pts, nrm, BODY), rtol=1e-12, atol=1e-9)
    assert np.all(LIMITS.contains(result.poses))


def test_one_and_two_threads_are_identical(converged):
    x, pts, nrm, starts, _ = converged
    a = refine(starts[:8], pts, nrm, BODY, LIMITS, threads=1)
    b = refine(starts[:8], pts, nrm, BODY, LIMITS, threads=2)
    for u, v in zip(a, b):
        np.testing.assert_array_equal(u, v)


def test_a_single_pose_and_non_contiguous_input():
    x = truth_pose()
    pts, nrm = scene(x, SEED + 2, count=600)
    starts = perturbed(x, np.random.default_rng(SEED + 3), 4)
    batch = refine(starts, pts, nrm, BODY, LIMITS)
    one = refine(starts[1], pts, nrm, BODY, LIMITS)
    assert isinstance(one, RefineResult) and one.poses.shape == (N_DOF,)
    assert isinstance(one.distance, float) and isinstance(one.iterations, int)
    np.testing.assert_array_equal(one.poses, batch.poses[1])
    wide = np.zeros((4, 2 * N_DOF))
    wide[:, ::2] = starts
    strided = refine(wide[:, ::2], np.asfortranarray(pts), nrm[::-1][::-1], BODY, LIMITS)
    np.testing.assert_array_equal(strided.poses, batch.poses)


@pytest.mark.parametrize("solver", ["gauss_newton", "jacobi"])
def test_one_iteration_matches_the_numpy_reference(solver):
    x = truth_pose()
    pts, nrm = scene(x, SEED + 4, count=800)
    rng = np.random.default_rng(SEED + 5)
    cfg = RefineConfig(solver=solver, step=0.7, damping=0.05, plane_weight=0.8)
    lk = LikelihoodConfig(epsilon=0.3, truncation=80.0)
    for start in perturbed(x, rng, 3, deg=10.0, mm=30.0):
        got = refine_step(start, pts, nrm, BODY, LIMITS, cfg, lk)
        want = ref.refine_step(start, pts, nrm, BODY, LIMITS, epsilon=0.3, truncation=80.0, step=0.7, damping=0.05,
                               plane_weight=0.8, solver=solver)
        assert np.abs(start - want).max() > 1e-3  # the step does move the pose
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)


def test_a_body_facing_the_wrong_way_is_not_recovered():
    """Recorded failure: refinement alone cannot turn the body round.

    With hands on the forearms the refinement now swings a limb back from 90 degrees away in
    every direction we tried (earlier, without the hand, an arm raised sideways stayed up). A
    start facing backwards (heading + 180 degrees) is another matter: the torso fits the hull as
    well either way round, the limbs settle into the mirrored places their joint limits allow,
    and the forces balance in a local minimum far worse than the truth. Sampling (the tracker's
    global search over headings and the particles) must propose the right way round."""
    x = truth_pose()
    pts, nrm = scene(x, SEED + 6)
    start = x.copy()
    start[5] += np.pi
    result = refine(start, pts, nrm, BODY, LIMITS, RefineConfig(max_iter=30))
    err = np.linalg.norm(joint_positions(result.poses, BODY) - joint_positions(x, BODY), axis=1)
    print(f"joint errors after {result.iterations} iterations: max {err.max():.0f} mm, D {result.distance:.1f}")
    assert err.max() > 200.0
    assert result.distance > distance_term(x, pts, nrm, BODY) + 10.0  # a local minimum, worse than the truth
    # From the right heading the same refinement converges.
    good = refine(x + np.r_[20.0, -20.0, 10.0, [0.1] * 22], pts, nrm, BODY, LIMITS, RefineConfig(max_iter=30))
    assert np.linalg.norm(joint_positions(good.poses, BODY) - joint_positions(x, BODY), axis=1).max() < 30.0
    # The same scene from a start 15 degrees off is recovered.
    near = x.copy()
    near[7] -= np.radians(15)
    fixed = refine(near, pts, nrm, BODY, LIMITS, RefineConfig(max_iter=30))
    assert np.linalg.norm(joint_positions(fixed.poses, BODY)[5] - joint_positions(x, BODY)[5]) < 10.0


@given(st.integers(0, 2**32 - 1), st.floats(0.0, 30.0), st.floats(0.0, 100.0), st.floats(0.0, 6.0))
def test_property_never_worse_and_within_limits(seed, deg, mm, heading):
    rng = np.random.default_rng(seed)
    x = truth_pose()
    x[5] = heading
    x[6:] = LIMITS.clamp(x + np.radians(rng.uniform(-20, 20, N_DOF)))[6:]
    pts, nrm = scene(x, seed, count=300)
    starts = perturbed(x, rng, 2, deg=deg, mm=mm)
    result = refine(starts, pts, nrm, BODY, LIMITS, RefineConfig(max_iter=6))
    d0 = distance_term(LIMITS.clamp(starts), pts, nrm, BODY)
    assert np.all(result.distance <= d0)
    assert np.all(LIMITS.contains(result.poses))
    assert np.all((result.iterations >= 0) & (result.iterations <= 6))


def test_the_truth_stays_put_without_noise():
    x = truth_pose()
    pts, nrm = scene(x, SEED + 7, count=500, noise=0.0, outliers=0.0)
    result = refine(x, pts, nrm, BODY, LIMITS)
    assert result.iterations == 0 and result.distance < 1e-12
    np.testing.assert_array_equal(result.poses, x)


@pytest.mark.parametrize("kwargs, match", [
    ({"poses": np.zeros(24)}, "poses"),
    ({"poses": np.full(N_DOF, np.nan)}, "finite"),
    ({"poses": np.zeros(N_DOF, dtype=np.float32)}, "float64"),
    ({"points": np.zeros((0, 3)), "normals": np.zeros((0, 3))}, "empty"),
    ({"points": np.zeros((5, 2))}, "points"),
    ({"normals": np.zeros((5, 3))}, "zero length"),
    ({"points": np.array([[0, 0, np.inf]] * 5, dtype=float)}, "finite"),
    ({"threads": -1}, "threads"),
    ({"config": "fast"}, "RefineConfig"),
])
def test_bad_input_is_a_clear_error(kwargs, match):
    args = {"poses": truth_pose(), "points": np.ones((5, 3)), "normals": np.tile([0.0, 0.0, 1.0], (5, 1))}
    args.update(kwargs)
    with pytest.raises(InputDataError, match=match):
        refine(**args)


@pytest.mark.parametrize("field, value", [("max_iter", -1), ("max_iter", 2.5), ("tol", -1.0), ("step", 0.0),
                                          ("step", float("nan")), ("damping", -0.1), ("plane_weight", 1.5),
                                          ("solver", "newton"), ("max_halvings", 100)])
def test_bad_config_is_a_clear_error(field, value):
    with pytest.raises(InputDataError, match=field):
        RefineConfig(**{field: value})


def test_the_step_has_no_length_scale():
    """The normalised step is the same in millimetres and in metres (tolerances scaled)."""
    x = truth_pose()
    pts, nrm = scene(x, SEED + 8, count=800)
    rng = np.random.default_rng(SEED + 9)
    for start in perturbed(x, rng, 3):
        mm = refine_step(start, pts, nrm, BODY, LIMITS)
        start_m = start.copy()
        start_m[:3] *= 1e-3
        m = refine_step(start_m, pts * 1e-3, nrm, BODY.scaled(1e-3), LIMITS, RefineConfig(tol=0.3e-3),
                        LikelihoodConfig(truncation=0.05))
        np.testing.assert_allclose(m[3:], mm[3:], rtol=0, atol=1e-9)
        np.testing.assert_allclose(m[:3] * 1e3, mm[:3], rtol=0, atol=1e-6)


@pytest.mark.parametrize("count, bound", [(300, 6.0), (6000, 2.0)])
def test_converges_for_few_and_many_points(count, bound):
    """The same defaults work for any S; the error left is the noise's, smaller with more points."""
    x = truth_pose()
    pts, nrm = scene(x, SEED + 10, count=count)
    starts = perturbed(x, np.random.default_rng(SEED + 11), 10)
    err = mean_joint_error(refine(starts, pts, nrm, BODY, LIMITS).poses, x)
    print(f"S = {count}: median mean joint error {np.median(err):.2f} mm")
    assert np.median(err) < bound


def test_the_config_defaults_are_the_cores_and_cross_as_one_object():
    """RefineConfig's defaults are read from the Rust core; the settings cross as one typed
    object that the core checks again (no positional tuple to keep in sync)."""
    from hybridtrack import _core

    core = _core.RefineConfig()
    names = [f.name for f in dataclasses.fields(RefineConfig)]
    assert RefineConfig() == RefineConfig(**{n: getattr(core, n) for n in names})
    cfg = RefineConfig(max_iter=7, tol=0.5, min_improvement=2e-4, step=0.5, max_halvings=3, damping=0.1,
                       plane_weight=0.5, solver="jacobi", stiffness=2.0)
    crossed = cfg._as_core()
    assert {n: getattr(crossed, n) for n in names} == dataclasses.asdict(cfg)
    for bad in ({"step": 5.0}, {"solver": "newton"}, {"plane_weight": -0.1}, {"tol": float("nan")}):
        with pytest.raises(InputDataError):
            _core.RefineConfig(**bad)
    with pytest.raises(TypeError):
        _core.RefineConfig(10)  # keywords only
