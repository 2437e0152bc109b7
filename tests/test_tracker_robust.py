"""Where refinement alone fails and the hybrid filter must not (issue 12), on generated data:
procedural motion rendered by ``synth`` (its true masks, no background subtraction), the visual
hull, and the tracker stepping on those observations, every method self-initialised.

The margins are measured on these fixed cases (recorded in each test), so a change that makes
the hybrid filter lose what sampling buys here fails them. The robustness bench
(``bench/robustness.py``) has the same comparison on real motion capture."""

import numpy as np

from hybridtrack.api import make_tracker
from hybridtrack.body import BodyDimensions
from hybridtrack.pipeline import track


def _case(kind, fps, n_cameras, n_frames, size, seed=22):
    """Train a prior on one procedural take, render another: ``(prior, observations, truth)``."""
    from hybridtrack.cameras import Rig
    from hybridtrack.frames import Observation
    from hybridtrack.hull import HullConfig, visual_hull
    from hybridtrack.mocap import procedural
    from hybridtrack.prior import VQPCAPrior
    from hybridtrack.synth import Renderer, SynthConfig, body_scale

    body = BodyDimensions()
    train = procedural.generate(kind, 200, fps=fps, seed=21, body=body)
    test = procedural.generate(kind, n_frames, fps=fps, seed=seed, body=body)
    prior = VQPCAPrior(n_regions=12, n_dims=3, random_state=0).fit(train.poses)
    prior.body = body
    rig = Rig.default(n_cameras, size)
    renderer = Renderer(rig, SynthConfig(noise="none", seed=0, size=size), scale=body_scale(test.joints))
    obs = []
    for t in range(n_frames):
        masks = renderer.render_frame(test.joints[t], {k: v[t] for k, v in test.extras.items()}, t).masks
        hull = visual_hull(masks, rig, HullConfig(points_per_view=150))
        obs.append(Observation(hull.points, hull.normals))
    return prior, obs, test.joints


def _errors(prior, obs, truth, method, **filter_overrides):
    """Per-frame mean joint error (mm) of ``method`` on the observations."""
    tracker = make_tracker(prior, method, threads=2, seed=0, **filter_overrides)
    result, _ = track(list(enumerate(obs)), tracker)
    return np.linalg.norm(result.joints - truth, axis=2).mean(axis=1)


def test_three_camera_walk_icp_drifts_hybrid_holds():
    """A walk at 30 Hz seen by 3 cameras (320 x 240): the hull has ghost volumes and holes, and
    refinement alone drifts onto them. Measured: icp 64.2 mm mean joint error (worst frame 82),
    hybrid 28.3 (worst 47; 27.9 / 43 before the margins of issue 12's fourth round, 27.4 / 44
    before the coarse-to-fine sampling of its third, 36.9 / 65 with 4 or 8 samples kept). Held
    to: icp at least 20 mm worse on the mean, hybrid's worst frame under 60 mm."""
    prior, obs, truth = _case("walk", 30.0, 3, 20, (320, 240))
    icp, hybrid = _errors(prior, obs, truth, "icp"), _errors(prior, obs, truth, "hybrid")
    print(f"3-camera walk: icp {icp.mean():.1f} (worst {icp.max():.1f}), hybrid {hybrid.mean():.1f} "
          f"(worst {hybrid.max():.1f}) mm")
    assert icp.mean() - hybrid.mean() >= 20.0
    assert hybrid.max() < 60.0


def test_fast_punch_at_15_hz_icp_loses_the_arms_hybrid_holds():
    """Procedural punches at 15 Hz (wrists up to ~5 m/s: 35 cm between frames) seen by 3
    cameras (240 x 180). Measured: icp 33.5 mm mean joint error (worst frame 65.2), hybrid 27.1
    (worst 37.6; 37.3 before the margins of issue 12's fourth round). Held to: icp at least 5
    mm worse on the mean and 20 mm on the worst frame.
    (With 7 cameras both track these punches within 1 mm of each other: the filter's
    sampling pays where the views are few.)"""
    prior, obs, truth = _case("box", 15.0, 3, 12, (240, 180))
    icp, hybrid = _errors(prior, obs, truth, "icp"), _errors(prior, obs, truth, "hybrid")
    print(f"15 Hz punches: icp {icp.mean():.1f} (worst {icp.max():.1f}), hybrid {hybrid.mean():.1f} "
          f"(worst {hybrid.max():.1f}) mm")
    assert icp.mean() - hybrid.mean() >= 5.0
    assert icp.max() - hybrid.max() >= 20.0


def test_the_gated_hybrid_is_thread_count_independent():
    """The gate's decisions (sample or not) depend on D alone, which is identical for any thread
    count, so the whole track is too."""
    prior, obs, truth = _case("walk", 30.0, 3, 6, (160, 120))

    def poses(t):
        tracker = make_tracker(prior, "hybrid", threads=t, seed=1)
        return track(list(enumerate(obs)), tracker)[0].poses

    np.testing.assert_array_equal(poses(1), poses(2))
