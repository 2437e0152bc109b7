"""Multi-view consistency: a blob one view alone sees is dropped, the person is kept, a hole that
the other views contradict is filled."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from hybridtrack.cameras import Rig
from hybridtrack.consistency import ConsistencyConfig, MultiViewConsistency, common_target
from hybridtrack.errors import InputDataError
from hybridtrack.mocap import procedural
from hybridtrack.synth import Renderer, SynthConfig

SIZE = (320, 240)


@pytest.fixture(scope="module")
def scene():
    rig = Rig.default(4, SIZE)
    frame = Renderer(rig, SynthConfig(size=SIZE, seed=1)).render_frame(procedural.generate("walk", 1, seed=2).joints[0], None, 0)
    return rig, {n: m.astype(np.uint8) * 255 for n, m in frame.masks.items()}


def test_common_target_of_the_default_rig():
    np.testing.assert_allclose(common_target(Rig.default()), [0.0, 0.0, 900.0], atol=1e-6)


def test_a_blob_seen_by_one_view_is_dropped_and_the_person_kept(scene):
    rig, masks = scene
    mv = MultiViewConsistency(rig, ConsistencyConfig(slack_px=4, grow_px=4))
    noisy = dict(masks)
    blob = np.zeros_like(masks["C1"])
    cv2.circle(blob, (40, 200), 18, 255, -1)  # a reflection in the corner of one view
    assert not np.any(blob & masks["C1"])
    noisy["C1"] = masks["C1"] | blob
    out = mv.prune(noisy)
    assert not np.any(out["C1"][blob > 0])
    for n in rig.names:
        kept = np.count_nonzero(out[n] & masks[n]) / np.count_nonzero(masks[n])
        assert kept > 0.98, (n, kept)


def test_a_hole_the_other_views_contradict_is_filled(scene):
    rig, masks = scene
    mv = MultiViewConsistency(rig)
    holed = dict(masks)
    ys, xs = np.nonzero(masks["C2"])
    cy, cx = int(np.median(ys)), int(np.median(xs))
    m = masks["C2"].copy()
    cv2.circle(m, (cx, cy), 4, 0, -1)  # e.g. the shirt matching the wall behind
    assert np.count_nonzero(masks["C2"]) - np.count_nonzero(m) > 20
    holed["C2"] = m
    out = mv.prune(holed)
    hole = (masks["C2"] > 0) & (m == 0)
    assert np.mean(out["C2"][hole] > 0) > 0.9
    off = MultiViewConsistency(rig, ConsistencyConfig(fill_holes=False)).prune(holed)
    assert np.mean(off["C2"][hole] > 0) < 0.1


def test_config_is_validated():
    with pytest.raises(InputDataError, match="voxel_mm"):
        ConsistencyConfig(voxel_mm=0.0)
    with pytest.raises(InputDataError, match="no camera"):
        MultiViewConsistency(Rig.default(3, SIZE)).prune({"X": np.zeros((240, 320), np.uint8)})


def test_reprojection_iou_is_high_for_consistent_masks_and_drops_for_a_bad_view(scene):
    rig, masks = scene
    mv = MultiViewConsistency(rig, ConsistencyConfig(voxel_mm=20.0, scale=1.0, half_width_mm=1200.0, slack_px=1))
    good = mv.reprojection_iou(masks)
    assert min(good.values()) > 0.75, good  # measured 0.82-0.85
    bad = dict(masks)
    m = masks["C3"].copy()
    ys, xs = np.nonzero(m)
    cv2.circle(m, (int(xs.max()) + 40, int(np.median(ys))), 25, 255, -1)  # a shadow beside the person
    bad["C3"] = m
    worse = mv.reprojection_iou(bad)
    assert worse["C3"] < good["C3"] - 0.1, (good, worse)
    empty = dict(masks)
    empty["C1"] = np.zeros_like(masks["C1"])
    assert np.isnan(mv.reprojection_iou(empty)["C1"])
