"""Acclaim ASF/AMC reading on the real CMU and HDM05 files, and its errors."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from hybridtrack.body import JOINT_INDEX
from hybridtrack.errors import MocapFormatError
from hybridtrack.mocap import find_skeleton, load_motion, read_amc, read_asf
from hybridtrack.mocap.asf_amc import amc_joints_world

AMC_FILES = {
    "walking/07_05.amc": 517, "walking/35_01.amc": 358, "jogging/09_06.amc": 141,
    "jogging/HDM_bd_jogLeftCircle4StepsRstart_001_120.amc": 244,
    "jogging/HDM_bd_jogLeftCircle4StepsRstart_002_120.amc": 247,
    "jogging/HDM_dg_jogLeftCircle4StepsRstart_008_120.amc": 203,
    "jogging/HDM_dg_jogLeftCircle4StepsRstart_009_120.amc": 200,
    "jogging/HDM_dg_jogLeftCircle4StepsRstart_010_120.amc": 233,
    "jogging/HDM_tr_jogLeftCircle4StepsRstart_014_120.amc": 250,
    "jogging/HDM_tr_jogLeftCircle4StepsRstart_015_120.amc": 262,
    "jogging/HDM_tr_jogLeftCircle4StepsRstart_016_120.amc": 245,
    "jogging/HDM_tr_jogLeftCircle4StepsRstart_017_120.amc": 253,
    "boxing/135_06.amc": 3261,
}
J = JOINT_INDEX


@pytest.mark.parametrize("name", sorted(AMC_FILES))
def test_reads_every_real_amc_with_its_asf(mocap_dir, name):
    amc = mocap_dir / name
    asf = find_skeleton(amc)
    expected_asf = name.split("/")[1].split("_")[0] if not name.split("/")[1].startswith("HDM") else "_".join(name.split("/")[1].split("_")[:2])
    assert asf.stem == expected_asf
    skeleton = read_asf(asf)
    assert len(skeleton.bones) == 30 and skeleton.length_scale == 0.45
    assert skeleton.mm_per_unit == pytest.approx(56.444, abs=1e-3)
    motion = read_amc(amc, skeleton)
    assert motion.n_frames == AMC_FILES[name]
    joints, extras = amc_joints_world(motion)
    assert joints.shape == (AMC_FILES[name], 15, 3)
    assert set(extras) == {"r_hand", "l_hand", "r_toe", "l_toe"}
    # Bones are rigid; the femur is 35-50 cm: the unit conversion is right.
    femur = np.linalg.norm(joints[:, J["r_hip"]] - joints[:, J["r_knee"]], axis=-1)
    assert np.ptp(femur) < 1e-6 and 350 < femur[0] < 500
    # Upright, z up, head top 1.4-2.0 m above the lower ankle.
    assert np.all(joints[:, J["head"], 2] > joints[:, J["pelvis"], 2] + 300)
    height = np.median(joints[:, J["head"], 2] - np.minimum(joints[:, J["r_ankle"], 2], joints[:, J["l_ankle"], 2]))
    assert 1400 < height < 2000


def test_walks_go_forward_and_right_is_right(mocap_dir):
    for name in ("walking/07_05.amc", "walking/35_01.amc"):
        joints, _ = amc_joints_world(read_amc(mocap_dir / name, find_skeleton(mocap_dir / name)))
        facing = np.cross([0.0, 0.0, 1.0], joints[:, J["r_hip"]] - joints[:, J["l_hip"]]).mean(axis=0)
        travel = joints[-1, J["pelvis"]] - joints[0, J["pelvis"]]
        assert np.dot(facing, travel) > 0.9 * np.linalg.norm(facing) * np.linalg.norm(travel), name


def test_load_motion_fps(mocap_dir):
    clip = load_motion(mocap_dir / "jogging/09_06.amc")
    assert clip.fps == 120.0 and clip.poses.shape == (141, 25)
    assert load_motion(mocap_dir / "jogging/09_06.amc", skeleton=mocap_dir / "jogging/09.asf", fps=60).fps == 60.0
    with pytest.raises(MocapFormatError, match="unknown motion format"):
        load_motion(mocap_dir / "jogging/09.asf")


def test_skeleton_lookup_errors(tmp_path, mocap_dir):
    amc = tmp_path / "77_01.amc"
    shutil.copy(mocap_dir / "jogging/09_06.amc", amc)
    with pytest.raises(MocapFormatError, match="no ASF skeleton found"):
        load_motion(amc)
    shutil.copy(mocap_dir / "jogging/09.asf", tmp_path / "09.asf")
    assert find_skeleton(amc).name == "09.asf"  # the only one in the folder
    shutil.copy(mocap_dir / "jogging/HDM_bd.asf", tmp_path / "HDM_bd.asf")
    with pytest.raises(MocapFormatError, match="pass skeleton=PATH.asf"):
        find_skeleton(amc)


@pytest.fixture
def asf_text(mocap_dir):
    return (mocap_dir / "jogging/HDM_bd.asf").read_bytes().decode("latin-1")


@pytest.fixture
def amc_lines(mocap_dir):
    return (mocap_dir / "jogging/09_06.amc").read_text().splitlines()[:200]


def _write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text, encoding="latin-1")
    return p


def test_truncated_asf_is_rejected(tmp_path, asf_text):
    cut = asf_text[: asf_text.index("name rhumerus") + 20]
    with pytest.raises(MocapFormatError, match=r"s\.asf, line \d+: file ends inside the bone block begun at line \d+ \(truncated\)"):
        read_asf(_write(tmp_path, "s.asf", cut))
    cut = asf_text[: asf_text.index(":hierarchy")]
    with pytest.raises(MocapFormatError, match="no :hierarchy"):
        read_asf(_write(tmp_path, "s.asf", cut))


def test_malformed_asf_is_rejected(tmp_path, asf_text):
    with pytest.raises(MocapFormatError, match=r"line \d+: length: expected numbers, found 'x7.34031'"):
        read_asf(_write(tmp_path, "s.asf", asf_text.replace("length 7.34031", "length x7.34031")))
    with pytest.raises(MocapFormatError, match="hierarchy names bone 'ltibiaa'"):
        read_asf(_write(tmp_path, "s.asf", asf_text.replace("lfemur ltibia", "lfemur ltibiaa")))
    with pytest.raises(MocapFormatError, match="dof 'tx' is not supported"):
        read_asf(_write(tmp_path, "s.asf", asf_text.replace("dof rx ry rz", "dof tx ry rz", 1)))
    with pytest.raises(MocapFormatError, match="file not found"):
        read_asf(tmp_path / "none.asf")


def test_truncated_amc_is_rejected_with_line(tmp_path, mocap_dir, amc_lines):
    skel = read_asf(mocap_dir / "jogging/09.asf")
    # Frame 1 starts at line 4; each frame is 30 lines; cut inside frame 6.
    cut = amc_lines[: 3 + 5 * 30 + 10]
    with pytest.raises(MocapFormatError, match=r"a\.amc, line %d: frame 6 \(from line %d\) lacks bones .*truncated" % (len(cut), 3 + 5 * 30 + 1)):
        read_amc(_write(tmp_path, "a.amc", "\n".join(cut)), skel)
    half = amc_lines[: 3 + 30 + 5] + [amc_lines[3 + 30 + 5].rsplit(" ", 1)[0]] + amc_lines[3 + 30 + 6: 3 + 60]
    with pytest.raises(MocapFormatError, match=r"line %d: bone '\w+' needs \d values, found \d" % (3 + 30 + 6)):
        read_amc(_write(tmp_path, "a.amc", "\n".join(half)), skel)


def test_malformed_amc_is_rejected(tmp_path, mocap_dir, amc_lines):
    skel = read_asf(mocap_dir / "jogging/09.asf")
    lines = list(amc_lines[:93])
    lines[5] = lines[5].split()[0] + " 1.0 nan? 2.0"
    with pytest.raises(MocapFormatError, match=r"line 6: bone \w+: expected numbers"):
        read_amc(_write(tmp_path, "a.amc", "\n".join(lines)), skel)
    lines = list(amc_lines[:93])
    lines[3 + 30] = "5"
    with pytest.raises(MocapFormatError, match="line 34: frame 5 follows frame 1"):
        read_amc(_write(tmp_path, "a.amc", "\n".join(lines)), skel)
    lines = list(amc_lines[:93])
    lines[6] = "tail 1 2 3"
    with pytest.raises(MocapFormatError, match="line 7: bone 'tail' is not in the skeleton"):
        read_amc(_write(tmp_path, "a.amc", "\n".join(lines)), skel)
    with pytest.raises(MocapFormatError, match="no frames"):
        read_amc(_write(tmp_path, "a.amc", "\n".join(amc_lines[:3])), skel)


def test_crlf_and_latin1_are_read(mocap_dir):
    raw = (mocap_dir / "jogging/HDM_bd.asf").read_bytes()
    assert b"\r\n" in raw
    amc_raw = (mocap_dir / "jogging/HDM_bd_jogLeftCircle4StepsRstart_001_120.amc").read_bytes()
    assert any(b > 127 for b in amc_raw[:300])
    motion = read_amc(mocap_dir / "jogging/HDM_bd_jogLeftCircle4StepsRstart_001_120.amc", mocap_dir / "jogging/HDM_bd.asf")
    assert motion.n_frames == 244


def test_skeleton_without_the_needed_bones_is_a_clear_error(tmp_path, asf_text, mocap_dir):
    # Rename lowerneck (the thorax joint's bone) everywhere: the file is valid but not usable.
    text = asf_text.replace("lowerneck", "neckbase")
    asf = _write(tmp_path, "odd.asf", text)
    amc_text = (mocap_dir / "jogging/HDM_bd_jogLeftCircle4StepsRstart_001_120.amc").read_bytes().decode("latin-1")
    amc = _write(tmp_path, "odd_01.amc", amc_text.replace("lowerneck", "neckbase"))
    motion = read_amc(amc, asf)
    with pytest.raises(MocapFormatError, match=r"lacks bones \['lowerneck'\]"):
        amc_joints_world(motion)
