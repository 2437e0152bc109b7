"""The hybrid filter's limb hypotheses (issue 12): left/right swaps and the limb search that the
initialisation runs, on the body model's own exact silhouettes."""

from __future__ import annotations

import numpy as np
import pytest

from hybridtrack.body import BodyDimensions, forward_kinematics, rest_pose, standing_height
from hybridtrack.cameras import Rig
from hybridtrack.errors import InputDataError
from hybridtrack.frames import Observation
from hybridtrack.hull import visual_hull
from hybridtrack.proposals import HybridConfig, limb_resets, limb_search, swapped
from hybridtrack.tracker import FilterConfig, Tracker, TrackerConfig

from test_hull import _body_masks


def test_a_swap_exchanges_and_mirrors_the_limbs():
    rng = np.random.default_rng(0)
    x = rng.normal(size=25)
    for pair in ("legs", "arms"):
        np.testing.assert_array_equal(swapped(swapped(x, pair), pair), x)
    y = swapped(x, "legs")
    np.testing.assert_array_equal(y[14:18], x[18:22] * [1, -1, -1, 1])
    np.testing.assert_array_equal(y[:14], x[:14])
    np.testing.assert_array_equal(y[22:], x[22:])
    # A symmetric pose is its own swap.
    z = np.zeros(25)
    z[[14, 18]] = 0.4
    np.testing.assert_array_equal(swapped(z, "legs"), z)


def test_limb_resets_replace_the_first_particles_only():
    class _Prior:
        centers_ = np.zeros((3, 21))

        def typical_poses(self, n):
            return np.tile(np.linspace(0.1, 0.3, 3)[:, None], (1, 25))

    X = np.zeros((10, 25))
    x = np.arange(25, dtype=float)
    out = limb_resets(X, x, 7, _Prior(), np.random.default_rng(0))
    np.testing.assert_array_equal(out[1], swapped(x, "legs"))
    np.testing.assert_array_equal(out[2], swapped(x, "arms"))
    np.testing.assert_array_equal(out[3, 6:10], x[10:14] * [1, -1, -1, 1])  # r_arm := l_arm mirrored
    np.testing.assert_array_equal(out[3, 10:], x[10:])
    assert np.all(out[7, 6:10] > 0) and np.all(out[7, 6:10] < 0.4)  # r_arm from a centre
    np.testing.assert_array_equal(out[7, 10:], x[10:])
    np.testing.assert_array_equal(out[[0, 8, 9]], X[[0, 8, 9]])
    with pytest.raises(InputDataError, match="limb_resets"):
        HybridConfig(limb_resets=-1)


def test_limb_search_undoes_a_left_right_leg_swap_that_refinement_keeps():
    """A kick (right hip 60 degrees forward) started from the legs swapped: refinement alone
    keeps the kick on the wrong leg (measured: 197 mm mean joint error); the limb search finds
    the right one (measured: 8.5 mm, D 232 -> 70 mm^2)."""
    rig = Rig.default()
    body = BodyDimensions()
    truth = rest_pose(standing_height(body))
    truth[[14, 17, 18, 21, 6, 10]] = [1.05, -0.3, -0.15, -0.1, 0.3, -0.2]
    hull = visual_hull(_body_masks(rig, truth, body), rig)
    tracker = Tracker(TrackerConfig(filter=FilterConfig(method="icp")), body=body)
    obs = Observation(hull.points, hull.normals)

    def refine_fn(X):
        return tracker.model.refine(tracker.limits.clamp(X), obs, 15)

    def error(x):
        return np.linalg.norm(forward_kinematics(x, body).joints - forward_kinematics(truth, body).joints, axis=1).mean()

    start = swapped(truth, "legs")
    x_ref, d_ref = refine_fn(start[None, :])
    x_s, d_s = limb_search(x_ref[0], float(d_ref[0]), refine_fn, None, rounds=2)
    print(f"refined {error(x_ref[0]):.1f} mm (D {d_ref[0]:.0f}), limb search {error(x_s):.1f} mm (D {d_s:.0f})")
    assert error(x_ref[0]) > 60.0
    assert error(x_s) < 15.0 and d_s < d_ref[0]


def _kick_case():
    rig = Rig.default()
    body = BodyDimensions()
    truth = rest_pose(standing_height(body))
    truth[[14, 17, 18, 21, 6, 10]] = [1.05, -0.3, -0.15, -0.1, 0.3, -0.2]
    hull = visual_hull(_body_masks(rig, truth, body), rig)
    return body, truth, Observation(hull.points, hull.normals)


def test_the_coarse_limb_search_refines_only_its_best_candidates_fully_and_still_finds_the_leg():
    """Coarse to fine (``HybridConfig.search_keep``): every candidate refined cheaply against a
    subsample, only ``keep`` of them fully, and the swapped kick is still undone."""
    body, truth, obs = _kick_case()
    tracker = Tracker(TrackerConfig(filter=FilterConfig(method="icp")), body=body)
    full_sizes, coarse_sizes = [], []

    def refine_fn(X):
        full_sizes.append(len(X))
        return tracker.model.refine(tracker.limits.clamp(X), obs, 15)

    def coarse_fn(X):
        coarse_sizes.append(len(X))
        return tracker.model.refine(tracker.limits.clamp(X), Observation(obs.points[::4], obs.normals[::4]), 5)

    x_ref, d_ref = refine_fn(swapped(truth, "legs")[None, :])
    full_sizes.clear()
    x_s, d_s = limb_search(x_ref[0], float(d_ref[0]), refine_fn, None, rounds=2, coarse_fn=coarse_fn, keep=6)
    err = np.linalg.norm(forward_kinematics(x_s, body).joints - forward_kinematics(truth, body).joints, axis=1).mean()
    assert full_sizes and set(full_sizes) == {6} and min(coarse_sizes) > 6
    assert err < 15.0 and d_s < d_ref[0]


def test_coarse_sampling_keeps_particle_0_and_the_best_few():
    """With the gate open and ``coarse_keep`` k, the frame's particle set is the refined particle
    0 (refinement alone's pose: the filter never holds less than icp) and k refined samples, each
    fitting at least as well as the coarse stage left it; bad settings are refused."""
    from hybridtrack.prior import VQPCAPrior

    body, truth, obs = _kick_case()
    rng = np.random.default_rng(0)
    poses = truth[None, :] + rng.normal(scale=0.05, size=(200, 25)) * (np.arange(25) >= 6)
    prior = VQPCAPrior(n_regions=4, n_dims=3, random_state=0).fit(poses)
    # gate_distance 0: every frame samples.
    cfg = TrackerConfig(filter=FilterConfig(method="hybrid", gate_distance=0.0, coarse_keep=5))
    tr = Tracker(cfg, prior=prior, body=body)
    tr.step(obs, 0, truth=truth)
    r = tr.step(obs, 1)
    assert len(tr.particles) == 6 and r.ess > 1.0
    icp = Tracker(TrackerConfig(filter=FilterConfig(method="icp")), prior=prior, body=body)
    icp.step(obs, 0, truth=truth)
    icp.step(obs, 1)
    np.testing.assert_allclose(tr.particles[0], icp.particles[0], atol=1e-9)
    assert r.distance <= float(icp.model.distance(icp.particles[:1], obs)[0]) + 1e-9
    for bad in ({"coarse_keep": 0}, {"search_keep": 0}, {"relative_particles": 0}, {"coarse_iterations": 0},
                {"relative_resets": -1}):
        with pytest.raises(InputDataError):
            FilterConfig(**bad).proposal()


def test_the_limb_search_runs_at_the_first_initialisation_only_unless_asked():
    """``reinit_limb_search`` off (the default): a lost track's re-initialisation keeps the
    global search's pose as it is (the kick stays on the wrong leg); the first initialisation,
    or a re-initialisation with the setting on, finds the right leg."""
    from hybridtrack.proposals import HybridProposal

    body, truth, obs = _kick_case()
    tracker = Tracker(TrackerConfig(filter=FilterConfig(method="icp")), body=body)

    def refine_fn(X):
        return tracker.model.refine(tracker.limits.clamp(X), obs, 15)

    def error(x):
        return np.linalg.norm(forward_kinematics(x, body).joints - forward_kinematics(truth, body).joints, axis=1).mean()

    x_ref, d_ref = refine_fn(swapped(truth, "legs")[None, :])
    x0, d0 = x_ref[0], float(d_ref[0])
    x_r, d_r = HybridProposal().improve_start(x0, d0, refine_fn, None, reinit=True)
    assert d_r == d0 and np.array_equal(x_r, x0)
    x_f, d_f = HybridProposal().improve_start(x0, d0, refine_fn, None)
    assert error(x_f) < 15.0 and d_f < d0
    x_a, d_a = HybridProposal(HybridConfig(reinit_limb_search=True)).improve_start(x0, d0, refine_fn, None, reinit=True)
    assert error(x_a) < 15.0 and d_a < d0
