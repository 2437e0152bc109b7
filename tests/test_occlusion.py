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


def _walk_masks(n_cameras, n_frames=12, size=(320, 240)):
    """A procedural walk rendered by ``synth`` (true masks, nothing in front of the person)."""
    from hybridtrack.body import BodyDimensions
    from hybridtrack.mocap import procedural
    from hybridtrack.synth import Renderer, SynthConfig, body_scale

    clip = procedural.generate("walk", n_frames, fps=30.0, seed=3, body=BodyDimensions())
    rig = Rig.default(n_cameras, size)
    renderer = Renderer(rig, SynthConfig(noise="none", seed=0, size=size), scale=body_scale(clip.joints))
    return rig, [renderer.render_frame(clip.joints[t], {k: v[t] for k, v in clip.extras.items()}, t).masks
                 for t in range(n_frames)]


def test_no_occluder_is_estimated_on_a_take_without_one(rig):
    """The estimate ``track`` runs by default must be a no-op where nothing hides the person: a
    7-camera walk gives no occluder at all; isolated blocks (the hull's noise) are dropped by
    ``min_blocks`` (measured: without it, 1-2 stray blocks on some of the bench's takes)."""
    walk_rig, frames = _walk_masks(7)
    assert estimate_occluders(frames, walk_rig, CFG) == {}
    # On the cylinder too, whatever the number of frames.
    cyl = {n: m > 0 for n, m in cylinder_masks(rig).items()}
    assert estimate_occluders([cyl] * 8, rig, CFG) == {}
    # A hole of 24 px in one view (a segmentation defect that stays; one 8-px block once the
    # silhouette is grown by tolerance_px): found with
    # min_blocks=1, dropped by the default.
    ys, xs = np.nonzero(cyl["C2"])
    y0, x0 = (int(np.median(ys)) // 8) * 8, (int(np.median(xs)) // 8) * 8
    holed = dict(cyl)
    holed["C2"] = cyl["C2"].copy()
    holed["C2"][y0:y0 + 24, x0:x0 + 24] = False
    assert set(estimate_occluders([holed] * 8, rig, CFG, OcclusionConfig(min_blocks=1))) == {"C2"}
    assert estimate_occluders([holed] * 8, rig, CFG) == {}
    with pytest.raises(InputDataError, match="min_blocks"):
        OcclusionConfig(min_blocks=0)


def _front_end(tmp_path, rig, frames):
    from types import SimpleNamespace

    from hybridtrack.pipeline import FrontEnd

    seq = SimpleNamespace(folder=tmp_path, rig=rig, has_masks=True, camera_names=tuple(rig.names),
                          n_frames=len(frames),
                          read_frame=lambda i, on_error="raise": SimpleNamespace(masks=frames[i], images={}))
    return FrontEnd(seq, hull=CFG)


def test_track_estimates_occluders_unless_told(tmp_path, rig, scene):
    """``occluders_for`` (``track --occluders auto|none|DIR``): the sequence's own masks first,
    else estimated from the take (6 cameras or more), and a message saying which."""
    from hybridtrack.occlusion import occluders_for

    masks, carved, occ = scene
    frames = [{n: m.astype(np.uint8) * 255 for n, m in carved.items()}] * 12
    found, info = occluders_for(_front_end(tmp_path, rig, frames), "auto")
    assert info["source"] == "estimated" and set(found) == {"C1"} and info["frames"] == 12
    assert "C1" in info["message"] and "--occluders none" in info["message"]
    fe = _front_end(tmp_path, rig, frames)
    occluders_for(fe, "auto")
    obs, _ = fe.observe(SimpleFrame(frames[0]))
    assert len(_low(obs.points)) > 0.7 * len(_low(visual_hull(masks, rig, CFG).points))
    # Told nothing is there: the plain hull.
    fe = _front_end(tmp_path, rig, frames)
    assert occluders_for(fe, "none")[0] == {} and fe.occluders == {}
    # Too few cameras for the estimate: skipped, and said so.
    sub = rig.subset(["C1", "C3", "C5", "C7"])
    four = [{n: f[n] for n in sub.names} for f in frames]
    found, info = occluders_for(_front_end(tmp_path, sub, four), "auto")
    assert found == {} and info["source"] == "skipped" and "4 cameras" in info["message"]
    # A folder given, or the sequence's own occluders/: read, not estimated.
    (tmp_path / "occluders").mkdir()
    cv2.imwrite(str(tmp_path / "occluders" / "C1.png"), occ["C1"].astype(np.uint8) * 255)
    found, info = occluders_for(_front_end(tmp_path, rig, frames), "auto")
    assert info["source"] == "sequence" and np.array_equal(found["C1"], occ["C1"])
    found, info = occluders_for(_front_end(tmp_path / "elsewhere", rig, frames), str(tmp_path / "occluders"))
    assert info["source"] == "folder" and set(found) == {"C1"}
    with pytest.raises(SequenceError, match="no such occluder folder"):
        occluders_for(_front_end(tmp_path, rig, frames), str(tmp_path / "missing"))


class SimpleFrame:
    def __init__(self, masks):
        self.index, self.masks, self.images = 0, masks, {}
