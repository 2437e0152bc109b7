"""The occlusion-aware visual hull: a static occluder cut out of one view's silhouette must not
carve the person away when the hull is told where it is (given, or estimated from the take)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from hybridtrack.cameras import Rig
from hybridtrack.errors import InputDataError, SequenceError
from hybridtrack.hull import HullConfig, visual_hull
from hybridtrack.occlusion import OcclusionConfig, estimate_occluders, load_occluders, occlusion_aware_hull

from test_hull import CYL_C, CYL_H, CYL_R, cylinder_masks

CFG = HullConfig(points_per_view=150)


@pytest.fixture(scope="module")
def rig():
    return Rig.default()


@pytest.fixture(scope="module")
def scene(rig):
    """The cylinder's true masks, and camera C1's occluder: the image below the projection of
    the cylinder's mid-height (its lower half hidden behind a wall in that view)."""
    masks = {n: m > 0 for n, m in cylinder_masks(rig).items()}
    cam = rig["C1"]
    v = cam.project(CYL_C[None, :])[0, 1]
    occ = np.zeros((cam.size[1], cam.size[0]), bool)
    occ[int(v):, :] = True
    carved = dict(masks)
    carved["C1"] = masks["C1"] & ~occ
    return masks, carved, {"C1": occ}


def _low(points):
    """Points of the cylinder's lower half (below its mid-height, less 50 mm)."""
    return points[points[:, 2] < CYL_C[2] - 50.0]


def test_an_occluder_carves_the_plain_hull_and_not_the_occlusion_aware_one(rig, scene):
    masks, carved, occ = scene
    true_low = len(_low(visual_hull(masks, rig, CFG).points))
    plain = visual_hull(carved, rig, CFG)
    aware = occlusion_aware_hull(carved, rig, occ, CFG)
    # Measured: 352 lower-half points with the true masks, 0 carved, 300 occlusion-aware.
    assert true_low > 200
    assert len(_low(plain.points)) < 0.1 * true_low
    low = _low(aware.points)
    assert len(low) > 0.7 * true_low
    # ... and they lie on the cylinder's side, as the true hull's do.
    radial = np.linalg.norm(low[:, :2] - CYL_C[:2], axis=1)
    assert np.median(np.abs(radial - CYL_R)) < 15.0
    # No point comes from C1's contour along the occluder's edge (that is the wall, not the body).
    from_c1 = aware.points[aware.view == rig.index("C1")]
    v_edge = rig["C1"].project(CYL_C[None, :])[0, 1]
    assert np.all(np.abs(rig["C1"].project(from_c1)[:, 1] - v_edge) > OcclusionConfig().margin_px)


def test_no_occluders_is_the_plain_hull(rig, scene):
    masks, _, _ = scene
    a, b = visual_hull(masks, rig, CFG), occlusion_aware_hull(masks, rig, {}, CFG)
    np.testing.assert_array_equal(a.points, b.points)


def test_occluders_are_estimated_from_the_take(rig, scene):
    masks, carved, occ = scene
    est = estimate_occluders([carved] * 5, rig, CFG)
    assert set(est) == {"C1"}
    hidden = masks["C1"] & occ["C1"]  # the part of the person C1 cannot see
    assert (est["C1"] & hidden).sum() > 0.8 * hidden.sum()
    # Nothing where the person is seen.
    assert (est["C1"] & carved["C1"]).sum() < 0.05 * carved["C1"].sum()
    # Too few frames: nothing qualifies.
    assert estimate_occluders([carved] * 4, rig, CFG) == {}
    # The estimate gives the occlusion-aware hull back its lower half.
    aware = occlusion_aware_hull(carved, rig, est, CFG)
    assert len(_low(aware.points)) > 0.7 * len(_low(visual_hull(masks, rig, CFG).points))


def test_occluder_files_are_read_and_bad_ones_named(tmp_path, rig, scene):
    _, _, occ = scene
    assert load_occluders(tmp_path, rig) == {}
    (tmp_path / "occluders").mkdir()
    cv2.imwrite(str(tmp_path / "occluders" / "C1.png"), occ["C1"].astype(np.uint8) * 255)
    got = load_occluders(tmp_path, rig)
    assert set(got) == {"C1"} and np.array_equal(got["C1"], occ["C1"])
    cv2.imwrite(str(tmp_path / "occluders" / "C2.png"), np.zeros((10, 10), np.uint8))
    with pytest.raises(SequenceError, match=r"C2\.png.*shape"):
        load_occluders(tmp_path, rig)
    (tmp_path / "occluders" / "C2.png").unlink()
    (tmp_path / "occluders" / "X9.png").write_bytes(b"not a png")
    with pytest.raises(SequenceError, match=r"X9\.png"):
        load_occluders(tmp_path, rig)
    with pytest.raises(InputDataError, match="not in the rig"):
        occlusion_aware_hull(scene[1], rig, {"X9": occ["C1"]}, CFG)
    with pytest.raises(InputDataError, match="min_missing_fraction"):
        OcclusionConfig(min_missing_fraction=0.0)


def test_the_front_end_uses_the_sequence_occluders(tmp_path, rig, scene):
    """``SEQ/occluders/<camera>.png`` reaches the hull that ``track`` builds."""
    from types import SimpleNamespace

    from hybridtrack.pipeline import FrontEnd

    masks, carved, occ = scene
    (tmp_path / "occluders").mkdir()
    cv2.imwrite(str(tmp_path / "occluders" / "C1.png"), occ["C1"].astype(np.uint8) * 255)
    front = FrontEnd(SimpleNamespace(folder=tmp_path, rig=rig, has_masks=True), hull=CFG)
    assert set(front.occluders) == {"C1"}
    frame = SimpleNamespace(index=0, masks={n: m.astype(np.uint8) * 255 for n, m in carved.items()}, images={})
    obs, _ = front.observe(frame)
    assert len(_low(obs.points)) > 0.7 * len(_low(visual_hull(masks, rig, CFG).points))
