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
