"""BVH reading and writing, on the real Bandai Namco files and on the model's own motion."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hybridtrack.body import JOINT_INDEX, forward_kinematics
from hybridtrack.errors import MocapFormatError
from hybridtrack.mocap import load_motion, read_bvh, write_bvh
from hybridtrack.mocap.bvh import bvh_joints_world
from hybridtrack.mocap.procedural import generate

BVH_FILES = {
    "walking/dataset-1_walk_normal_001.bvh": 195,
    "walking/dataset-2_walk_normal_001.bvh": 273,
    "walking/dataset-2_walk_normal_002.bvh": 265,
    "boxing/dataset-1_punch_normal_001.bvh": 224,
}
J = JOINT_INDEX


@pytest.mark.parametrize("name", sorted(BVH_FILES))
def test_reads_every_real_bvh(mocap_dir, name):
    motion = read_bvh(mocap_dir / name)
    assert motion.n_frames == BVH_FILES[name]
    assert motion.fps == pytest.approx(30.0, rel=1e-4)
    assert len(motion.joints) == 22
    assert all(len(j.channels) == 6 for j in motion.joints)  # the Bandai Namco quirk
    joints, extras, scale = bvh_joints_world(motion)
    assert scale == 10.0  # centimetres
    assert joints.shape == (BVH_FILES[name], 15, 3)
    # Rigid bones keep their lengths in every frame.
    for a, b in (("r_shoulder", "r_elbow"), ("l_knee", "l_ankle"), ("r_hip", "r_knee")):
        d = np.linalg.norm(joints[:, J[a]] - joints[:, J[b]], axis=-1)
        assert np.ptp(d) < 0.5, (a, b)
    # Upright in z-up millimetres, of adult height.
    assert np.all(joints[:, J["head"], 2] > joints[:, J["thorax"], 2])
    assert np.all(joints[:, J["thorax"], 2] > joints[:, J["pelvis"], 2])
    height = np.median(joints[:, J["head"], 2] - np.minimum(joints[:, J["r_ankle"], 2], joints[:, J["l_ankle"], 2]))
    assert 1300 < height < 1950
    assert set(extras) == {"r_toe", "l_toe"}  # the hand End Sites have zero length


@pytest.mark.parametrize("name", [n for n in sorted(BVH_FILES) if n.startswith("walking")])
def test_axes_keep_handedness_and_walks_go_forward(mocap_dir, name):
    joints, extras, _ = bvh_joints_world(read_bvh(mocap_dir / name))
    right = joints[:, J["r_hip"]] - joints[:, J["l_hip"]]
    up = np.array([0.0, 0.0, 1.0])
    facing = np.cross(up, right)  # facing = up x right when right = facing x up
    travel = joints[-1, J["pelvis"]] - joints[0, J["pelvis"]]
    assert np.dot(facing.mean(axis=0), travel) > 0.9 * np.linalg.norm(facing.mean(axis=0)) * np.linalg.norm(travel)
    # The toes are in front of the ankles (most of the time: not when the foot swings).
    toe = extras["r_toe"] - joints[:, J["r_ankle"]]
    fwd = facing / np.linalg.norm(facing, axis=1, keepdims=True)
    assert np.median(np.sum(toe * fwd, axis=1)) > 50.0


def test_round_trip_write_read_same_joints(tmp_path):
    clip = generate("box", 90, fps=60.0, seed=3)
    path = tmp_path / "box.bvh"
    write_bvh(path, clip.poses, clip.body, fps=60.0)
    motion = read_bvh(path)
    assert motion.n_frames == 90 and motion.fps == pytest.approx(60.0)
    joints, extras, scale = bvh_joints_world(motion)
    assert scale == 1000.0  # written in metres
    np.testing.assert_allclose(joints, forward_kinematics(clip.poses, clip.body).joints, atol=0.01)
    # Also through load_motion: the retargeted poses reproduce the joints.
    loaded = load_motion(path)
    assert loaded.retarget_error.mean_mm < 0.5
    for k, v in loaded.body.to_dict()["lengths"].items():
        assert v == pytest.approx(clip.body.to_dict()["lengths"][k], abs=0.01)


def test_written_bvh_is_y_up_metres_as_blender_expects(tmp_path):
    clip = generate("walk", 10, seed=0)
    path = tmp_path / "walk.bvh"
    write_bvh(path, clip.poses, clip.body, fps=60.0)
    motion = read_bvh(path)
    G = motion.global_transforms()
    pos = G[:, :, :3, 3]
    neck = motion.index("neck")
    ankle = motion.index("r_ankle")
    # Y is up, and the person is about 1.7 m tall in metres.
    height = pos[0, neck, 1] - pos[0, ankle, 1]
    assert 1.2 < height < 1.8
    assert abs(pos[0, neck, 0] - pos[0, ankle, 0]) < 0.3


def test_write_bvh_other_units(tmp_path):
    clip = generate("walk", 5, seed=0)
    write_bvh(tmp_path / "a.bvh", clip.poses, clip.body, units="cm")
    joints, _, scale = bvh_joints_world(read_bvh(tmp_path / "a.bvh"))
    assert scale == 10.0
    np.testing.assert_allclose(joints, clip.joints, atol=0.01)
    with pytest.raises(MocapFormatError, match="units"):
        write_bvh(tmp_path / "b.bvh", clip.poses, clip.body, units="inch")
    with pytest.raises(MocapFormatError, match="poses"):
        write_bvh(tmp_path / "b.bvh", clip.poses[:, :20], clip.body)


def _write(tmp_path, text, name="bad.bvh"):
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.fixture
def small_bvh(tmp_path):
    clip = generate("walk", 4, seed=0)
    p = tmp_path / "ok.bvh"
    write_bvh(p, clip.poses, clip.body)
    return p.read_text()


def test_truncated_motion_is_rejected_with_file_and_line(tmp_path, small_bvh):
    lines = small_bvh.splitlines()
    p = _write(tmp_path, "\n".join(lines[:-1]) + "\n")
    with pytest.raises(MocapFormatError, match=r"bad\.bvh, line \d+: file ends after 3 of 4 frames"):
        read_bvh(p)
    # Cut in the middle of the last line.
    p = _write(tmp_path, "\n".join(lines[:-1] + [lines[-1][: len(lines[-1]) // 2]]))
    with pytest.raises(MocapFormatError, match=r"line %d: frame 4 has \d+ values.*truncated" % len(lines)):
        read_bvh(p)


def test_truncated_hierarchy_is_rejected(tmp_path, small_bvh):
    head = small_bvh[: small_bvh.index("JOINT r_elbow")]
    with pytest.raises(MocapFormatError, match=r"bad\.bvh, line \d+: no MOTION section"):
        read_bvh(_write(tmp_path, head))
    broken = small_bvh.replace("JOINT r_knee", "JIONT r_knee")
    with pytest.raises(MocapFormatError, match=r"line \d+: unexpected 'JIONT' in joint r_hip"):
        read_bvh(_write(tmp_path, broken))


def test_malformed_values_are_rejected(tmp_path, small_bvh):
    lines = small_bvh.splitlines()
    bad = lines[:-2] + [lines[-2].replace(lines[-2].split()[3], "abc", 1), lines[-1]]
    with pytest.raises(MocapFormatError, match=r"line %d: frame 3: 'abc' is not a number" % (len(lines) - 1)):
        read_bvh(_write(tmp_path, "\n".join(bad)))
    with pytest.raises(MocapFormatError, match="unknown channel 'Wrotation'"):
        read_bvh(_write(tmp_path, small_bvh.replace("Zrotation", "Wrotation", 1)))
    with pytest.raises(MocapFormatError, match="expected a number for the OFFSET"):
        read_bvh(_write(tmp_path, small_bvh.replace("OFFSET 0.000000", "OFFSET x", 1)))
    with pytest.raises(MocapFormatError, match="Frame Time"):
        read_bvh(_write(tmp_path, small_bvh.replace("Frame Time: ", "Frame Time: -")))
    with pytest.raises(MocapFormatError, match="more frame lines"):
        read_bvh(_write(tmp_path, small_bvh + lines[-1] + "\n"))
    with pytest.raises(MocapFormatError, match="file not found"):
        read_bvh(tmp_path / "missing.bvh")


def test_unknown_skeleton_naming_is_a_clear_error(tmp_path, small_bvh):
    p = _write(tmp_path, small_bvh.replace("r_shoulder", "right_arm"))
    with pytest.raises(MocapFormatError, match="unknown BVH skeleton"):
        load_motion(p)


@given(seed=st.integers(0, 2**32 - 1))
def test_round_trip_of_random_poses_in_limits(tmp_path_factory, seed):
    from hybridtrack.body import JointLimits

    rng = np.random.default_rng(seed)
    lim = JointLimits()
    lo = np.where(np.isfinite(lim.lower_array), lim.lower_array, -np.pi)
    hi = np.where(np.isfinite(lim.upper_array), lim.upper_array, np.pi)
    poses = rng.uniform(lo, hi, (3, 25))
    poses[:, 0:3] = rng.uniform(-3000, 3000, (3, 3))
    path = tmp_path_factory.mktemp("rt") / "r.bvh"
    write_bvh(path, poses, fps=30.0)
    joints, _, _ = bvh_joints_world(read_bvh(path))
    np.testing.assert_allclose(joints, forward_kinematics(poses).joints, atol=0.01)
