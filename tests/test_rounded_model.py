"""The rounded body model (issue 11): selectable beside the paper's cylinders, the same 25 DoF
and 15 joints, its nearest points checked against a NumPy twin built from the primitives."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hybridtrack._reference_shapes import nearest_rounded
from hybridtrack.body import BODY_MODELS, BodyDimensions, forward_kinematics, rest_pose, standing_height
from hybridtrack.errors import ModelFileError
from hybridtrack.geometry import distance_term, nearest_points, sample_surface

ROUNDED = BodyDimensions().with_model("rounded")


def _pose(rng, spread=0.8):
    x = rest_pose(standing_height(ROUNDED) + ROUNDED.foot_height)
    x[3:] += rng.uniform(-spread, spread, 22)
    return x


def test_the_model_is_a_field_of_the_body_and_round_trips():
    assert BODY_MODELS == ("cylinders", "rounded")
    assert BodyDimensions.from_array(ROUNDED.to_array()) == ROUNDED
    assert BodyDimensions.from_dict(json.loads(json.dumps(ROUNDED.to_dict()))) == ROUNDED
    # A cylinder body's file is as before (no "model" entry), and reads back as cylinders.
    assert "model" not in BodyDimensions().to_dict()
    assert BodyDimensions.from_dict(BodyDimensions().to_dict()).model == "cylinders"
    with pytest.raises(ModelFileError, match="model must be one of"):
        BodyDimensions(model="spheres")
    bad = ROUNDED.to_array()
    bad[-1] = 0.5
    with pytest.raises(ModelFileError, match="model entry"):
        BodyDimensions.from_array(bad)


def test_joints_do_not_depend_on_the_surface():
    x = _pose(np.random.default_rng(0))
    np.testing.assert_array_equal(forward_kinematics(x, ROUNDED).joints, forward_kinematics(x, BodyDimensions()).joints)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_nearest_points_match_the_numpy_twin(seed):
    rng = np.random.default_rng(seed)
    x = _pose(rng)
    j = forward_kinematics(x, ROUNDED).joints
    p = j[rng.integers(0, 15, 60)] + rng.normal(0.0, 120.0, (60, 3))
    got = nearest_points(x, p, ROUNDED)
    q, n, part, d = nearest_rounded(x, p, ROUNDED)
    np.testing.assert_allclose(got.distance, d, atol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(got.points - p, axis=1), got.distance, atol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(got.normals, axis=1), 1.0, atol=1e-9)
    # The same part wherever the nearest two parts do not tie; there, the same point.
    same = part == got.part
    assert same.mean() > 0.9
    np.testing.assert_allclose(got.points[same], q[same], atol=1e-5)


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), heading=st.floats(-3.0, 3.0), shift=st.floats(-2000.0, 2000.0))
def test_distance_is_invariant_under_a_rigid_motion_of_body_and_points(seed, heading, shift):
    rng = np.random.default_rng(seed)
    x = _pose(rng)
    x[3] = x[4] = x[5] = 0.0
    p = x[:3] + rng.normal(0.0, 500.0, (40, 3))
    d0 = nearest_points(x, p, ROUNDED).distance
    y = x.copy()
    y[5] = heading
    y[0] += shift
    c, s = np.cos(heading), np.sin(heading)
    Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    p2 = (p - x[:3]) @ Rz.T + y[:3]
    np.testing.assert_allclose(nearest_points(y, p2, ROUNDED).distance, d0, atol=1e-7)


def test_the_rounded_surface_has_feet_that_reach_forward_and_round_ends():
    x = rest_pose(standing_height(ROUNDED) + ROUNDED.foot_height)
    # Ahead of the right ankle at sole height: the cylinders' shank ends there, the rounded foot goes on.
    ankle = forward_kinematics(x, ROUNDED).joints[11]
    toe_probe = np.array([[ankle[0], ankle[1] + 100.0, 15.0]])
    assert nearest_points(x, toe_probe, ROUNDED).distance[0] < 15.0
    assert nearest_points(x, toe_probe, BodyDimensions()).distance[0] > 30.0
    # D of the rounded model's own surface samples is lowest at the pose they came from.
    rng = np.random.default_rng(3)
    s = sample_surface(x, 800, BodyDimensions(), rng=rng)
    q, n, _, _ = nearest_rounded(x, s.points, ROUNDED)   # the cylinder samples pushed onto the rounded surface
    d0 = distance_term(x, q, n, body=ROUNDED)
    for dof in (0, 6, 20):
        y = x.copy()
        y[dof] += 30.0 if dof == 0 else 0.25
        assert distance_term(y, q, n, body=ROUNDED) > d0 + 0.01
    assert d0 < 1e-6


def test_tracker_config_selects_the_model():
    from hybridtrack.api import make_tracker
    from hybridtrack.tracker import TrackerConfig

    t = make_tracker(None, method="icp", body_model="rounded")
    assert t.body.model == "rounded" and t.config.body_model == "rounded"
    assert make_tracker(None, method="icp").body.model == "cylinders"
    assert TrackerConfig.from_dict(t.config.to_dict()).body_model == "rounded"
