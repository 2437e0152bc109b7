"""Pieces of the particle filter that need no sequence: resampling, weights, the PF baseline."""

import numpy as np
import pytest
from hypothesis import given, strategies as st

from hybridtrack.body import N_DOF, forward_kinematics
from hybridtrack.errors import InputDataError
from hybridtrack.geometry import sample_surface
from hybridtrack.tracker import FilterConfig, Observation, Tracker, TrackerConfig, normalised_weights, systematic_resample


@given(st.lists(st.floats(-50, 0), min_size=1, max_size=200), st.integers(0, 2**32 - 1))
def test_weights_sum_to_one_and_resampling_follows_them(log_w, seed):
    w, ess = normalised_weights(np.array(log_w))
    assert w.sum() == pytest.approx(1.0)
    assert 1.0 - 1e-9 <= ess <= len(w) + 1e-9
    idx = systematic_resample(w, np.random.default_rng(seed))
    counts = np.bincount(idx, minlength=len(w))
    # Systematic resampling keeps each count within one of N * w.
    assert np.all(np.abs(counts - len(w) * w) < 1.0 + 1e-9)


def test_filter_config_is_checked():
    with pytest.raises(InputDataError, match="method"):
        FilterConfig(method="magic")
    with pytest.raises(InputDataError, match="n_particles"):
        FilterConfig(n_particles=0)
    assert FilterConfig(method="icp", n_particles=50).particles == 1
    assert FilterConfig(method="pf").particles == 1000
    with pytest.raises(InputDataError, match="prior"):
        Tracker(TrackerConfig(filter=FilterConfig(method="hybrid"), refine=None))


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
