"""hybridtrack.silhouette_fit: the body's size fitted to masks in image space."""

import numpy as np
import pytest

from hybridtrack.body import BodyDimensions
from hybridtrack.cameras import Camera, Rig
from hybridtrack.errors import InputDataError
from hybridtrack.overlay import model_silhouette
from hybridtrack.silhouette_fit import (SilhouetteFitConfig, _swap_legs, body_with_factors, disagreement, fit_body_to_masks,
                                        mean_model_iou)


def _rig():
    K = [[260.0, 0, 120], [0, 260.0, 160], [0, 0, 1]]
    return Rig((Camera.look_at("front", (0.0, -4000.0, 1000.0), (0.0, 0.0, 900.0), K, size=(240, 320)),
                Camera.look_at("side", (4000.0, 300.0, 1100.0), (0.0, 0.0, 900.0), K, size=(240, 320))))


def _poses(n=4):
    rng = np.random.default_rng(3)
    poses = np.zeros((n, 25))
    poses[:, 2] = 950.0
    poses[:, 3:] = rng.normal(0.0, 0.25, (n, 22))
    return poses


def test_fit_recovers_a_fatter_taller_body():
    rig, poses, ref = _rig(), _poses(), BodyDimensions()
    truth = body_with_factors(ref, {"scale": 1.08, "torso": 1.3, "legs": 1.25, "arms": 0.9})
    masks = [{c.name: model_silhouette(p, c, truth) for c in rig} for p in poses]
    fit = fit_body_to_masks(poses, masks, rig, ref, SilhouetteFitConfig(frames=4))
    assert fit.iou_before < 0.85
    assert fit.iou_after > 0.95
    assert fit.factors["scale"] == pytest.approx(1.08, abs=0.03)
    assert fit.factors["torso"] == pytest.approx(1.3, rel=0.08)
    assert fit.factors["legs"] == pytest.approx(1.25, rel=0.08)
    assert fit.iou_after == pytest.approx(mean_model_iou(poses, masks, rig, fit.body), abs=1e-9)
    assert "mean IoU" in fit.message and fit.to_dict()["frames"] == [0, 1, 2, 3]


def test_fit_of_the_right_body_stays():
    rig, poses, ref = _rig(), _poses(3), BodyDimensions()
    masks = [{c.name: model_silhouette(p, c, ref) for c in rig} for p in poses]
    fit = fit_body_to_masks(poses, masks, rig, ref)
    assert fit.iou_after == pytest.approx(1.0, abs=1e-6) and all(v == 1.0 for v in fit.factors.values())


def test_disagreement_splits_near_and_far():
    model = np.zeros((100, 100), np.uint8)
    mask = np.zeros_like(model)
    model[20:60, 20:40] = 255          # 800 px
    mask[20:60, 22:42] = 255           # shifted by 2 px: 80 px each way, all near
    mask[80:90, 80:90] = 255           # a far false region: 100 px
    d = disagreement(model, mask, near=0.05)
    assert d["missed"] == pytest.approx(180 / 900)
    assert d["missed_near"] == pytest.approx(80 / 900) and d["missed_far"] == pytest.approx(100 / 900)
    assert d["extra"] == pytest.approx(80 / 800) and d["extra_far"] == 0.0
    assert d["iou"] == pytest.approx(720 / 980)


def test_bad_input():
    rig, ref = _rig(), BodyDimensions()
    with pytest.raises(InputDataError, match="mask sets"):
        fit_body_to_masks(np.zeros((2, 25)), [{}], rig, ref)
    with pytest.raises(InputDataError, match="no frame"):
        fit_body_to_masks(np.full((1, 25), np.nan), [{"front": np.zeros((320, 240), np.uint8)}], rig, ref)
    with pytest.raises(InputDataError, match="bounds"):
        SilhouetteFitConfig(bounds={"scale": (1.1, 1.2)})
    with pytest.raises(InputDataError, match="shapes"):
        disagreement(np.zeros((3, 3)), np.zeros((4, 4)))


def test_pose_refinement_brings_a_perturbed_pose_back():
    from hybridtrack.silhouette_fit import PoseRefineConfig, refine_poses_to_masks

    rig, body = _rig(), BodyDimensions()
    truth = _poses(2)
    truth[:, 14] = 0.5   # a hip flexed: the leg forward, visible from the side
    masks = [{c.name: model_silhouette(p, c, body) for c in rig} for p in truth]
    start = truth.copy()
    start[:, 0] += 60.0                       # 6 cm off
    start[:, 14] -= 0.3                       # the leg less forward
    start[1] = _swap_legs(start[1])           # and, in the second frame, the legs crossed over
    out, before, after = refine_poses_to_masks(start, masks, rig, body, config=PoseRefineConfig(steps=(0.1, 0.05, 0.02)))
    assert np.all(after > before + 0.1) and np.all(after > 0.9)
    assert np.all(np.abs(out[:, 0] - truth[:, 0]) < 25.0)
    assert np.all(np.abs(out[:, 14] - truth[:, 14]) < 0.12)
    # a frame without masks or a finite pose is left as it is
    out2, b2, _ = refine_poses_to_masks(np.vstack([start[:1], np.full((1, 25), np.nan)]), [masks[0], {}], rig, body,
                                        config=PoseRefineConfig(steps=(0.1,)))
    assert np.isnan(b2[1]) and np.all(np.isnan(out2[1]))
    with pytest.raises(InputDataError, match="mask sets"):
        refine_poses_to_masks(start, masks[:1], rig, body)
    with pytest.raises(InputDataError, match="steps"):
        PoseRefineConfig(steps=())
