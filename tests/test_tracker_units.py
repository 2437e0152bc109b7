"""Pieces of the particle filter that need no sequence: resampling, weights, configs, proposals,
the PF baseline."""

import dataclasses

import numpy as np
import pytest
from hypothesis import given, strategies as st

from hybridtrack.body import N_DOF, forward_kinematics
from hybridtrack.errors import InputDataError
from hybridtrack.geometry import sample_surface
from hybridtrack.init import InitConfig
from hybridtrack.frames import Observation
from hybridtrack.proposals import PROPOSALS, DiffusionConfig, DiffusionProposal, HybridConfig, IcpProposal
from hybridtrack.tracker import FilterConfig, Tracker, TrackerConfig
from hybridtrack.weights import Weights


@given(st.lists(st.floats(-50, 0), min_size=1, max_size=200), st.integers(0, 2**32 - 1))
def test_weights_sum_to_one_and_resampling_follows_them(log_w, seed):
    weights = Weights(log_w)
    w, ess = weights.w, weights.ess
    assert w.sum() == pytest.approx(1.0)
    assert 1.0 - 1e-9 <= ess <= len(w) + 1e-9
    idx = weights.resample(np.random.default_rng(seed))
    counts = np.bincount(idx, minlength=len(w))
    # Systematic resampling keeps each count within one of N * w.
    assert np.all(np.abs(counts - len(w) * w) < 1.0 + 1e-9)
    # Shifting every log-weight changes nothing.
    np.testing.assert_allclose(Weights(np.array(log_w) + 7.0).w, w, rtol=1e-12, atol=1e-15)


def test_weights_are_immutable():
    weights = Weights([0.0, -1.0])
    with pytest.raises(AttributeError):
        weights.log_w = np.zeros(2)
    with pytest.raises(ValueError):
        weights.w[0] = 1.0
    with pytest.raises(ValueError):
        weights.log_w[0] = 1.0


def test_filter_config_is_checked():
    with pytest.raises(InputDataError, match="method"):
        FilterConfig(method="magic")
    with pytest.raises(InputDataError, match="n_particles"):
        FilterConfig(n_particles=0)
    assert FilterConfig(method="icp", n_particles=50).particles == 1
    assert FilterConfig(method="pf").particles == 1000
    with pytest.raises(InputDataError, match="prior"):
        Tracker(TrackerConfig(filter=FilterConfig(method="hybrid"), refine=None))


def test_every_method_is_a_proposal_configured_from_the_flat_filter_config():
    assert tuple(PROPOSALS) == ("hybrid", "icp", "pf", "apf")
    f = FilterConfig(method="apf", pf_sigma_angle=0.1, apf_layers=3, n_particles=7)
    p = f.proposal()
    assert p.n_particles == 7 and p.config.layers == 3 and p.config.diffusion == DiffusionConfig(15.0, 0.1)
    assert isinstance(FilterConfig(method="icp").proposal(), IcpProposal)
    hybrid = FilterConfig(keep_residual=False).proposal()
    assert hybrid.config == HybridConfig(subspace_scale=0.25, keep_residual=False, keep_previous=True)
    # The flat fields' defaults are the typed configs' defaults (one source).
    assert FilterConfig().proposal().config == HybridConfig()
    # An old summary.json's filter section still makes the same config.
    old = {"method": "pf", "n_particles": 300, "estimate": "map", "subspace_scale": 0.25, "keep_residual": True,
           "translation_sigma": 15.0, "heading_sigma": 0.04, "velocity_damping": 0.8, "keep_previous": True,
           "pf_sigma_translation": 15.0, "pf_sigma_angle": 0.06, "apf_layers": 5, "apf_alpha": 0.5,
           "lost_distance": 600.0, "lost_ess": 0.0, "lost_frames": 3, "icp_iterations": 30}
    assert FilterConfig(**old) == FilterConfig(method="pf", n_particles=300)
    new = dataclasses.asdict(FilterConfig(**old))
    assert {k: v for k, v in new.items() if k in old} == old
    # Settings added since (issue 12) take their defaults.
    assert set(new) - set(old) == {"anchor_iterations", "gate", "gate_window", "lost_ratio", "reinit_if_better",
                                   "stage", "stage_gain", "gate_distance", "limb_resets", "reset_penalty", "swaps",
                                   "limb_search", "search_keep", "coarse_keep", "coarse_iterations",
                                   "coarse_stride", "relative_particles", "relative_resets", "reinit_limb_search",
                                   "search_margin", "anchor_margin"}
    assert {k: new[k] for k in set(new) - set(old)} == {k: getattr(FilterConfig(), k) for k in set(new) - set(old)}


class _StandStill:
    """A new method is one class: here, every particle stays where it was."""

    n_particles, resamples, needs_prior = 5, True, False

    def propose(self, X, s, history, obs, rng, model):
        return X, model.distance(X, obs), s


def test_a_new_method_is_one_class():
    poses = _walk(3)
    tr = Tracker(TrackerConfig(refine=None), proposal=_StandStill())
    s = sample_surface(poses[0], 300, rng=0)
    first = tr.step(Observation(s.points, s.normals), 0, truth=poses[0])
    second = tr.step(Observation(s.points, s.normals), 1)
    assert tr.particles.shape == (5, N_DOF)
    np.testing.assert_array_equal(first.pose, second.pose)


def test_the_proposal_given_and_the_one_named_run_identically():
    poses = _walk(4)

    def run(tr):
        return [tr.step(Observation(*sample_surface(x, 500, rng=f)[:2]), f, truth=poses[0]).pose
                for f, x in enumerate(poses)]

    cfg = TrackerConfig(filter=FilterConfig(method="pf", n_particles=40), refine=None, seed=2)
    named = run(Tracker(cfg))
    given_ = run(Tracker(cfg, proposal=DiffusionProposal(DiffusionConfig(), n_particles=40)))
    np.testing.assert_array_equal(np.array(named), np.array(given_))


def _walk(T):
    from hybridtrack.body import DOF_INDEX as I

    t = np.arange(T) / 60.0
    x = np.zeros((T, N_DOF))
    x[:, 2], x[:, 1] = 950.0, 1200.0 * t
    x[:, I["r_hip_rx"]], x[:, I["l_hip_rx"]] = 0.4 * np.sin(2 * np.pi * t), -0.4 * np.sin(2 * np.pi * t)
    x[:, I["r_knee_rx"]] = -0.5 * (1 + np.sin(2 * np.pi * t))
    x[:, I["r_elbow_rx"]] = 0.3
    return x


def test_pf_baseline_follows_a_walk_from_the_true_start_and_is_reproducible():
    poses = _walk(12)

    def run(threads):
        tr = Tracker(TrackerConfig(filter=FilterConfig(method="pf", n_particles=300), refine=None, seed=5,
                                   threads=threads))
        out = []
        for f, x in enumerate(poses):
            s = sample_surface(x, 800, rng=f)
            out.append(tr.step(Observation(s.points, s.normals), f, truth=poses[0]))
        return out

    a, b = run(1), run(2)
    for ra, rb in zip(a, b):
        np.testing.assert_array_equal(ra.pose, rb.pose)
    err = [np.linalg.norm(r.joints - forward_kinematics(x).joints, axis=1).mean() for r, x in zip(a, poses)]
    assert max(err) < 80.0


def test_an_empty_frame_is_predicted_not_fatal():
    poses = _walk(3)
    tr = Tracker(TrackerConfig(filter=FilterConfig(method="pf", n_particles=50), refine=None))
    before = tr.step(Observation(np.zeros((0, 3)), np.zeros((0, 3))), 0)
    assert np.all(np.isnan(before.pose)) and before.lost
    s = sample_surface(poses[0], 500, rng=0)
    tr.step(Observation(s.points, s.normals), 0, truth=poses[0])
    r = tr.step(Observation(np.zeros((0, 3)), np.zeros((0, 3))), 1)
    assert np.isnan(r.distance) and r.n_points == 0 and np.all(np.isfinite(r.pose))


@pytest.mark.parametrize("method,overrides", [
    ("hybrid", {}),
    ("hybrid", {"keep_residual": False, "keep_previous": False, "estimate": "mean"}),
    ("hybrid", {"gate": None}),  # the anchored particle 0, sampling every frame
    ("hybrid", {"gate": None, "anchor_iterations": None}),  # the paper's: every particle sampled
    ("apf", {"apf_layers": 3}),
    ("icp", {"lost_distance": -1.0, "lost_ratio": 0.0, "lost_frames": 1, "reinit_if_better": False}),  # lost every frame: re-initialised
])
def test_every_proposal_gives_the_same_track_for_any_thread_count(method, overrides):
    from hybridtrack.prior import VQPCAPrior

    poses = _walk(60)
    prior = VQPCAPrior(n_regions=4, n_dims=2, random_state=0).fit(poses)
    obs = [Observation(*sample_surface(x, 300, rng=f)[:2]) for f, x in enumerate(poses[:3])]

    def run(threads):
        f = FilterConfig(method=method, n_particles=6 if method == "hybrid" else 12, **overrides)
        tr = Tracker(TrackerConfig(filter=f, threads=threads, seed=3, init=InitConfig(headings=4, poses_per_heading=2)),
                     prior=prior)
        return [tr.step(o, k) for k, o in enumerate(obs)]

    a, b = run(1), run(2)
    for ra, rb in zip(a, b):
        np.testing.assert_array_equal(ra.pose, rb.pose)
        assert ra.distance == rb.distance and ra.reinitialised == rb.reinitialised
    if method == "icp":
        assert all(r.reinitialised for r in a)


def test_the_gate_samples_only_when_refinement_alone_fits_worse():
    """Hybrid's particle 0 is refined as icp would; the other particles are sampled only when its
    D rises over gate x the recent frames' median (HybridConfig): on a steady walk the set
    shrinks to particle 0; an arm the refinement cannot follow opens the gate again."""
    from hybridtrack.body import DOF_NAMES
    from hybridtrack.prior import VQPCAPrior

    poses = _walk(60)
    prior = VQPCAPrior(n_regions=4, n_dims=2, random_state=0).fit(poses)

    def seen(x, f):
        # Surface points with 3 mm of noise, as a hull has: a perfect fit's D is then the noise's,
        # steady from frame to frame (noise-free points give a D of ~1e-3 that round-off moves by
        # more than the gate's 1.5x, and the test then hung on the platform's last bits).
        points, normals = sample_surface(x, 400, rng=f)[:2]
        return Observation(points + np.random.default_rng(100 + f).normal(0.0, 3.0, points.shape), normals)

    obs = [seen(x, f) for f, x in enumerate(poses[:6])]
    cfg = TrackerConfig(filter=FilterConfig(n_particles=6, gate=1.5), seed=3)
    hybrid = Tracker(cfg, prior=prior)
    sizes = []
    for f, o in enumerate(obs):
        h = hybrid.step(o, f, truth=poses[0])
        sizes.append(len(hybrid.particles))
        if f >= 2 and sizes[-1] == 1:
            # Shut: the estimate is the anchor (icp's refinement of the predicted last estimate).
            assert h.distance <= 1.5 * np.median(hybrid.proposal._recent[:-1])
    assert sizes[1] == 6 and 1 in sizes[2:]
    # The right forearm swung up 1.2 rad between two frames: refinement alone fits it worse, and
    # the gate opens (all particles sampled and refined).
    jump = poses[6].copy()
    jump[DOF_NAMES.index("r_shoulder_rx")] += 1.2
    hybrid.step(seen(jump, 6), 6)
    assert len(hybrid.particles) == 6
