"""Body model: names, dimensions, limits and forward kinematics (in Rust)."""

import json

import numpy as np
import pytest
from hypothesis import given, strategies as st

import hybridtrack as ht
from hybridtrack.body import (
    JOINT_INDEX, N_DOF, PART_DOF_SLICE, PART_PARENT, BodyDimensions, JointLimits, forward_kinematics,
)
from hybridtrack.errors import InputDataError, ModelFileError

from strategies import poses

# The order the foundation issue fixes for every later issue and output.
ISSUE_JOINTS = ["pelvis", "thorax", "head", "r_shoulder", "r_elbow", "r_wrist", "l_shoulder", "l_elbow",
                "l_wrist", "r_hip", "r_knee", "r_ankle", "l_hip", "l_knee", "l_ankle"]
ISSUE_PARTS = ["torso", "r_upper_arm", "r_lower_arm", "l_upper_arm", "l_lower_arm", "r_upper_leg",
               "r_lower_leg", "l_upper_leg", "l_lower_leg", "head"]


def test_names_and_layout_follow_the_issue():
    assert list(ht.JOINT_NAMES) == ISSUE_JOINTS
    assert list(ht.PART_NAMES) == ISSUE_PARTS
    assert len(ht.DOF_NAMES) == 25 and ht.DOF_NAMES[:6] == ("torso_tx", "torso_ty", "torso_tz", "torso_rx", "torso_ry", "torso_rz")
    # Every rotation entry belongs to exactly one part, 3 + 3*5 + 1*4 = 22 of them after the translation.
    covered = sorted(i for start, count in PART_DOF_SLICE for i in range(start, start + count))
    assert covered == list(range(3, 25))
    assert [PART_DOF_SLICE[k][1] for k in (2, 4, 6, 8)] == [1, 1, 1, 1]


def test_rest_pose_stands_upright_facing_plus_y():
    j = forward_kinematics(np.zeros(N_DOF)).joints
    J = JOINT_INDEX
    assert j[J["head"], 2] > j[J["thorax"], 2] > j[J["pelvis"], 2]
    assert j[J["r_shoulder"], 0] > 0 > j[J["l_shoulder"], 0]
    assert j[J["r_ankle"], 2] < j[J["r_knee"], 2] < j[J["r_hip"], 2]
    # Bending the right elbow brings the wrist forward (+y); bending the knee brings the ankle back.
    x = np.zeros(N_DOF)
    x[ht.DOF_NAMES.index("r_elbow_rx")] = np.pi / 2
    x[ht.DOF_NAMES.index("r_knee_rx")] = -np.pi / 2
    j2 = forward_kinematics(x).joints
    assert j2[J["r_wrist"], 1] > 200 and j2[J["r_ankle"], 1] < -200


@given(poses())
def test_fk_keeps_lengths_and_joins_children_to_parents(x):
    body = BodyDimensions()
    tf, j = forward_kinematics(x, body)
    for part, parent in enumerate(PART_PARENT):
        R = tf[part, :3, :3]
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0)
        if parent < 0:
            continue
        # The child's base is the attachment point expressed through the parent's transform.
        attach = {1: body.r_shoulder, 3: body.l_shoulder, 5: body.r_hip, 7: body.l_hip, 9: body.neck}
        offset = np.asarray(attach.get(part, (0.0, 0.0, -body.lengths[parent])))
        np.testing.assert_allclose(tf[part, :3, 3], tf[parent, :3, :3] @ offset + tf[parent, :3, 3], atol=1e-9)
    J = JOINT_INDEX
    for a, b, part in [("r_shoulder", "r_elbow", 1), ("r_elbow", "r_wrist", 2), ("l_hip", "l_knee", 7),
                       ("l_knee", "l_ankle", 8), ("pelvis", "thorax", 0), ("r_hip", "r_knee", 5)]:
        assert np.linalg.norm(j[J[a]] - j[J[b]]) == pytest.approx(body.lengths[part], abs=1e-9)


def test_fk_batch_matches_single_and_accepts_strided_input():
    rng = np.random.default_rng(3)
    X = rng.uniform(-1, 1, (7, N_DOF))
    X[:, :3] *= 500.0
    batch = forward_kinematics(X).joints
    for i in range(7):
        np.testing.assert_array_equal(batch[i], forward_kinematics(X[i]).joints)
    wide = np.zeros((7, 2 * N_DOF))
    wide[:, ::2] = X
    np.testing.assert_array_equal(forward_kinematics(wide[:, ::2]).joints, batch)
    np.testing.assert_array_equal(forward_kinematics(np.asfortranarray(X)).joints, batch)


@pytest.mark.parametrize("bad, message", [
    (np.zeros(24), "shape"),
    (np.zeros(25, np.float32), "float64"),
    (np.full(25, np.nan), "finite"),
    (np.array([np.inf] + [0.0] * 24), "finite"),
    (np.zeros((2, 3, 25)), "shape"),
])
def test_fk_rejects_bad_poses(bad, message):
    with pytest.raises(InputDataError, match=message):
        forward_kinematics(bad)


def test_dimensions_round_trip_and_validation(tmp_path):
    body = BodyDimensions().scaled(1.07)
    assert BodyDimensions.from_array(body.to_array()) == body
    assert BodyDimensions.from_dict(json.loads(json.dumps(body.to_dict()))) == body
    body.save(tmp_path / "body.json")
    assert BodyDimensions.load(tmp_path / "body.json") == body
    with pytest.raises(ModelFileError, match="lengths"):
        BodyDimensions(lengths=(1.0,) * 9)
    with pytest.raises(ModelFileError, match="lengths"):
        BodyDimensions(lengths=(100.0,) * 9 + (-1.0,))
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(ModelFileError, match="bad.json"):
        BodyDimensions.load(tmp_path / "bad.json")
    with pytest.raises(ModelFileError, match="not found"):
        BodyDimensions.load(tmp_path / "missing.json")
    # The Rust core refuses a non-positive size that bypassed the dataclass.
    raw = BodyDimensions().to_array()
    raw[3] = 0.0
    with pytest.raises(InputDataError, match="positive"):
        ht._core.forward_kinematics_batch(np.zeros((1, 25)), raw)


@given(st.lists(st.floats(-10, 10, allow_nan=False), min_size=25, max_size=25))
def test_clamp_lands_inside_the_limits_and_is_idempotent(values):
    limits = JointLimits()
    x = np.array(values)
    x[:3] *= 1000
    c = limits.clamp(x)
    assert limits.contains(c).all()
    np.testing.assert_array_equal(limits.clamp(c), c)
    inside = limits.contains(x)[0]
    if inside:
        np.testing.assert_array_equal(c, x)
    # Entries already within their bounds are untouched.
    ok = (x >= limits.lower_array) & (x <= limits.upper_array)
    np.testing.assert_array_equal(c[ok], x[ok])


def test_limits_follow_biomechanics_and_reject_bad_tables():
    limits = JointLimits()
    i = ht.DOF_NAMES.index
    assert limits.lower[i("r_elbow_rx")] == 0.0 and np.degrees(limits.upper[i("r_elbow_rx")]) >= 135
    assert limits.upper[i("l_knee_rx")] == 0.0 and limits.lower[i("l_knee_rx")] < 0
    assert limits.contains(np.zeros(25)).all()
    assert np.isinf(limits.upper[i("torso_rz")])
    with pytest.raises(ModelFileError, match="r_shoulder_rx"):
        JointLimits(lower=(0.0,) * 6 + (2.0,) + (0.0,) * 18, upper=(1.0,) * 25)
    assert JointLimits.from_dict(limits.to_dict()) == limits


def test_the_constants_are_the_cores():
    """The parent table, the DoF layout, the body array's layout and the default body are
    defined once, in Rust, and read from it."""
    from hybridtrack import _core
    from hybridtrack.body import PART_DOF_SLICE, PART_PARENT

    assert list(PART_PARENT) == list(_core.PART_PARENT) and PART_PARENT[0] == -1
    assert [tuple(s) for s in _core.PART_DOF_SLICE] == list(PART_DOF_SLICE)
    np.testing.assert_array_equal(BodyDimensions().to_array(), _core.default_body())
    layout = {name: (start, count) for name, start, count in _core.BODY_LAYOUT}
    assert sum(c for _, c in layout.values()) == _core.N_BODY_PARAMS
    b = BodyDimensions().scaled(1.1)
    a = b.to_array()
    assert tuple(a[slice(layout["radii"][0], sum(layout["radii"]))]) == b.radii
    assert a[layout["foot_height"][0]] == b.foot_height
    assert BodyDimensions.from_array(a) == b
