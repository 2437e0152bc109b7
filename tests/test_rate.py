"""The prior used at another frame rate than its training rate (hybridtrack.rate): the k-step
transitions, what the tracker is given at a take's rate, and the rate kept in the model file."""

from __future__ import annotations

import numpy as np
import pytest

from hybridtrack.errors import InputDataError
from hybridtrack.prior import DEFAULT_DOFS, VQPCAPrior
from hybridtrack.rate import adapt_to_rate, prior_at_rate, steps_per_frame, transitions_at
from hybridtrack.tracker import FilterConfig, Tracker, TrackerConfig

# A known 60 Hz chain (as tests/test_prior.py's): sticky, unequal rows, two forbidden moves.
A60 = np.array([[0.85, 0.10, 0.05, 0.00],
                [0.05, 0.75, 0.15, 0.05],
                [0.00, 0.10, 0.80, 0.10],
                [0.20, 0.00, 0.10, 0.70]])


def test_transitions_at_is_the_matrix_power_and_stays_stochastic():
    for k in (1, 2, 4):
        np.testing.assert_allclose(transitions_at(A60, k), np.linalg.matrix_power(A60, k), atol=1e-12)
    for k in (0.5, 1.5, 2.7, 4.0, 8.3):
        P = transitions_at(A60, k)
        assert np.all(P >= 0) and np.allclose(P.sum(axis=1), 1.0, atol=1e-12)
    # Half a step: the chain stays put with probability 1/2 more (the blend of I and A).
    np.testing.assert_allclose(transitions_at(A60, 0.5), 0.5 * np.eye(4) + 0.5 * A60, atol=1e-12)
    # More steps, less memory: the diagonal falls towards the stationary distribution.
    assert np.all(np.diag(transitions_at(A60, 4)) < np.diag(A60) - 0.1)
    with pytest.raises(InputDataError, match="steps"):
        transitions_at(A60, 0.0)
    assert steps_per_frame(60.0, 15.0) == 4.0 and steps_per_frame(None, 15.0) == 1.0 and steps_per_frame(60.0, None) == 1.0


def _draw(rng, T, n_seq, means):
    seqs, states = [], []
    for _ in range(n_seq):
        s = np.empty(T, dtype=int)
        s[0] = rng.integers(len(means))
        for t in range(1, T):
            s[t] = rng.choice(len(means), p=A60[s[t - 1]])
        X = np.zeros((T, 25))
        X[:, list(DEFAULT_DOFS)] = means[s] + rng.normal(0.0, 0.05, (T, means.shape[1]))
        seqs.append(X)
        states.append(s)
    return seqs


def test_a_60hz_prior_used_at_15hz_moves_as_a_prior_learnt_at_15hz():
    """Sequences drawn from a known 60 Hz HMM. A prior learnt on them (fps 60) and used at 15 Hz
    (prior_at_rate: A^4) has, region for region, the transitions of a prior learnt on the same
    sequences taken every 4th frame (fps 15), within 0.06 on every a_ij (each a_ij of the 15 Hz
    prior comes from ~500 moves per region: sd <= 0.022, so 0.06 is ~3 sd); the 60 Hz matrix used
    as it is misses by more than 0.15 (the mistake this module corrects)."""
    rng = np.random.default_rng(5)
    means = rng.normal(0.0, 0.6, (4, len(DEFAULT_DOFS)))
    seqs = _draw(rng, 1000, 8, means)
    p60 = VQPCAPrior(n_regions=4, n_dims=3, random_state=0).fit(np.concatenate(seqs), lengths=[1000] * 8, fps=60.0)
    sub = [x[o::4] for x in seqs for o in range(4)]
    p15 = VQPCAPrior(n_regions=4, n_dims=3, random_state=0).fit(np.concatenate(sub), lengths=[len(x) for x in sub], fps=15.0)

    def matched(p):
        m = np.array([int(np.argmin(np.linalg.norm(p.centers_ - mu, axis=1))) for mu in means])
        assert sorted(m) == [0, 1, 2, 3]
        return p.transmat_[np.ix_(m, m)]

    at15 = prior_at_rate(p60, 15.0)
    assert at15.fps == 15.0 and p60.fps == 60.0 and at15.centers_ is p60.centers_
    learnt15, used15, raw = matched(p15), matched(at15), matched(p60)
    print("learnt at 15 Hz:\n", learnt15.round(3), "\n60 Hz prior at 15 Hz:\n", used15.round(3))
    np.testing.assert_allclose(used15, learnt15, atol=0.06)
    np.testing.assert_allclose(used15, np.linalg.matrix_power(A60, 4), atol=0.06)
    assert np.abs(raw - learnt15).max() > 0.15
    # At its own rate the prior is used as it is.
    assert prior_at_rate(p60, 60.0) is p60


@pytest.fixture(scope="module")
def small_prior():
    from hybridtrack.mocap.procedural import generate

    clip = generate("walk", 120, fps=60.0, seed=3)
    return VQPCAPrior(n_regions=5, n_dims=3, random_state=0).fit(clip.poses, fps=60.0)


def test_the_tracker_gets_one_frames_worth_of_prior_steps(small_prior):
    same = Tracker(TrackerConfig(filter=FilterConfig(fps=60.0)), prior=small_prior)
    # At the prior's rate nothing changes: the same prior object, the same settings.
    assert same.model.prior is small_prior and same.rate["steps_per_frame"] == 1.0
    assert same.proposal.config.subspace_scale == FilterConfig().subspace_scale
    base = FilterConfig()
    tr = Tracker(TrackerConfig(filter=FilterConfig(fps=15.0)), prior=small_prior)
    assert tr.rate == {"steps_per_frame": 4.0, "parts": ["transitions", "spread", "dynamics"]}
    np.testing.assert_allclose(tr.model.prior.transmat_, np.linalg.matrix_power(small_prior.transmat_, 4), atol=1e-12)
    # The spread of a random walk over 4 steps (variance x 4; here capped at the region's Lambda).
    assert tr.proposal.config.subspace_scale == pytest.approx(min(4 * base.subspace_scale, 1.0))
    assert tr.model.dynamics.config.translation_sigma == pytest.approx(2 * base.translation_sigma)
    assert tr.model.dynamics.config.heading_sigma == pytest.approx(2 * base.heading_sigma)
    # The given prior and config are left alone; the run's config records the take's rate.
    assert tr.prior is small_prior and tr.config.filter.fps == 15.0
    assert np.all(np.diag(small_prior.transmat_) > np.diag(tr.model.prior.transmat_) - 1e-12)
    off = Tracker(TrackerConfig(filter=FilterConfig(fps=15.0, rate_adapt="off")), prior=small_prior)
    assert off.model.prior is small_prior and off.proposal.config.subspace_scale == base.subspace_scale
    stiff = Tracker(TrackerConfig(filter=FilterConfig(fps=30.0, rate_adapt="stiffness")), prior=small_prior)
    assert stiff.model.refine_config.stiffness == pytest.approx(TrackerConfig().refine.stiffness / 2)
    with pytest.raises(InputDataError, match="rate_adapt"):
        FilterConfig(rate_adapt="transitions,speed")
    with pytest.raises(InputDataError, match="fps"):
        FilterConfig(fps=0.0)
    # A prior whose rate is unknown (files written before it was recorded) is used as it is.
    unknown = type(small_prior).__new__(type(small_prior))
    unknown.__dict__.update(small_prior.__dict__, fps=None)
    cfg, p, info = adapt_to_rate(TrackerConfig(filter=FilterConfig(fps=15.0)), unknown)
    assert p is unknown and info["steps_per_frame"] == 1.0


def test_the_training_rate_is_kept_in_the_model_file(small_prior, tmp_path):
    small_prior.save(tmp_path / "m.npz")
    assert VQPCAPrior.load(tmp_path / "m.npz").fps == 60.0
    # A prior fitted without a rate (as every file before the rate was recorded): none is kept.
    old = VQPCAPrior(n_regions=5, n_dims=3, random_state=0).fit(small_prior.typical_poses(5).repeat(4, axis=0)
                                                               + np.random.default_rng(0).normal(0, 0.01, (20, 25)))
    old.save(tmp_path / "old.npz")
    assert VQPCAPrior.load(tmp_path / "old.npz").fps is None
    with pytest.raises(InputDataError, match="fps"):
        VQPCAPrior(n_regions=2).fit(np.zeros((4, 25)), fps=-1.0)
