"""Procedural motion: plausible, seeded, inside the joint limits, feet on the floor."""

from __future__ import annotations

import numpy as np
import pytest

from hybridtrack.body import DOF_INDEX, JOINT_INDEX, BodyDimensions, JointLimits, forward_kinematics
from hybridtrack.errors import InputDataError
from hybridtrack.mocap.procedural import KINDS, generate

J, D = JOINT_INDEX, DOF_INDEX


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("seed", [0, 7])
def test_clip_is_in_limits_on_the_floor_and_smooth(kind, seed):
    clip = generate(kind, 480, fps=60.0, seed=seed)
    assert clip.poses.shape == (480, 25) and clip.fps == 60.0
    assert JointLimits().contains(clip.poses).all()
    np.testing.assert_allclose(clip.joints, forward_kinematics(clip.poses, clip.body).joints)
    ankles_z = clip.joints[:, [J["r_ankle"], J["l_ankle"]], 2]
    np.testing.assert_allclose(ankles_z.min(axis=1), 0.0, atol=1e-6)  # one foot on the floor, none below
    # Smooth: joint angles change by at most 8 (walk), 16 (jog: the knee swings at ~900 deg/s)
    # or 35 (box: punches) deg per frame at 60 fps, and the pelvis moves less than 80 mm per frame.
    limit = {"walk": 8.0, "jog": 16.0, "box": 35.0}[kind]
    assert np.degrees(np.abs(np.diff(clip.poses[:, 3:], axis=0))).max() < limit
    assert np.linalg.norm(np.diff(clip.joints[:, J["pelvis"]], axis=0), axis=1).max() < 80.0


@pytest.mark.parametrize("kind,speed", [("walk", (0.8, 1.7)), ("jog", (1.8, 3.8))])
def test_gaits_travel_forward(kind, speed):
    clip = generate(kind, 600, fps=60.0, seed=1)
    p = clip.joints[:, J["pelvis"], :2]
    heading = clip.poses[1:, D["torso_rz"]]
    fwd = np.stack([-np.sin(heading), np.cos(heading)], axis=1)
    v = np.sum(np.diff(p, axis=0) * fwd, axis=1) * clip.fps
    assert np.all(v > 0), "never moves backwards"
    assert speed[0] * 1000 < v.mean() < speed[1] * 1000
    first_second = p[60] - p[0]
    assert first_second[1] > 0.9 * np.linalg.norm(first_second)  # starts along +y
    # The legs alternate: each hip's flexion has the gait's period, half a cycle apart.
    r, l = clip.poses[:, D["r_hip_rx"]], clip.poses[:, D["l_hip_rx"]]
    assert np.corrcoef(r, l)[0, 1] < -0.8
    # Arms swing against the legs on the same side.
    assert np.corrcoef(r, clip.poses[:, D["r_shoulder_rx"]])[0, 1] < -0.8


def test_cycles_vary_but_are_reproducible():
    a = generate("walk", 600, seed=3)
    b = generate("walk", 600, seed=3)
    c = generate("walk", 600, seed=4)
    np.testing.assert_array_equal(a.poses, b.poses)
    assert np.abs(a.poses - c.poses).max() > 0.01
    # Per-cycle variation: the peaks of hip flexion differ from cycle to cycle.
    hip = a.poses[:, D["r_hip_rx"]]
    peaks = [hip[i] for i in range(1, len(hip) - 1) if hip[i] >= hip[i - 1] and hip[i] > hip[i + 1]]
    assert len(peaks) >= 7 and np.ptp(peaks) > np.radians(1.0)


def test_boxing_punches_from_a_guard():
    clip = generate("box", 600, fps=60.0, seed=2)
    x = clip.poses
    for side in ("r", "l"):
        elbow = x[:, D[f"{side}_elbow_rx"]]
        # Guard: elbows well bent most of the time; punches: near full extension, fast.
        assert np.median(elbow) > np.radians(100)
        assert elbow.min() < np.radians(25)
        assert np.degrees(-np.diff(elbow)).max() * clip.fps > 800  # deg/s of extension
        assert np.degrees(x[:, D[f"{side}_shoulder_rx"]]).max() > 75
    # Standing in place: the pelvis stays within a small area, the left foot forward.
    p = clip.joints[:, J["pelvis"]]
    assert np.ptp(p[:, 0]) < 1.0 and np.ptp(p[:, 1]) < 1.0
    assert np.mean(clip.joints[:, J["l_ankle"], 1] > clip.joints[:, J["r_ankle"], 1]) > 0.95


def test_other_body_sizes_stand_on_the_floor():
    body = BodyDimensions().scaled(0.8)
    clip = generate("walk", 60, body=body)
    assert clip.body is body
    np.testing.assert_allclose(clip.joints[:, [J["r_ankle"], J["l_ankle"]], 2].min(axis=1), 0.0, atol=1e-6)


def test_bad_arguments():
    with pytest.raises(InputDataError, match="kind"):
        generate("dance", 10)
    with pytest.raises(InputDataError, match="n_frames"):
        generate("walk", 0)
    with pytest.raises(InputDataError, match="fps"):
        generate("walk", 10, fps=-1.0)
