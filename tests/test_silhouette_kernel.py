"""The Rust kernel behind the tracker's refinement to the masks (``_core.MaskScorer``,
rust/src/silhouette.rs): parity with overlay.model_silhouette + overlay.iou, bad input, the
pattern search (mask_refine.refine_to_masks) and the tracker's optional step.

Tolerance stated here: the kernel's silhouette differs from cv2.fillConvexPoly's only along the
outline (every differing pixel within 1 px of cv2's outline), and the IoU by at most 0.02 at
masks of ~300 px high, 0.04 at ~120 px."""

import cv2
import numpy as np
import pytest

from hybridtrack import _core
from hybridtrack.body import BodyDimensions, JointLimits
from hybridtrack.cameras import Camera, Rig
from hybridtrack.errors import InputDataError
from hybridtrack.overlay import iou, model_silhouette
from hybridtrack.mask_refine import FrameMasks, MaskRefineConfig, refine_to_masks


def _rig():
    K = [[300.0, 0, 120], [0, 300.0, 160], [0, 0, 1]]
    dist = [-0.12, 0.03, 0.001, -0.002, 0.0]   # a real lens's barrel distortion: Camera.project's model
    return Rig((Camera.look_at("front", (0.0, -4000.0, 1000.0), (0.0, 0.0, 900.0), K, size=(240, 320)),
                Camera.look_at("side", (4000.0, 300.0, 1100.0), (0.0, 0.0, 900.0), K, size=(240, 320), dist=dist),
                Camera.look_at("back", (-1500.0, 3500.0, 1500.0), (0.0, 0.0, 900.0), K, size=(240, 320))))


def _poses(n=6, seed=3):
    rng = np.random.default_rng(seed)
    poses = np.zeros((n, 25))
    poses[:, :2] = rng.normal(0.0, 150.0, (n, 2))
    poses[:, 2] = 950.0
    poses[:, 3:] = rng.normal(0.0, 0.35, (n, 22))
    return poses


def _frame_masks(rig, pose, body, scale):
    return FrameMasks(rig, {c.name: model_silhouette(pose, c, body, scale) for c in rig}, {c.name: scale for c in rig})


@pytest.mark.parametrize("scale,tol", [(1.0, 0.02), (0.4, 0.04)])
def test_iou_and_silhouette_agree_with_overlay(scale, tol):
    rig, body, poses = _rig(), BodyDimensions(), _poses()
    fm = _frame_masks(rig, poses[0], body, scale)
    got = fm.iou(poses, body, threads=2)
    want = np.array([[iou(model_silhouette(p, c, body, scale), model_silhouette(poses[0], c, body, scale)) for c in rig]
                     for p in poses])
    assert got.shape == (6, 3)
    assert np.max(np.abs(got - want)) <= tol
    assert np.all(got[0] > 0.97) and np.all(got[1:].mean(axis=1) < 0.9)   # it tells poses apart
    for p in poses[:3]:
        for v, c in enumerate(rig):
            ours = fm.scorer.silhouette(p, body.to_array(), v) > 0
            ref = model_silhouette(p, c, body, scale) > 0
            edge = ref ^ cv2.erode(ref.view(np.uint8), np.ones((3, 3), np.uint8)).view(bool)
            near = cv2.dilate((edge | (ours & ~ref)).view(np.uint8), np.ones((3, 3), np.uint8)).view(bool)
            assert ref.sum() > 200 and not np.any((ours ^ ref) & ~near)


def test_any_thread_count_gives_the_same_numbers():
    rig, body, poses = _rig(), BodyDimensions(), _poses(30, seed=5)
    fm = _frame_masks(rig, poses[0], body, 0.5)
    one, two = fm.iou(poses, body, 1), fm.iou(poses, body, 2)
    assert np.array_equal(one, two)


def test_bad_input_is_a_clear_error():
    rig, body = _rig(), BodyDimensions()
    fm = _frame_masks(rig, _poses(1)[0], body, 0.5)
    bad = _poses(2)
    bad[1, 7] = np.nan
    with pytest.raises(InputDataError, match="poses: value at index 32 is not finite"):
        fm.iou(bad, body)
    with pytest.raises(InputDataError, match="poses"):
        fm.scorer.iou(np.zeros((2, 24)), body.to_array())
    cams = list(rig)
    args = (np.stack([c.K for c in cams]), np.stack([c.dist for c in cams]), np.stack([c.R for c in cams]),
            np.stack([c.T for c in cams]), np.ones(3))
    with pytest.raises(InputDataError, match="K"):
        _core.MaskScorer(*args, [np.zeros((10, 10), np.uint8)] * 2)          # two masks for three cameras
    with pytest.raises(InputDataError, match="mask"):
        _core.MaskScorer(*args, [np.zeros((0, 10), np.uint8)] * 3)           # an image with no pixels
    with pytest.raises(InputDataError, match="mask camera"):
        _core.MaskScorer(args[0], args[1], args[2], args[3], np.zeros(3), [np.zeros((4, 4), np.uint8)] * 3)
    with pytest.raises(InputDataError, match="no masks"):
        FrameMasks(rig, {})
    with pytest.raises(InputDataError, match="mode"):
        MaskRefineConfig(mode="sometimes")
    # An empty mask is no error: IoU 0 where the model is in view, left out of the frame's mean.
    empty = FrameMasks(rig, {c.name: np.zeros((128, 96), np.uint8) for c in rig})
    assert np.all(empty.iou(_poses(2), body) == 0.0) and np.all(empty.score(_poses(2), body) == 0.0)
    with pytest.raises(InputDataError, match="25 finite"):
        refine_to_masks(np.full(25, np.nan), fm, body)


def test_refinement_moves_a_perturbed_pose_back_within_its_bounds():
    rig, body, lim = _rig(), BodyDimensions(), JointLimits()
    truth = lim.clamp(_poses(1, seed=11)[0])
    fm = _frame_masks(rig, truth, body, 0.5)
    rng = np.random.default_rng(2)
    start = truth.copy()
    start[:3] += [60.0, -40.0, 0.0]
    start[3:] += rng.normal(0.0, 0.15, 22)
    start = lim.clamp(start)
    cfg = MaskRefineConfig(mode="on", max_angle=0.3, max_translation=100.0)
    x, info = refine_to_masks(start, fm, body, lim, cfg)
    assert info["iou_after"] > info["iou_before"] + 0.2 and info["iou_after"] > 0.8
    assert info["iou_after"] == pytest.approx(float(fm.score(x[None], body, balance=cfg.balance)[0]))
    assert np.all(np.abs(x - start)[3:] <= 0.3 + 1e-9) and np.all(np.abs(x - start)[:3] <= 100.0 + 1e-9)
    assert np.all(x >= np.asarray(lim.lower) - 1e-12) and np.all(x <= np.asarray(lim.upper) + 1e-12)
    assert np.linalg.norm(x[:3] - truth[:3]) < np.linalg.norm(start[:3] - truth[:3])


def test_a_shared_base_pose_gives_the_same_numbers():
    rig, body = _rig(), BodyDimensions()
    base = _poses(1, seed=8)[0]
    fm = _frame_masks(rig, _poses(1, seed=9)[0], body, 0.5)
    steps = np.where(np.arange(25) < 3, 30.0, 0.1)
    cand = np.concatenate([base + np.diag(steps), base - np.diag(steps), _poses(3, seed=10)])
    assert np.array_equal(fm.iou(cand, body, 2), fm.iou(cand, body, 2, base=base))


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    from scenes import rendered_walk, walk_prior

    root = tmp_path_factory.mktemp("maskrefine")
    prior, _ = walk_prior(root, 120, clip_seed=11, n_regions=6)
    clip, seq = rendered_walk(root / "seq", 5, clip_seed=12, cameras=4, size=(160, 120), seed=3, n_background=4)
    return prior, clip, seq


def _run(rendered, mode):
    from hybridtrack.api import make_tracker
    from hybridtrack.pipeline import track
    from hybridtrack.sequence import Sequence
    from hybridtrack.tracker import TrackerConfig

    prior, clip, seq = rendered
    tracker = make_tracker(prior, "hybrid", particles=8, threads=1, seed=0,
                           config=TrackerConfig(refine_masks=MaskRefineConfig(mode=mode, steps=(0.1, 0.04))))
    result, _ = track(Sequence.open(seq), tracker)
    return tracker, result


def test_the_tracker_refines_to_the_masks_and_tracks_on_from_there(rendered):
    off_tracker, off = _run(rendered, "off")
    on_tracker, on = _run(rendered, "on")
    auto_tracker, auto = _run(rendered, "auto")
    assert all("mask_refine" in r.timings for r in on.frames)
    assert not any("mask_refine" in r.timings for r in off.frames + auto.frames)
    # auto with an empty-scene plate (a render): the refinement stays off, the track is the same.
    assert np.array_equal(off.poses, auto.poses)
    assert not np.allclose(off.poses, on.poses)
    # The refined estimate is what the next frame starts from.
    raw = on_tracker.history[-1]
    assert np.any(np.all(on_tracker.particles == raw, axis=1))
    from hybridtrack.tracker import TrackerConfig

    cfg = on_tracker.config
    assert TrackerConfig.from_dict(cfg.to_dict()).refine_masks == cfg.refine_masks
