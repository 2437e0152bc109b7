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
from hybridtrack.silhouettes import BackgroundModel, SilhouetteConfig, iou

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
