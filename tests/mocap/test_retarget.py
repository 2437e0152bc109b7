"""Retargeting mocap to the cylinder model: exact on the model's own motion, and within a stated
bound on every real dataset.

Stated bound (real data): for every take, the mean distance between the model's FK joints and
the mocap joints is at most 8 mm, the 95th percentile at most 25 mm, the maximum at most 150 mm.
The maximum is reached where the mocap leaves the default joint limits (CMU 07 hip extension to
-40 deg against the -30 deg limit); bench/bench_retarget.py prints the figures.
"""

from __future__ import annotations

import numpy as np
import pytest

from hybridtrack.body import BodyDimensions, JointLimits
from hybridtrack.mocap import MocapClip, estimate_body, load_motion, retarget
from hybridtrack.mocap.procedural import generate
from hybridtrack.mocap.retarget import joint_errors

ONE_PER_DATASET = [
    "walking/07_05.amc", "walking/35_01.amc", "jogging/09_06.amc",
    "jogging/HDM_bd_jogLeftCircle4StepsRstart_001_120.amc", "jogging/HDM_tr_jogLeftCircle4StepsRstart_017_120.amc",
    "boxing/135_06.amc", "walking/dataset-1_walk_normal_001.bvh", "walking/dataset-2_walk_normal_001.bvh",
    "boxing/dataset-1_punch_normal_001.bvh",
]


@pytest.mark.parametrize("name", ONE_PER_DATASET)
def test_retargeting_error_within_bound(mocap_dir, name):
    clip = load_motion(mocap_dir / name)
    err = joint_errors(clip.poses, clip.joints, clip.body)
    print(name, clip.retarget_error)
    assert err.mean() <= 8.0
    assert np.percentile(err, 95) <= 25.0
    assert err.max() <= 150.0
    assert clip.retarget_error.mean_mm == pytest.approx(err.mean())
    # Least squares improves on the closed form, and the poses respect the joint limits.
    assert clip.retarget_error.mean_mm < clip.retarget_error.analytic_mean_mm
    assert JointLimits().contains(clip.poses, tol=1e-9).all()
    assert clip.poses.shape == (clip.n_frames, 25) and np.all(np.isfinite(clip.poses))


@pytest.mark.parametrize("kind", ["walk", "jog", "box"])
def test_retargeting_the_models_own_motion_is_exact(kind):
    body = BodyDimensions().scaled(0.93)
    clip = generate(kind, 120, fps=60.0, seed=5, body=body)
    est = estimate_body(clip.joints)
    np.testing.assert_allclose(est.lengths, body.lengths, atol=1e-6)
    for name in ("r_shoulder", "l_shoulder", "r_hip", "l_hip"):
        np.testing.assert_allclose(getattr(est, name), getattr(body, name), atol=1e-6)
    poses, got_body, err = retarget(clip.joints, clip.extras, body=body)
    assert err.mean_mm < 0.5 and err.max_mm < 5.0
    assert got_body is body


def test_estimated_body_from_real_skeleton_is_plausible(mocap_dir):
    clip = load_motion(mocap_dir / "walking/35_01.amc")
    b = clip.body
    assert 250 < b.length("r_upper_arm") < 380 and 350 < b.length("r_upper_leg") < 520
    assert b.r_shoulder[0] > 100 and b.l_shoulder[0] < -100  # right is +x in the torso frame
    assert b.r_hip[2] < 0 and b.l_hip[2] < 0  # the hip joints sit below the pelvis (root)
    assert all(r > 0 for r in b.radii)


def test_bad_joints_are_rejected():
    from hybridtrack.errors import InputDataError

    with pytest.raises(InputDataError, match=r"\(T, 15, 3\)"):
        retarget(np.zeros((4, 14, 3)))
    bad = MocapClip.from_poses(np.zeros((2, 25))).joints.copy()
    bad[0, 0, 0] = np.nan
    with pytest.raises(InputDataError, match="non-finite"):
        retarget(bad)
