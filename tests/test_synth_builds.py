"""Body variety in the renderer (issue 11): builds change the skeleton and the surface."""

from __future__ import annotations

import json

import numpy as np
import pytest

import hybridtrack.mocap
from hybridtrack.body import JOINT_INDEX, JOINT_NAMES
from hybridtrack.cameras import Rig
from hybridtrack.cli import main
from hybridtrack.errors import InputDataError
from hybridtrack.synth import (
    BUILDS, Build, Ellipsoid, Renderer, RoundCone, SynthConfig, apply_build, body_primitives, body_scale,
    render_sequence, resolve_build, stature,
)

from test_synth import _round_cone_sdf, frame_extras, walk_clip

J = JOINT_INDEX


def seg(joints, a, b):
    return np.linalg.norm(joints[:, J[a]] - joints[:, J[b]], axis=-1)


def test_there_are_the_builds_the_issue_asks_for():
    wanted = {"slim", "heavy", "tall", "short", "child", "broad_shoulders", "long_torso", "large_shoes"}
    assert wanted <= set(BUILDS) and ({"loose_trousers", "skirt"} & set(BUILDS))
    assert len(BUILDS) - 1 >= 8


@pytest.mark.parametrize("name, height", [("tall", 1950.0), ("short", 1500.0), ("child", 1300.0)])
def test_stature_builds_reach_their_height(name, height):
    clip = walk_clip(4)
    joints, extras, scale = apply_build(clip.joints, clip.extras, BUILDS[name])
    assert stature(joints) == pytest.approx(height, rel=1e-9)
    assert (scale > 1.0) == (height > stature(clip.joints))
    # Uniform scale about the floor: the lowest foot point stays at the floor's side of zero.
    lowest = min(extras["r_toe"][:, 2].min(), joints[:, J["r_ankle"], 2].min())
    before = min(clip.extras["r_toe"][:, 2].min(), clip.joints[:, J["r_ankle"], 2].min())
    assert lowest == pytest.approx(before * scale, abs=1e-6)


def test_length_factors_change_their_segments_only():
    clip = walk_clip(3)
    b = Build("t", arms=1.2, shoulders=1.3, legs=0.9, feet=1.25)
    joints, extras, scale = apply_build(clip.joints, clip.extras, b)
    assert scale == 1.0
    np.testing.assert_allclose(seg(joints, "r_shoulder", "r_elbow"), 1.2 * seg(clip.joints, "r_shoulder", "r_elbow"))
    np.testing.assert_allclose(seg(joints, "l_elbow", "l_wrist"), 1.2 * seg(clip.joints, "l_elbow", "l_wrist"))
    np.testing.assert_allclose(seg(joints, "r_knee", "r_ankle"), 0.9 * seg(clip.joints, "r_knee", "r_ankle"))
    np.testing.assert_allclose(seg(joints, "pelvis", "thorax"), seg(clip.joints, "pelvis", "thorax"))
    np.testing.assert_allclose(seg(joints, "thorax", "head"), seg(clip.joints, "thorax", "head"))
    np.testing.assert_allclose(seg(joints, "r_shoulder", "l_shoulder"), 1.3 * seg(clip.joints, "r_shoulder", "l_shoulder"))
    np.testing.assert_allclose(np.linalg.norm(extras["r_toe"] - joints[:, J["r_ankle"]], axis=-1),
                               1.25 * np.linalg.norm(clip.extras["r_toe"] - clip.joints[:, J["r_ankle"]], axis=-1))
    # Shorter legs lift nothing off the floor: the feet's lowest point over the clip is kept.
    low = lambda j, e: min(j[:, J["r_ankle"], 2].min(), j[:, J["l_ankle"], 2].min(), e["r_toe"][:, 2].min(), e["l_toe"][:, 2].min())  # noqa: E731
    assert low(joints, extras) == pytest.approx(low(clip.joints, clip.extras), abs=1e-9)


def test_the_default_build_changes_nothing():
    clip = walk_clip(2)
    joints, extras, scale = apply_build(clip.joints, clip.extras, BUILDS["default"])
    assert joints is clip.joints or np.array_equal(joints, clip.joints)
    assert scale == 1.0
    a = body_primitives(clip.joints[0], frame_extras(clip, 0))
    b = body_primitives(clip.joints[0], frame_extras(clip, 0), build=BUILDS["default"])
    assert [p.name for p in a] == [p.name for p in b]
    for p, q in zip(a, b):
        for x, y in zip(p[1:], q[1:]):
            np.testing.assert_array_equal(x, y)


@pytest.mark.parametrize("name", sorted(BUILDS))
def test_every_joint_is_inside_every_build(name):
    clip = walk_clip(2)
    joints, extras, _ = apply_build(clip.joints, clip.extras, BUILDS[name])
    s = body_scale(joints)
    for t in range(2):
        prims = body_primitives(joints[t], {k: v[t] for k, v in extras.items()}, s, BUILDS[name])
        inside = np.zeros(len(JOINT_NAMES), dtype=bool)
        for p in prims:
            if isinstance(p, RoundCone):
                inside |= _round_cone_sdf(joints[t], p, 401) < -5.0
            else:
                q = (joints[t] - p.centre) @ p.axes / p.radii
                inside |= np.linalg.norm(q, axis=1) < 0.97
        assert inside.all(), np.array(JOINT_NAMES)[~inside]


def test_builds_change_the_silhouette_as_they_should():
    clip = walk_clip(1)
    rig = Rig.default(3, (160, 120))
    area = {}
    for name in ("slim", "default", "heavy", "loose_trousers", "skirt"):
        b = BUILDS[name]
        r = Renderer(rig, SynthConfig(noise="none"), scale=body_scale(clip.joints), build=b)
        f = r.render_frame(clip.joints[0], frame_extras(clip, 0))
        area[name] = sum(int(m.sum()) for m in f.masks.values())
    print(area)
    assert area["slim"] < area["default"] < area["heavy"]
    assert area["loose_trousers"] > area["default"] and area["skirt"] > area["default"]


def test_bulging_limbs_are_two_cones_through_a_thicker_middle():
    clip = walk_clip(1)
    prims = {p.name: p for p in body_primitives(clip.joints[0], frame_extras(clip, 0), build=Build("b", bulge=0.2))}
    a, b = prims["r_upper_leg"], prims["r_upper_leg_2"]
    np.testing.assert_allclose(a.b, b.a)
    # The middle is thicker than the straight taper from the hip to the knee would be there.
    assert a.rb == b.ra > 0.6 * a.ra + 0.4 * b.rb


def test_build_files_round_trip_and_bad_ones_are_named(tmp_path):
    b = Build("mine", stature_mm=1820.0, shoulders=1.1, belly=20.0, skirt=True)
    path = tmp_path / "mine.json"
    b.save(path)
    assert resolve_build(str(path)) == b
    (tmp_path / "partial.json").write_text(json.dumps({"legs": 1.1}))
    assert resolve_build(str(tmp_path / "partial.json")) == Build("partial", legs=1.1)
    (tmp_path / "typo.json").write_text(json.dumps({"lgs": 1.1}))
    with pytest.raises(InputDataError, match=r"typo.json: unknown build field\(s\) lgs"):
        resolve_build(str(tmp_path / "typo.json"))
    (tmp_path / "bad.json").write_text(json.dumps({"stature_mm": 5000}))
    with pytest.raises(InputDataError, match="bad.json.*stature_mm"):
        resolve_build(str(tmp_path / "bad.json"))
    (tmp_path / "broken.json").write_text("{")
    with pytest.raises(InputDataError, match="broken.json: not a readable JSON"):
        resolve_build(str(tmp_path / "broken.json"))
    with pytest.raises(InputDataError, match="unknown build 'giant'"):
        resolve_build("giant")
    with pytest.raises(InputDataError, match="skirt"):
        Build("x", skirt="yes")


def test_render_sequence_writes_the_builds_skeleton_as_ground_truth(tmp_path):
    clip = walk_clip(2)
    out = render_sequence(clip, tmp_path / "S", rig=Rig.default(2, (64, 48)), config=SynthConfig(n_background=1),
                          build="tall")
    gt = np.load(out / "ground_truth.npz")
    assert stature(gt["joints"]) == pytest.approx(1950.0, rel=1e-6)
    meta = json.loads((out / "synth.json").read_text())
    assert meta["build"]["name"] == "tall" and meta["stature_mm"] == pytest.approx(1950.0, abs=0.1)
    # The poses were retargeted to the new skeleton: they describe its joints.
    from hybridtrack.mocap.retarget import estimate_body
    from hybridtrack.body import forward_kinematics

    err = np.linalg.norm(forward_kinematics(gt["poses"], estimate_body(gt["joints"])).joints - gt["joints"], axis=-1)
    assert err.mean() < 15.0


def test_cli_shape_option(tmp_path, monkeypatch, capsys):
    motion = tmp_path / "walk.bvh"
    motion.write_text("stand-in\n")
    monkeypatch.setattr(hybridtrack.mocap, "load_motion", lambda path, skeleton=None, fps=None: walk_clip(2),
                        raising=False)
    out = tmp_path / "SEQ"
    assert main(["synth", str(motion), "--out", str(out), "--cameras", "1", "--size", "32x24", "--shape", "child",
                 "--background-frames", "0"]) == 0
    assert "(child build)" in capsys.readouterr().out
    assert json.loads((out / "synth.json").read_text())["build"]["name"] == "child"
    assert stature(np.load(out / "ground_truth.npz")["joints"]) == pytest.approx(1300.0, rel=1e-6)
    rc = main(["synth", str(motion), "--out", str(tmp_path / "B"), "--shape", "giant", "--quiet"])
    assert rc == 2 and "unknown build 'giant'" in capsys.readouterr().err
