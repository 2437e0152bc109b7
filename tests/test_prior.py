"""The VQPCA + HMM prior (Section IV) on procedural motion: EM invariants, the HMM recursions
against brute force, encoding and reconstruction, files."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.stats import multivariate_normal

from hybridtrack.body import GLOBAL_DOFS, BodyDimensions
from hybridtrack.errors import InputDataError, ModelFileError
from hybridtrack.mocap.procedural import generate
from hybridtrack.prior import DEFAULT_DOFS, VQPCAPrior, forward_backward, log_gaussian, select_n_regions


@pytest.fixture(scope="module")
def walk():
    return generate("walk", 300, fps=60.0, seed=11).poses


@pytest.fixture(scope="module")
def classes():
    return {k: generate(k, 100 if k != "box" else 300, fps=60.0, seed=2).poses for k in ("walk", "jog", "box")}


@pytest.mark.parametrize("M,seed", [(3, 0), (8, 1), (20, 2), (40, 3)])
def test_em_objective_never_worsens(walk, M, seed):
    prior = VQPCAPrior(n_regions=M, n_dims=3, max_iter=60, tol=0.0, random_state=seed).fit(walk)
    h = np.asarray(prior.monitor_.history)
    print(f"M={M} seed={seed}: {h[0]:.3g} -> {h[-1]:.3g} in {len(h)} iterations")
    assert len(h) >= 2
    assert np.all(np.diff(h) <= 1e-12 * h[0]), "average reconstruction error rose"
    assert h[-1] == pytest.approx(prior.reconstruction_error(walk))


def test_em_stops_when_the_error_stops_changing(walk):
    prior = VQPCAPrior(n_regions=10, tol=1e-4, max_iter=100, random_state=0).fit(walk)
    h = prior.monitor_.history
    assert prior.monitor_.converged and len(h) < 100
    assert abs(h[-1] - h[-2]) <= 1e-4 * h[-2]
    assert all(abs(b - a) > 1e-4 * a for a, b in zip(h[:-2], h[1:-1]))
    capped = VQPCAPrior(n_regions=10, tol=0.0, max_iter=2, random_state=0).fit(walk)
    assert capped.monitor_.n_iter == 2


def test_learned_attributes_and_shapes(walk):
    prior = VQPCAPrior(n_regions=6, n_dims=2, random_state=0).fit(walk)
    n = len(DEFAULT_DOFS)
    assert n == 21 and not set(GLOBAL_DOFS) & set(prior.dofs_.tolist())
    assert prior.centers_.shape == (6, n) and prior.covariances_.shape == (6, n, n)
    assert prior.bases_.shape == (6, n, 2) and prior.subspace_cov_.shape == (6, 2, 2)
    np.testing.assert_allclose(prior.transmat_.sum(axis=1), 1.0, atol=1e-12)
    assert np.all(prior.transmat_ > 0)
    np.testing.assert_allclose(prior.startprob_.sum(), 1.0)
    np.testing.assert_allclose(prior.region_weights_, np.bincount(prior.assign(walk), minlength=6) / len(walk))
    for i in range(6):
        P = prior.bases_[i]
        np.testing.assert_allclose(P.T @ P, np.eye(2), atol=1e-10)
        # Lambda_i = P_i^T Sigma_i P_i, diagonal with Sigma_i's two largest eigenvalues.
        w = np.sort(np.linalg.eigvalsh(prior.covariances_[i]))[::-1]
        np.testing.assert_allclose(np.diag(prior.subspace_cov_[i]), w[:2], rtol=1e-8, atol=1e-14)
        assert w[-1] >= prior.reg * (1 - 1e-9)  # regularised: never singular


def test_transition_rows_sum_to_one_with_unvisited_regions():
    # Three distinct poses only, five regions: some regions stay without frames.
    base = generate("box", 3, seed=0).poses
    X = np.repeat(base, 10, axis=0)
    prior = VQPCAPrior(n_regions=5, random_state=0).fit(X)
    np.testing.assert_allclose(prior.transmat_.sum(axis=1), 1.0, atol=1e-12)
    assert np.all(np.isfinite(prior.covariances_)) and np.all(np.isfinite(prior.centers_))
    for S in prior.covariances_:
        np.linalg.cholesky(S)
    assert prior.reconstruction_error(X) < 1e-20


def test_regions_of_few_frames_stay_regular(walk):
    prior = VQPCAPrior(n_regions=40, random_state=0, reg=1e-4).fit(walk[:60])
    counts = np.bincount(prior.assign(walk[:60]), minlength=40)
    assert counts.min() <= 2  # some regions hold one or two frames
    for S in prior.covariances_:
        assert np.linalg.eigvalsh(S).min() >= 1e-4 * (1 - 1e-9)
    assert np.all(np.isfinite(prior.score(walk[:60])))


def test_forward_backward_matches_brute_force():
    rng = np.random.default_rng(0)
    M, T = 3, 5
    log_b = rng.normal(-2.0, 1.5, (T, M))
    A = rng.uniform(0.1, 1.0, (M, M))
    A /= A.sum(axis=1, keepdims=True)
    pi = rng.uniform(0.1, 1.0, M)
    pi /= pi.sum()
    gamma, xi, log_p = forward_backward(log_b, A, pi)
    b = np.exp(log_b)
    p_total, g, x = 0.0, np.zeros((T, M)), np.zeros((M, M))
    for path in itertools.product(range(M), repeat=T):
        p = pi[path[0]] * b[0, path[0]]
        for t in range(1, T):
            p *= A[path[t - 1], path[t]] * b[t, path[t]]
        p_total += p
        for t in range(T):
            g[t, path[t]] += p
        for t in range(T - 1):
            x[path[t], path[t + 1]] += p
    np.testing.assert_allclose(log_p, np.log(p_total), rtol=1e-12)
    np.testing.assert_allclose(gamma, g / p_total, atol=1e-12)
    np.testing.assert_allclose(xi, x / p_total, atol=1e-12)
    np.testing.assert_allclose(gamma.sum(axis=1), 1.0, atol=1e-12)


def test_log_gaussian_matches_scipy():
    rng = np.random.default_rng(1)
    Y = rng.normal(size=(7, 4))
    centers = rng.normal(size=(2, 4))
    covs = np.stack([np.cov(rng.normal(size=(4, 20))) + 0.1 * np.eye(4) for _ in range(2)])
    got = log_gaussian(Y, centers, covs)
    for j in range(2):
        np.testing.assert_allclose(got[:, j], multivariate_normal(centers[j], covs[j]).logpdf(Y), rtol=1e-10)


def test_encode_reconstruct_is_exact_in_the_subspace(walk):
    prior = VQPCAPrior(n_regions=8, n_dims=3, random_state=0).fit(walk)
    rng = np.random.default_rng(3)
    regions = rng.integers(0, 8, 50)
    z = rng.normal(0.0, 0.2, (50, 3))
    template = walk[:50]
    x = prior.reconstruct(z, regions, template=template)
    # Eq. 19 by hand, and the global entries come from the template.
    for t in (0, 17, 49):
        expect = prior.centers_[regions[t]] + prior.bases_[regions[t]] @ z[t]
        np.testing.assert_allclose(x[t, prior.dofs_], expect, atol=1e-12)
    np.testing.assert_array_equal(x[:, list(GLOBAL_DOFS)], template[:, list(GLOBAL_DOFS)])
    np.testing.assert_allclose(prior.encode(x, regions), z, atol=1e-12)
    np.testing.assert_allclose(prior.reconstruct(prior.encode(x, regions), regions, template=x), x, atol=1e-12)
    # Without a template the entries not modelled are zero.
    assert np.all(prior.reconstruct(z[:2], regions[:2])[:, list(GLOBAL_DOFS)] == 0)


def test_assign_uses_reconstruction_distance(walk):
    prior = VQPCAPrior(n_regions=8, n_dims=3, random_state=0).fit(walk)
    Y = walk[:, prior.dofs_]
    d = np.empty((len(Y), 8))
    for i in range(8):
        D = Y - prior.centers_[i]
        resid = D - (D @ prior.bases_[i]) @ prior.bases_[i].T  # Eq. 9
        d[:, i] = np.sum(resid ** 2, axis=1)
    np.testing.assert_array_equal(prior.assign(walk), np.argmin(d, axis=1))
    assert prior.reconstruction_error(walk) == pytest.approx(np.mean(d.min(axis=1)))
    z = prior.encode(walk)
    recon = prior.reconstruct(z, prior.assign(walk), template=walk)
    assert np.mean(np.sum((recon - walk) ** 2, axis=1)) == pytest.approx(prior.reconstruction_error(walk))


def test_global_position_and_heading_do_not_matter(walk):
    moved = walk.copy()
    moved[:, 0:2] += [2500.0, -800.0]
    moved[:, 5] += 1.3
    a = VQPCAPrior(n_regions=6, random_state=4).fit(walk)
    b = VQPCAPrior(n_regions=6, random_state=4).fit(moved)
    np.testing.assert_allclose(a.centers_, b.centers_)
    np.testing.assert_allclose(a.transmat_, b.transmat_)


@pytest.mark.parametrize("kind", ["walk", "jog", "box"])
def test_reconstruction_error_falls_with_the_number_of_regions(classes, kind):
    X = classes[kind]
    errors = [VQPCAPrior(n_regions=M, random_state=0).fit(X).reconstruction_error(X) for M in (2, 5, 10, 20)]
    print(kind, errors)
    assert all(b < a for a, b in zip(errors, errors[1:]))


def test_select_n_regions(classes):
    X = classes["walk"]
    M, errors = select_n_regions(X, (2, 5, 10, 20), random_state=0)
    assert sorted(errors) == [2, 5, 10, 20]
    lo, hi = min(errors.values()), max(errors.values())
    assert errors[M] - lo <= 0.1 * (hi - lo)
    smaller = [m for m in errors if m < M]
    assert all(errors[m] - lo > 0.1 * (hi - lo) for m in smaller)
    M_t, _ = select_n_regions(X, (2, 5, 10, 20), threshold=errors[10] * 1.0000001, random_state=0)
    assert M_t == min(m for m in errors if errors[m] <= errors[10] * 1.0000001)
    M_none, _ = select_n_regions(X, (2, 5), threshold=-1.0, random_state=0)
    assert M_none == 5


def test_multiple_sequences(classes):
    X = np.concatenate([classes["walk"], classes["jog"]])
    prior = VQPCAPrior(n_regions=10, random_state=0).fit(X, lengths=[100, 100])
    np.testing.assert_allclose(prior.transmat_.sum(axis=1), 1.0)
    with pytest.raises(InputDataError, match="lengths"):
        VQPCAPrior(n_regions=10).fit(X, lengths=[100, 99])


def test_save_and_load(tmp_path, walk):
    body = BodyDimensions().scaled(1.1)
    prior = VQPCAPrior(n_regions=7, n_dims=2, random_state=0).fit(walk, body=body, names=["walk-a"])
    path = tmp_path / "prior.npz"
    prior.save(path)
    loaded = VQPCAPrior.load(path)
    for name in ("dofs_", "centers_", "covariances_", "bases_", "subspace_cov_", "transmat_", "startprob_", "region_weights_"):
        np.testing.assert_array_equal(getattr(loaded, name), getattr(prior, name))
    assert loaded.body == body and loaded.clip_names == ["walk-a"]
    assert loaded.monitor_.history == prior.monitor_.history
    np.testing.assert_array_equal(loaded.assign(walk), prior.assign(walk))
    assert loaded.n_regions == 7 and loaded.n_dims == 2


def test_model_file_errors(tmp_path, walk):
    with pytest.raises(ModelFileError, match="not found"):
        VQPCAPrior.load(tmp_path / "none.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(ModelFileError, match="not a readable"):
        VQPCAPrior.load(tmp_path / "junk.npz")
    prior = VQPCAPrior(n_regions=3, random_state=0).fit(walk)
    prior.save(tmp_path / "p.npz")
    import json
    with np.load(tmp_path / "p.npz") as f:
        arrays = {k: f[k] for k in f.files}
    meta = json.loads(str(arrays["meta"]))
    meta["version"] = 99
    arrays["meta"] = np.array(json.dumps(meta))
    np.savez(tmp_path / "v.npz", **arrays)
    with pytest.raises(ModelFileError, match="version 99"):
        VQPCAPrior.load(tmp_path / "v.npz")
    meta["version"] = 1
    arrays["meta"] = np.array(json.dumps(meta))
    arrays["transmat"] = arrays["transmat"][:2]
    np.savez(tmp_path / "s.npz", **arrays)
    with pytest.raises(ModelFileError, match="transmat"):
        VQPCAPrior.load(tmp_path / "s.npz")


def test_bad_inputs(walk):
    with pytest.raises(InputDataError, match="shape"):
        VQPCAPrior().fit(walk[:, :20])
    bad = walk.copy()
    bad[3, 7] = np.nan
    with pytest.raises(InputDataError, match="NaN"):
        VQPCAPrior().fit(bad)
    with pytest.raises(InputDataError, match="at least 20 training frames"):
        VQPCAPrior(n_regions=20).fit(walk[:10])
    with pytest.raises(InputDataError, match="n_dims"):
        VQPCAPrior(n_dims=22).fit(walk)
    with pytest.raises(InputDataError, match="not fitted"):
        VQPCAPrior().assign(walk)
    prior = VQPCAPrior(n_regions=4, random_state=0).fit(walk)
    with pytest.raises(InputDataError, match="regions"):
        prior.reconstruct(np.zeros((2, 3)), [0, 9])
    with pytest.raises(InputDataError, match="z"):
        prior.reconstruct(np.zeros((2, 4)), [0, 1])


def test_sklearn_style_parameters():
    prior = VQPCAPrior(n_regions=7, random_state=3)
    params = prior.get_params()
    assert params["n_regions"] == 7 and params["random_state"] == 3 and set(params) >= {"n_dims", "tol", "reg"}
    assert prior.set_params(n_dims=2) is prior and prior.n_dims == 2
    with pytest.raises(InputDataError, match="no parameter"):
        prior.set_params(bogus=1)
    assert not hasattr(prior, "centers_")  # __init__ stores hyperparameters only


def test_the_filter_s_sampling_methods(walk):
    """Step 3 through the prior's own methods: regions drawn by the transitions, the projection
    (Eq. 27) equal to the checked encoding (Eq. 18), the subspace draw's spread Lambda, a zero
    move leaving the pose alone, and the centres ranked as starting poses."""
    prior = VQPCAPrior(n_regions=6, n_dims=3, random_state=0).fit(walk)
    rng = np.random.default_rng(0)
    # Eq. 24: from region 2, the next region's frequencies are a_2j.
    s = prior.sample_regions(np.full(20000, 2), rng)
    freq = np.bincount(s, minlength=6) / len(s)
    np.testing.assert_allclose(freq, prior.transmat_[2], atol=0.015)
    X = walk[:50]
    regions = prior.assign(X)
    z = prior.project(X, regions)
    np.testing.assert_allclose(z, prior.encode(X, regions), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(prior.displace(X, regions, np.zeros_like(z)), X)
    # Moving by z_new - z lands where reconstruction with the template puts it, in the subspace.
    z_new = z + 0.1
    moved = prior.displace(X, regions, z_new - z)
    np.testing.assert_allclose(prior.project(moved, regions), z_new, atol=1e-12)
    # Eq. 23 / step 3c: the draw's covariance is scale * Lambda.
    n = 20000
    draws = prior.sample_subspace(np.zeros((n, 3)), np.full(n, 1), rng, scale=0.25)
    expected = 0.25 * prior.subspace_cov_[1]
    scale = np.sqrt(np.outer(np.diag(expected), np.diag(expected)))
    assert np.abs((np.cov(draws.T) - expected) / scale).max() < 0.05
    typical = prior.typical_poses(3)
    order = np.argsort(-prior.region_weights_, kind="stable")[:3]
    np.testing.assert_array_equal(typical[:, prior.dofs_], prior.centers_[order])
    assert typical.shape == (3, 25) and np.all(typical[:, list(GLOBAL_DOFS)] == 0.0)


# The known HMM the EM test draws from: 4 regions, sticky but unequal rows, two forbidden moves.
KNOWN_TRANSMAT = np.array([[0.85, 0.10, 0.05, 0.00],
                           [0.05, 0.75, 0.15, 0.05],
                           [0.00, 0.10, 0.80, 0.10],
                           [0.20, 0.00, 0.10, 0.70]])
# Tolerance on every a_ij: with ~2,000 frames per region the sampling error of a transition
# frequency is at most ~0.01 (sd), so 0.04 is 4 sd; a uniform matrix (0.25) misses by > 0.4.
TRANSMAT_TOLERANCE = 0.04


def test_em_recovers_a_known_transition_matrix():
    """Sequences drawn from a known HMM (regions = separated Gaussians in the modelled entries,
    moves by KNOWN_TRANSMAT): EM's a_ij, matched to the true regions by their centres, equal the
    known matrix within TRANSMAT_TOLERANCE; so the transitions are learnt, not left uniform."""
    rng = np.random.default_rng(5)
    M, n = 4, len(DEFAULT_DOFS)
    means = rng.normal(0.0, 0.6, (M, n))
    seqs, lengths = [], []
    for _ in range(8):
        T = 1000
        s = np.empty(T, dtype=int)
        s[0] = rng.integers(M)
        for t in range(1, T):
            s[t] = rng.choice(M, p=KNOWN_TRANSMAT[s[t - 1]])
        X = np.zeros((T, 25))
        X[:, list(DEFAULT_DOFS)] = means[s] + rng.normal(0.0, 0.05, (T, n))
        seqs.append(X)
        lengths.append(T)
    prior = VQPCAPrior(n_regions=M, n_dims=3, random_state=0).fit(np.concatenate(seqs), lengths=lengths)
    # The learnt region of each true one: the nearest centre (a permutation when EM found them).
    match = np.array([int(np.argmin(np.linalg.norm(prior.centers_ - mu, axis=1))) for mu in means])
    assert sorted(match) == list(range(M))
    learnt = prior.transmat_[np.ix_(match, match)]
    print("learnt a_ij:\n", learnt.round(3))
    np.testing.assert_allclose(learnt, KNOWN_TRANSMAT, atol=TRANSMAT_TOLERANCE)
    # Drawing the next region follows the learnt matrix (what the tracker's step 3a uses).
    draws = prior.sample_regions(np.full(20000, match[3]), np.random.default_rng(1))
    freq = np.bincount(draws, minlength=M)[match] / 20000
    np.testing.assert_allclose(freq, KNOWN_TRANSMAT[3], atol=0.015)
