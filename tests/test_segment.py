"""The Rust core's MOG2 (rust/src/segment/mog2.rs, the default backend) against OpenCV's, the
reference: the same raw subtractor output (0 / 127 / 255) learned from the same background
frames, and the same silhouettes through the whole chain, on the synthetic scene of
test_silhouettes.py and on grey images. (Ported from the earlier branch `speed`.)"""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from hybridtrack import _core
from hybridtrack._segment import RustMog2
from hybridtrack.errors import InputDataError
from hybridtrack.silhouettes import BackgroundModel, SilhouetteConfig, _packed, iou

from test_silhouettes import H, NOISE, SEED, W, _background, _frame, _person_mask


@pytest.fixture(scope="module")
def scene():
    rng = np.random.default_rng(SEED + 5)
    bg = _background(rng)
    backgrounds = [np.clip(bg + rng.normal(0, NOISE, bg.shape), 0, 255).astype(np.uint8) for _ in range(12)]
    frames = [_frame(rng, bg, _person_mask(250 + 40 * k, 235)) for k in range(3)]
    return backgrounds, frames


def _pair(n_mixtures=3, var_threshold=9.0, shadows=True, history=200):
    cv = cv2.createBackgroundSubtractorMOG2(history=history, varThreshold=var_threshold, detectShadows=shadows)
    cv.setNMixtures(n_mixtures)
    if shadows:
        cv.setShadowThreshold(0.5)
        cv.setShadowValue(127)
    return cv, RustMog2(n_mixtures, history, var_threshold, shadows, 0.5)


@pytest.mark.parametrize("n_mixtures,var_threshold,shadows", [(3, 9.0, True), (5, 16.0, True), (2, 9.0, False)])
def test_raw_masks_match_opencv(scene, n_mixtures, var_threshold, shadows):
    backgrounds, frames = scene
    cv, rs = _pair(n_mixtures, var_threshold, shadows)
    half = [cv2.resize(f, (W // 2, H // 2), interpolation=cv2.INTER_AREA) for f in backgrounds]
    for _ in range(3):  # the learning (automatic rate) must agree frame by frame
        for f in half:
            a, b = cv.apply(f, learningRate=-1), rs.apply(f, learningRate=-1)
            assert np.mean(a != b) < 1e-3
    for img in frames:
        x = cv2.resize(img, (W // 2, H // 2), interpolation=cv2.INTER_AREA)
        a, b = cv.apply(x, learningRate=0), rs.apply(x, learningRate=0)
        assert set(np.unique(b)) <= {0, 127, 255}
        assert np.mean(a != b) < 1e-3, np.mean(a != b)
        assert iou(a == 255, b == 255) > 0.999


def test_silhouettes_match_the_opencv_backend(scene):
    backgrounds, frames = scene
    ref = BackgroundModel(SilhouetteConfig(backend="opencv")).fit(["cam"], {"cam": backgrounds})
    new = BackgroundModel(SilhouetteConfig(backend="rust")).fit(["cam"], {"cam": backgrounds})
    for img in frames:
        a, b = ref.segment_one("cam", img), new.segment_one("cam", img)
        assert iou(a, b) > 0.999 and np.mean(a != b) < 1e-4
    assert SilhouetteConfig().backend == "rust"


def test_grey_images_match_opencv():
    rng = np.random.default_rng(SEED + 6)
    bg = cv2.cvtColor(_background(rng).astype(np.uint8), cv2.COLOR_BGR2GRAY)
    cv, rs = _pair()
    for _ in range(10):
        f = np.clip(bg + rng.normal(0, NOISE, bg.shape), 0, 255).astype(np.uint8)
        cv.apply(f, learningRate=-1)
        rs.apply(f, learningRate=-1)
    img = bg.copy()
    img[100:300, 200:320] = 220
    a, b = cv.apply(img, learningRate=0), rs.apply(img, learningRate=0)
    assert b.shape == (H, W) and np.mean(a != b) < 1e-3


def test_bad_input_is_an_input_error():
    m = _core.Mog2(4, 5, 3)
    with pytest.raises(InputDataError, match="MOG2 image"):
        m.classify(np.zeros((4, 6, 3), np.uint8))
    with pytest.raises(InputDataError, match="MOG2 image"):
        m.learn(np.zeros((4, 5, 3), np.uint8)[:, ::-1])
    with pytest.raises(InputDataError, match="n_mixtures"):
        _core.Mog2(4, 5, 3, n_mixtures=0)
    with pytest.raises(InputDataError, match="backend"):
        SilhouetteConfig(backend="cuda")


@pytest.mark.parametrize("band_px,shadows,mixed_pixels", [(1, True, True), (2, False, True), (1, True, False)])
def test_boundary_refinement_matches_the_numpy_reference(scene, band_px, shadows, mixed_pixels):
    backgrounds, frames = scene
    model = BackgroundModel(SilhouetteConfig(band_px=band_px, shadows=shadows, mixed_pixels=mixed_pixels)).fit(["cam"], {"cam": backgrounds})
    mean, var = model.full_res_["cam"]
    changed = 0
    for img in frames:
        # A coarse mask (the upsampled one is already close): the person's box, a few pixels wide.
        for mask in (model.segment_one("cam", img), cv2.dilate(model.segment_one("cam", img), np.ones((7, 7), np.uint8))):
            a, b = model._refine_numpy(mask, img, mean, var), model._refine(mask, img, mean, var)
            assert a.dtype == b.dtype == np.uint8 and a.shape == b.shape
            assert np.array_equal(a, b)
            changed += int(np.sum(a != mask))
    assert changed > 0   # the refinement did decide pixels again
    grey = [cv2.cvtColor(f, cv2.COLOR_BGR2GRAY) for f in backgrounds]
    model = BackgroundModel(SilhouetteConfig(band_px=band_px)).fit(["cam"], {"cam": grey})
    img = cv2.cvtColor(frames[0], cv2.COLOR_BGR2GRAY)
    mask = cv2.dilate(model.segment_one("cam", img), np.ones((5, 5), np.uint8))
    assert np.array_equal(model._refine_numpy(mask, img, *model.full_res_["cam"]), model._refine(mask, img, *model.full_res_["cam"]))
    empty = np.zeros_like(mask)
    assert np.array_equal(model._refine(empty, img, *model.full_res_["cam"]), empty)


def test_boundary_refinement_bad_shapes_are_input_errors():
    mean, var = np.zeros((4, 5, 3), np.float32), np.full((4, 5), 4.0, np.float32)
    with pytest.raises(InputDataError, match="boundary mask"):
        _core.refine_boundary(np.zeros((4, 6), np.uint8), np.zeros((4, 5, 3), np.uint8), mean, var, 1, 9.0, True, 0.5, True, 4.0)
    with pytest.raises(InputDataError, match="background mean"):
        _core.refine_boundary(np.zeros((4, 5), np.uint8), np.zeros((4, 5, 1), np.uint8), mean, var, 1, 9.0, True, 0.5, True, 4.0)


def test_halving_is_opencvs_area_resize():
    # The core's 2 x 2 means (Mog2.foreground(halve=True)) against cv2.resize INTER_AREA to half,
    # through a model whose first mode explains nothing (every pixel takes the full test) and
    # one learned from the image itself: the same masks as classify on OpenCV's half image.
    rng = np.random.default_rng(SEED + 7)
    for shape in [(48, 64, 3), (30, 98, 3), (40, 36)]:
        img = rng.integers(0, 256, size=shape, dtype=np.uint8)
        half = cv2.resize(img, (shape[1] // 2, shape[0] // 2), interpolation=cv2.INTER_AREA)
        for bg in (rng.integers(0, 256, size=half.shape, dtype=np.uint8), half):
            model = RustMog2(3, 200, 9.0, True, 0.5)
            for _ in range(5):
                model.apply(bg, learningRate=-1)
            labels = model.apply(half, learningRate=0)
            want = np.where(labels == 255, 255, 0).astype(np.uint8)
            got = model.foreground(img, halve=True)
            assert got.dtype == np.uint8 and np.array_equal(got, want)
            assert np.array_equal(model.foreground(half), want)
    with pytest.raises(InputDataError, match="MOG2 image"):
        model.foreground(img[:-2], halve=True)
    with pytest.raises(InputDataError, match="before any background"):
        RustMog2(3, 200, 9.0, True, 0.5).foreground(img)


def test_upsampled_refinement_is_opencvs_linear_resize_then_the_refinement(scene):
    # Repeating each half-resolution pixel over its 2 x 2 block is cv2.resize INTER_LINEAR
    # thresholded at 127, for 0/255 masks: random masks (every neighbourhood occurs), with the
    # band's refinement on top, and the empty mask.
    backgrounds, frames = scene
    model = BackgroundModel(SilhouetteConfig()).fit(["cam"], {"cam": backgrounds})
    mean, var = model.full_res_["cam"]
    c = model.config
    rng = np.random.default_rng(SEED + 8)
    for half in (np.where(rng.random((H // 2, W // 2)) < 0.5, 255, 0).astype(np.uint8), np.zeros((H // 2, W // 2), np.uint8)):
        up = cv2.threshold(cv2.resize(half, (W, H), interpolation=cv2.INTER_LINEAR), 127, 255, cv2.THRESH_BINARY)[1]
        assert np.array_equal(np.repeat(np.repeat(half, 2, axis=0), 2, axis=1), up)
        args = (c.band_px, c.var_threshold, c.shadows, c.shadow_threshold, c.mixed_pixels, 4.0)
        packed = _packed(mean, var)   # the fitted planes: one (h, w, 4) array, variance last
        assert packed is not None and packed.shape == (H, W, 4)
        a = _core.refine_boundary(up, frames[0], np.ascontiguousarray(mean), np.ascontiguousarray(var), *args)
        b = _core.refine_boundary(half, frames[0], packed, None, *args, True)
        assert np.array_equal(a, b)
        assert np.array_equal(a, _core.refine_boundary(up, frames[0], packed, None, *args))
    with pytest.raises(InputDataError, match="boundary mask"):
        _core.refine_boundary(half[:-1], frames[0], packed, None, *args, True)
    with pytest.raises(InputDataError, match="background mean"):
        _core.refine_boundary(up, frames[0], np.ascontiguousarray(mean), None, *args)


@pytest.mark.parametrize("config", [SilhouetteConfig(), SilhouetteConfig(shadows=False, band_px=2),
                                    SilhouetteConfig(refine_boundary=False), SilhouetteConfig(mixed_pixels=False)],
                         ids=["default", "no-shadows-band-2", "unrefined", "no-mixed-pixels"])
def test_the_fused_chain_is_the_step_by_step_chain(scene, config):
    # segment_one's fused path (the core halves, tests and refines from the half-resolution
    # mask) against _segment_chain (OpenCV's resizes and thresholds between the stages): the
    # same bytes, colour and grey, and an odd-sized image takes the step-by-step chain.
    backgrounds, frames = scene
    model = BackgroundModel(config).fit(["cam"], {"cam": backgrounds})
    for img in frames:
        a = model.segment_one("cam", img)
        assert np.array_equal(a, model._segment_chain("cam", img)) and a.any()
    grey = BackgroundModel(config).fit(["cam"], {"cam": [cv2.cvtColor(f, cv2.COLOR_BGR2GRAY) for f in backgrounds]})
    img = cv2.cvtColor(frames[1], cv2.COLOR_BGR2GRAY)
    assert np.array_equal(grey.segment_one("cam", img), grey._segment_chain("cam", img))
    odd = BackgroundModel(config).fit(["cam"], {"cam": [f[:-1, :-1] for f in backgrounds]})
    assert np.array_equal(odd.segment_one("cam", frames[0][:-1, :-1]), odd._segment_chain("cam", frames[0][:-1, :-1]))
