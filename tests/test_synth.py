"""The synthetic multi-view renderer and ``hybridtrack synth``."""

from __future__ import annotations

import json
from dataclasses import asdict

import cv2
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import hybridtrack.mocap
from hybridtrack.body import DOF_INDEX, JOINT_NAMES, N_DOF, BodyDimensions
from hybridtrack.cameras import Rig
from hybridtrack.cli import main
from hybridtrack.errors import InputDataError
from hybridtrack.geometry import nearest_points
from hybridtrack.mocap import MocapClip
from hybridtrack.synth import (
    Ellipsoid,
    Renderer,
    RoundCone,
    SynthConfig,
    body_primitives,
    body_scale,
    center_clip,
    intersect_ellipsoid,
    intersect_round_cone,
    render_sequence,
    resample_clip,
)


def walk_poses(n: int, fps: float = 60.0) -> np.ndarray:
    """A few frames of a simple walk: hips, knees, shoulders, elbows on a 1 Hz sine, the pelvis
    at ~950 mm moving along +y."""
    t = np.arange(n) / fps
    ph = 2 * np.pi * t + 0.4
    P = np.zeros((n, N_DOF))
    P[:, 1] = 1300.0 * t - 300.0
    P[:, 2] = 950.0 + 10.0 * np.cos(2 * ph)
    sw = np.sin(ph)
    P[:, DOF_INDEX["r_hip_rx"]] = 0.45 * sw
    P[:, DOF_INDEX["l_hip_rx"]] = -0.45 * sw
    P[:, DOF_INDEX["r_knee_rx"]] = -0.6 * np.maximum(0.0, -np.sin(ph + 0.6))
    P[:, DOF_INDEX["l_knee_rx"]] = -0.6 * np.maximum(0.0, np.sin(ph + 0.6))
    P[:, DOF_INDEX["r_shoulder_rx"]] = -0.35 * sw
    P[:, DOF_INDEX["l_shoulder_rx"]] = 0.35 * sw
    P[:, DOF_INDEX["r_shoulder_ry"]] = -0.12
    P[:, DOF_INDEX["l_shoulder_ry"]] = 0.12
    P[:, DOF_INDEX["r_elbow_rx"]] = 0.3 + 0.2 * np.maximum(0.0, -sw)
    P[:, DOF_INDEX["l_elbow_rx"]] = 0.3 + 0.2 * np.maximum(0.0, sw)
    return P


def walk_clip(n: int = 4, fps: float = 60.0) -> MocapClip:
    return MocapClip.from_poses(walk_poses(n, fps), BodyDimensions(), fps, name="test_walk")


def frame_extras(clip: MocapClip, t: int) -> dict:
    return {k: v[t] for k, v in clip.extras.items()}


@pytest.fixture(scope="module")
def sequence(tmp_path_factory):
    clip = walk_clip(4)
    rig = Rig.default(n_cameras=7, size=(160, 120))
    config = SynthConfig(noise="default", seed=3, n_background=3, write_masks=True)
    out = render_sequence(clip, tmp_path_factory.mktemp("synth") / "SEQ", rig=rig, config=config)
    return out, clip, rig, config


@pytest.fixture(scope="module")
def renderer_320():
    """A renderer at 320 x 240 (12 mm per pixel at the person), fine enough to test limbs."""
    clip = walk_clip(3)
    rig = Rig.default(n_cameras=7, size=(320, 240))
    return Renderer(rig, SynthConfig(noise="default", seed=1), scale=body_scale(clip.joints)), clip, rig


# ---- the sequence folder ----------------------------------------------------------------------

def test_layout_is_complete_and_ground_truth_matches_the_clip(sequence):
    out, clip, rig, config = sequence
    assert (out / "intri.yml").is_file() and (out / "extri.yml").is_file()
    assert Rig.load(out).names == rig.names
    for name in rig.names:
        images = sorted(p.name for p in (out / "images" / name).iterdir())
        assert images == [f"{t:06d}.jpg" for t in range(clip.n_frames)]
        backgrounds = sorted(p.name for p in (out / "background" / name).iterdir())
        assert backgrounds == [f"{b:06d}.jpg" for b in range(config.n_background)]
        masks = sorted(p.name for p in (out / "masks" / name).iterdir())
        assert masks == [f"{t:06d}.png" for t in range(clip.n_frames)]
        im = cv2.imread(str(out / "images" / name / "000000.jpg"))
        assert im is not None and im.shape == (120, 160, 3)
        m = cv2.imread(str(out / "masks" / name / "000000.png"), cv2.IMREAD_UNCHANGED)
        assert m.shape == (120, 160) and m.dtype == np.uint8 and (m > 0).sum() > 100
    gt = np.load(out / "ground_truth.npz")
    np.testing.assert_array_equal(gt["joints"], clip.joints)
    assert tuple(str(s) for s in gt["joint_names"]) == JOINT_NAMES
    assert float(gt["fps"]) == clip.fps
    np.testing.assert_array_equal(gt["frames"], np.arange(clip.n_frames))
    meta = json.loads((out / "synth.json").read_text())
    assert meta["config"]["noise"] == "default" and meta["seed"] == 3
    assert meta["config"] == json.loads(json.dumps(asdict(config)))
    assert meta["clip"]["name"] == "test_walk" and meta["clip"]["n_frames"] == clip.n_frames
    assert meta["noise_profile"]["sensor_sigma"] > 0


def test_the_sequence_reader_opens_the_folder(sequence):
    from hybridtrack.sequence import Sequence

    out, clip, rig, config = sequence
    with Sequence.open(out) as seq:
        assert seq.camera_names == rig.names and seq.n_frames == clip.n_frames and seq.has_masks
        np.testing.assert_array_equal(seq.ground_truth.joints, clip.joints)
        assert seq.ground_truth.fps == clip.fps
        assert len(seq.background("C4")) == config.n_background
        frame = seq.read_frame(1)
        assert frame.images["C2"].shape == (120, 160, 3) and frame.masks["C2"].max() == 255


def test_written_masks_match_the_renderer(sequence):
    out, clip, rig, config = sequence
    frame = Renderer(rig, config, scale=body_scale(clip.joints)).render_frame(clip.joints[2], frame_extras(clip, 2), 2)
    for name in rig.names:
        m = cv2.imread(str(out / "masks" / name / "000002.png"), cv2.IMREAD_UNCHANGED) > 0
        np.testing.assert_array_equal(m, frame.masks[name])


def test_refuses_a_non_empty_folder(sequence, tmp_path):
    out, clip, rig, _ = sequence
    with pytest.raises(InputDataError, match="not empty"):
        render_sequence(clip, out, rig=rig, config=SynthConfig(n_background=0))


# ---- what the images show ------------------------------------------------------------------------

def test_joint_projections_fall_inside_the_true_masks(renderer_320):
    renderer, clip, rig = renderer_320
    for t in range(clip.n_frames):
        frame = renderer.render_frame(clip.joints[t], frame_extras(clip, t), t)
        for name in rig.names:
            px = np.rint(rig[name].project(clip.joints[t])).astype(int)
            mask = frame.masks[name]
            assert np.all((px[:, 0] >= 0) & (px[:, 0] < 320) & (px[:, 1] >= 0) & (px[:, 1] < 240))
            inside = mask[px[:, 1], px[:, 0]]
            assert inside.all(), f"frame {t}, camera {name}: {np.array(JOINT_NAMES)[~inside]} outside the mask"


def test_lens_distortion_and_a_calibration_without_sizes():
    """Rays through distorted pixels: the joints still project (with distortion) into the mask."""
    from hybridtrack.cameras import Camera

    clip = walk_clip(1)
    K = np.array([[260.0, 0.0, 162.0], [0.0, 262.0, 118.0], [0.0, 0.0, 1.0]])
    # The person sits off-centre where the barrel distortion moves it by several pixels.
    cams = [Camera.look_at("barrel", (3200.0, -1200.0, 1800.0), (1500.0, 750.0, 1500.0), K, size=(320, 240),
                           dist=np.array([-0.35, 0.1, 0.001, -0.001, 0.0])),
            Camera.look_at("nosize", (-2500.0, 2000.0, 1500.0), (0.0, 0.0, 900.0), K)]
    rig = Rig(tuple(cams))
    frame = Renderer(rig, SynthConfig(noise="none", size=(320, 240))).render_frame(clip.joints[0], frame_extras(clip, 0))
    for cam in cams:
        mask = frame.masks[cam.name]
        assert mask.shape == (240, 320)
        px = np.rint(cam.project(clip.joints[0])).astype(int)
        assert mask[px[:, 1], px[:, 0]].all(), cam.name
    barrel = cams[0]
    pinhole = Camera("pinhole", barrel.K, np.zeros(5), barrel.R, barrel.T, barrel.size)
    shift = np.linalg.norm(barrel.project(clip.joints[0]) - pinhole.project(clip.joints[0]), axis=1)
    assert shift.min() > 4.0  # so the test above would fail if the rays ignored the distortion


def test_hands_and_feet_are_there_and_outside_the_cylinder_model(renderer_320):
    """The rendered body is not the tracker's cylinder model: hand ends and toe tips lie inside
    every silhouette, yet the toe tips lie well outside all ten cylinders (the model's forearms
    run on over the hand, so the hand ends are near them; its feet are only a heel)."""
    renderer, clip, rig = renderer_320
    t = 1
    frame = renderer.render_frame(clip.joints[t], frame_extras(clip, t), t)
    ends = np.array([clip.extras[k][t] for k in ("r_hand", "l_hand", "r_toe", "l_toe")])
    near = nearest_points(clip.poses[t], ends[2:], clip.body)
    assert not near.inside.any() and np.all(near.distance > 20.0)
    for name in rig.names:
        px = np.rint(rig[name].project(ends)).astype(int)
        assert frame.masks[name][px[:, 1], px[:, 0]].all(), name


def test_the_renderer_is_deterministic_for_a_seed(renderer_320):
    renderer, clip, rig = renderer_320
    again = Renderer(rig, renderer.config, scale=renderer.scale)
    other = Renderer(rig, SynthConfig(noise="default", seed=renderer.config.seed + 1), scale=renderer.scale)
    a = renderer.render_frame(clip.joints[0], frame_extras(clip, 0), 0)
    b = again.render_frame(clip.joints[0], frame_extras(clip, 0), 0)
    c = other.render_frame(clip.joints[0], frame_extras(clip, 0), 0)
    for name in rig.names:
        np.testing.assert_array_equal(a.images[name], b.images[name])
        np.testing.assert_array_equal(a.masks[name], c.masks[name])  # the seed changes looks, not geometry
        assert np.mean(np.abs(a.images[name].astype(int) - c.images[name].astype(int))) > 2.0
    np.testing.assert_array_equal(renderer.background_frame(1)["C1"], again.background_frame(1)["C1"])


def test_person_pixels_differ_from_the_background_frame(renderer_320):
    renderer, clip, rig = renderer_320
    frame = renderer.render_frame(clip.joints[0], frame_extras(clip, 0), 0)
    bg = renderer.background_frame(0)
    for name in rig.names:
        diff = np.abs(frame.images[name].astype(float) - bg[name].astype(float)).max(axis=2)
        person = frame.masks[name]
        # Far from the person (beyond its shadow): sensor noise only.
        far = cv2.dilate(person.astype(np.uint8), np.ones((41, 41), np.uint8)) == 0
        assert diff[person].mean() > 25.0, name
        assert diff[far].mean() < 12.0, name
        assert np.median(diff[person]) > 3 * np.median(diff[far]), name


def test_noise_levels_order_the_sensor_noise(renderer_320):
    _, clip, rig = renderer_320
    spread = {}
    for level in ("none", "low", "default", "high"):
        r = Renderer(rig.subset(["C1"]), SynthConfig(noise=level, seed=0))
        a, b = r.background_frame(0)["C1"].astype(float), r.background_frame(1)["C1"].astype(float)
        spread[level] = np.std(a - b)
    assert spread["none"] == 0.0
    assert spread["none"] < spread["low"] < spread["default"] < spread["high"]
    # The default level's sensor noise: N(0, 4^2) per pixel, independent between frames.
    r = Renderer(rig.subset(["C1"]), SynthConfig(noise="default", seed=0))
    clean = r.backgrounds[0][..., ::-1].astype(float)
    noise = [r.background_frame(i)["C1"].astype(float) - clean for i in range(3)]
    for a in noise:
        assert abs(a.std() - 4.0) < 0.3
    assert abs(np.corrcoef(noise[0].ravel(), noise[1].ravel())[0, 1]) < 0.02
    assert abs(np.corrcoef(noise[1].ravel(), noise[2].ravel())[0, 1]) < 0.02


def test_no_shadow_without_noise_and_a_shadow_by_default(renderer_320):
    _, clip, rig = renderer_320
    cam = rig.subset(["C2"])
    darkening = {}
    for level in ("none", "default"):
        r = Renderer(cam, SynthConfig(noise=level, seed=0))
        f = r.render_frame(clip.joints[0], frame_extras(clip, 0), 0)
        img, bg = f.images["C2"].astype(float), r.background_frame(0)["C2"].astype(float)
        person = f.masks["C2"]
        m8 = person.astype(np.uint8)
        # Around the person, beyond the one-pixel anti-aliased outline.
        ring = (cv2.dilate(m8, np.ones((11, 11), np.uint8)) > 0) & (cv2.dilate(m8, np.ones((5, 5), np.uint8)) == 0)
        darkening[level] = float(np.mean(bg[ring] - img[ring]))
    print("mean darkening around the person:", darkening)
    assert abs(darkening["none"]) < 1.0 and darkening["default"] > 5.0


# ---- geometry --------------------------------------------------------------------------------------

def _round_cone_sdf(points: np.ndarray, p: RoundCone, n: int = 1001) -> np.ndarray:
    """A slow reference: the round cone is the union of the spheres swept from (a, ra) to (b, rb)."""
    s = np.linspace(0.0, 1.0, n)
    c = p.a[None, :] + s[:, None] * (p.b - p.a)[None, :]
    r = p.ra + s * (p.rb - p.ra)
    d = np.linalg.norm(points[:, None, :] - c[None, :, :], axis=2) - r[None, :]
    return d.min(axis=1)


@given(
    seed=st.integers(0, 2**31 - 1),
    ra=st.floats(20.0, 90.0),
    rb=st.floats(20.0, 90.0),
    length=st.floats(10.0, 500.0),
)
def test_round_cone_hits_agree_with_the_swept_sphere_reference(seed, ra, rb, length):
    rng = np.random.default_rng(seed)
    a = rng.uniform(-100, 100, 3)
    axis = rng.normal(size=3)
    b = a + length * axis / np.linalg.norm(axis)
    cone = RoundCone("test", a, b, ra, rb, 0)
    o = rng.normal(size=3)
    o = 3000.0 * o / np.linalg.norm(o)
    target = a + rng.uniform(-0.3, 1.3) * (b - a) + rng.normal(scale=80.0, size=(64, 3))
    D = target - o
    D /= np.linalg.norm(D, axis=1, keepdims=True)
    hits = intersect_round_cone(o, D, cone)
    hit = np.isfinite(hits.t)
    if hit.any():
        q = o + hits.t[hit, None] * D[hit]
        assert np.abs(_round_cone_sdf(q, cone)).max() < 0.05
        before = o + (hits.t[hit, None] - 0.5) * D[hit]
        assert np.all(_round_cone_sdf(before, cone) > 0)
        # The normal is the direction of steepest distance increase.
        eps = 0.5
        n = hits.normal[hit]
        grad = (_round_cone_sdf(q + eps * n, cone) - _round_cone_sdf(q - eps * n, cone)) / (2 * eps)
        assert np.all(grad > 0.99)
    if (~hit).any():
        # A missed ray stays outside all along its closest approach to the cone.
        ts = np.linspace(2000.0, 4000.0, 201)
        for d in D[~hit][:8]:
            assert _round_cone_sdf(o + ts[:, None] * d, cone).min() > -1e-6


@pytest.mark.parametrize("origin", [(0.0, 0.0, 3000.0), (0.0, 0.0, -3000.0), (30.0, 0.0, 3000.0), (0.0, 2500.0, 200.0)])
def test_round_cone_rays_along_the_axis_and_from_beyond_the_apex(origin):
    """A thigh-like cone whose apex lies 1.2 m beyond its thin end: cameras on and near the
    axis (inside the cone's other nappe) still see the right surface."""
    cone = RoundCone("thigh", np.zeros(3), np.array([0.0, 0.0, 400.0]), 75.0, 50.0, 0)
    o = np.array(origin)
    rng = np.random.default_rng(0)
    D = np.array([0.0, 0.0, 200.0]) + rng.normal(scale=70.0, size=(200, 3)) - o
    D /= np.linalg.norm(D, axis=1, keepdims=True)
    hits = intersect_round_cone(o, D, cone)
    hit = np.isfinite(hits.t)
    assert 20 < hit.sum()
    q = o + hits.t[hit, None] * D[hit]
    assert np.abs(_round_cone_sdf(q, cone)).max() < 0.05
    assert np.all(_round_cone_sdf(o + (hits.t[hit, None] - 0.5) * D[hit], cone) > 0)
    for d in D[~hit][:10]:
        ts = np.linspace(0.0, 6000.0, 601)
        assert _round_cone_sdf(o + ts[:, None] * d, cone).min() > -1e-6


def test_ellipsoid_hits_lie_on_the_surface():
    rng = np.random.default_rng(7)
    axes = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    e = Ellipsoid("test", np.array([10.0, -20.0, 900.0]), axes, np.array([150.0, 90.0, 60.0]), 0)
    o = np.array([0.0, -3000.0, 1500.0])
    D = e.centre + rng.normal(scale=120.0, size=(500, 3)) - o
    D /= np.linalg.norm(D, axis=1, keepdims=True)
    hits = intersect_ellipsoid(o, D, e)
    hit = np.isfinite(hits.t)
    assert 50 < hit.sum() < 500
    q_local = ((o + hits.t[hit, None] * D[hit]) - e.centre) @ axes / e.radii
    np.testing.assert_allclose(np.linalg.norm(q_local, axis=1), 1.0, atol=1e-9)
    assert np.all(np.einsum("ij,ij->i", hits.normal[hit], D[hit]) < 0)  # normals face the camera


def test_every_joint_is_inside_the_body_surface():
    clip = walk_clip(3)
    for t in range(clip.n_frames):
        prims = body_primitives(clip.joints[t], frame_extras(clip, t))
        inside = np.zeros(len(JOINT_NAMES), dtype=bool)
        for p in prims:
            if isinstance(p, RoundCone):
                inside |= _round_cone_sdf(clip.joints[t], p, 801) < -5.0
            else:
                q = (clip.joints[t] - p.centre) @ p.axes / p.radii
                inside |= np.linalg.norm(q, axis=1) < 0.97
        assert inside.all(), np.array(JOINT_NAMES)[~inside]


def test_body_primitives_reject_bad_joints():
    with pytest.raises(InputDataError, match="joints"):
        body_primitives(np.zeros((14, 3)))
    bad = walk_clip(1).joints[0].copy()
    bad[3, 0] = np.nan
    with pytest.raises(InputDataError):
        body_primitives(bad)


# ---- clips and configuration ----------------------------------------------------------------

def test_center_clip_moves_the_path_to_the_middle():
    clip = walk_clip(5)
    clip = MocapClip.from_poses(clip.poses + np.r_[1500.0, -700.0, np.zeros(N_DOF - 2)], clip.body, clip.fps)
    moved, offset = center_clip(clip)
    pelvis = moved.joints[:, 0, :2]
    np.testing.assert_allclose(pelvis.min(axis=0) + pelvis.max(axis=0), 0.0, atol=1e-9)
    assert offset[2] == 0.0
    np.testing.assert_allclose(moved.joints - clip.joints, np.broadcast_to(offset, clip.joints.shape), atol=1e-9)
    np.testing.assert_allclose(moved.extras["l_toe"], clip.extras["l_toe"] + offset, atol=1e-9)
    # The moved poses still describe the moved joints.
    np.testing.assert_allclose(MocapClip.from_poses(moved.poses, clip.body).joints, moved.joints, atol=1e-6)


def test_resample_clip_interpolates_joints():
    clip = walk_clip(9, fps=120.0)
    half = resample_clip(clip, 60.0)
    assert half.fps == 60.0 and half.n_frames == 5
    np.testing.assert_allclose(half.joints, clip.joints[::2], atol=1e-9)
    np.testing.assert_allclose(half.extras["r_toe"], clip.extras["r_toe"][::2], atol=1e-9)
    double = resample_clip(clip, 240.0)
    assert double.n_frames == 17
    np.testing.assert_allclose(double.joints[1], 0.5 * (clip.joints[0] + clip.joints[1]), atol=1e-9)
    assert resample_clip(clip, 120.0) is clip
    with pytest.raises(InputDataError):
        resample_clip(clip, 0.0)


@pytest.mark.parametrize("kwargs, message", [
    ({"noise": "bogus"}, "noise"),
    ({"size": (640,)}, "size"),
    ({"size": (8, 8)}, "at least"),
    ({"n_cameras": 0}, "n_cameras"),
    ({"seed": -1}, "seed"),
    ({"jpeg_quality": 0}, "jpeg_quality"),
])
def test_synth_config_rejects_bad_values(kwargs, message):
    with pytest.raises(InputDataError, match=message):
        SynthConfig(**kwargs)


def test_render_sequence_reports_progress_and_keeps_info(tmp_path):
    calls = []
    out = render_sequence(walk_clip(3), tmp_path / "S", rig=Rig.default(2, (48, 36)), config=SynthConfig(n_background=1),
                          progress=lambda done, total: calls.append((done, total)), info={"motion": "test"})
    assert calls == [(1, 3), (2, 3), (3, 3)]
    assert json.loads((out / "synth.json").read_text())["motion"] == {"motion": "test"}


def test_body_scale_follows_the_leg_length():
    clip = walk_clip(2)
    assert body_scale(clip.joints) == pytest.approx(1.0, abs=0.01)  # 430 + 420 mm legs
    small = MocapClip.from_poses(clip.poses, BodyDimensions().scaled(0.85), clip.fps)
    assert body_scale(small.joints) == pytest.approx(0.85, abs=0.01)
    assert body_scale(clip.joints * 3.0) == 1.3  # clamped


def test_render_sequence_rejects_a_bad_clip(tmp_path):
    clip = walk_clip(2)
    bad = MocapClip(name="bad", fps=60.0, joints=clip.joints[:, :14])
    with pytest.raises(InputDataError, match=r"\(T, 15, 3\)"):
        render_sequence(bad, tmp_path / "x", rig=Rig.default(1, (32, 24)))
    empty = MocapClip(name="empty", fps=60.0, joints=np.zeros((0, 15, 3)))
    with pytest.raises(InputDataError, match="no frames"):
        render_sequence(empty, tmp_path / "y", rig=Rig.default(1, (32, 24)))


# ---- the command line -----------------------------------------------------------------------------

def test_cli_renders_a_motion_file(tmp_path, monkeypatch):
    """``hybridtrack synth FILE`` with the mocap loader patched: loaded at 120 fps, resampled to
    60, sliced, rendered."""
    motion = tmp_path / "walk.bvh"
    motion.write_text("stand-in: the loader is patched\n")
    calls = []

    def fake_load_motion(path, skeleton=None, fps=None):
        calls.append((str(path), skeleton))
        return walk_clip(9, fps=120.0)

    monkeypatch.setattr(hybridtrack.mocap, "load_motion", fake_load_motion, raising=False)
    out = tmp_path / "SEQ"
    rc = main(["synth", str(motion), "--out", str(out), "--cameras", "3", "--size", "96x72", "--fps", "60",
               "--frames", "1:3", "--noise", "low", "--seed", "5", "--background-frames", "2", "--masks", "--quiet"])
    assert rc == 0 and calls == [(str(motion), None)]
    gt = np.load(out / "ground_truth.npz")
    meta = json.loads((out / "synth.json").read_text())
    offset = np.array(meta["motion"]["offset_mm"])
    np.testing.assert_allclose(gt["joints"], walk_clip(9, fps=120.0).joints[2:6:2] + offset, atol=1e-3)
    pelvis = gt["joints"][:, 0, :2]
    np.testing.assert_allclose(pelvis.min(axis=0) + pelvis.max(axis=0), 0.0, atol=1e-2)  # centred path
    assert offset[2] == 0.0 and float(gt["fps"]) == 60.0
    assert Rig.load(out).names == ("C1", "C2", "C3")
    assert sorted(p.name for p in (out / "images" / "C3").iterdir()) == ["000000.jpg", "000001.jpg"]
    assert len(list((out / "background" / "C1").iterdir())) == 2
    assert len(list((out / "masks" / "C2").iterdir())) == 2
    assert meta["config"]["noise"] == "low" and meta["seed"] == 5 and meta["config"]["size"] == [96, 72]


@pytest.mark.parametrize("argv, message", [
    (["--size", "640"], "WIDTHxHEIGHT"),
    (["--frames", "5:2"], "B must be greater than A"),
    (["--frames", "a:b"], "whole frame numbers"),
    (["--noise", "bogus"], "invalid choice: 'bogus'"),
    (["--fps", "-3"], "positive"),
    (["--cameras", "0"], ">= 1"),
])
def test_cli_bad_arguments_get_clear_errors(argv, message, tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["synth", "walk", "--out", str(tmp_path / "SEQ")] + argv)
    assert exc.value.code == 2
    assert message in capsys.readouterr().err


def test_cli_no_center_keeps_the_motion_in_place(tmp_path, monkeypatch):
    motion = tmp_path / "walk.bvh"
    motion.write_text("stand-in\n")
    monkeypatch.setattr(hybridtrack.mocap, "load_motion", lambda path, skeleton=None, fps=None: walk_clip(2),
                        raising=False)
    out = tmp_path / "SEQ"
    assert main(["synth", str(motion), "--out", str(out), "--cameras", "1", "--size", "32x24", "--no-center",
                 "--background-frames", "0", "--quiet"]) == 0
    np.testing.assert_array_equal(np.load(out / "ground_truth.npz")["joints"], walk_clip(2).joints)


def test_cli_frames_beyond_the_motion_and_missing_files(tmp_path, monkeypatch, capsys):
    motion = tmp_path / "walk.bvh"
    motion.write_text("stand-in\n")
    monkeypatch.setattr(hybridtrack.mocap, "load_motion", lambda path, skeleton=None, fps=None: walk_clip(4),
                        raising=False)
    rc = main(["synth", str(motion), "--out", str(tmp_path / "A"), "--frames", "0:50", "--quiet"])
    assert rc == 2 and "has only 4 frames" in capsys.readouterr().err
    rc = main(["synth", str(tmp_path / "nope.amc"), "--out", str(tmp_path / "B"), "--quiet"])
    assert rc == 2 and "no such motion file" in capsys.readouterr().err
    rc = main(["synth", str(motion), "--skeleton", str(tmp_path / "nope.asf"), "--out", str(tmp_path / "C")])
    assert rc == 2 and "no such skeleton file" in capsys.readouterr().err
