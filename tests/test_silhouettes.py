"""Silhouettes from background subtraction on simple synthetic frames with known true masks.

A frame: a textured background (smooth colour field, stripes, fixed grain), a shaded person-like
blob (head, torso, legs, an arm with a gap), the blob's cast shadow on the floor (60% brightness)
and per-frame sensor noise (sigma = 3 grey levels). The background frames are the same scene,
empty, with their own sensor noise.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from hybridtrack.cameras import Rig
from hybridtrack.errors import InputDataError, SequenceError
from hybridtrack.silhouettes import BackgroundModel, SilhouetteConfig, clean_mask, iou, masks_from_images

H, W = 480, 640
SEED = 11
NOISE = 3.0


def _background(rng) -> np.ndarray:
    base = rng.uniform(40, 200, size=(H // 16 + 1, W // 16 + 1, 3)).astype(np.float32)
    img = cv2.resize(base, (W, H), interpolation=cv2.INTER_CUBIC)
    yy, xx = np.mgrid[:H, :W]
    img += (25 * np.sin(xx / 7.0) * (np.sin(yy / 23.0) > 0))[..., None]
    img += rng.normal(0, 6, size=img.shape).astype(np.float32)
    return np.clip(img, 0, 255)


def _person_mask(cx: int, cy: int) -> np.ndarray:
    m = np.zeros((H, W), np.uint8)
    cv2.ellipse(m, (cx, cy - 40), (40, 100), 0, 0, 360, 255, -1)  # torso
    cv2.circle(m, (cx, cy - 170), 28, 255, -1)  # head
    cv2.ellipse(m, (cx - 25, cy + 110), (16, 80), 5, 0, 360, 255, -1)  # legs
    cv2.ellipse(m, (cx + 25, cy + 110), (16, 80), -5, 0, 360, 255, -1)
    cv2.ellipse(m, (cx - 68, cy - 40), (12, 80), -15, 0, 360, 255, -1)  # arm, a gap from the torso
    return m


def _shadow_mask(person: np.ndarray) -> np.ndarray:
    ys, xs = np.nonzero(person)
    sh = np.zeros((H, W), np.uint8)
    cv2.ellipse(sh, (int(xs.mean()) + 70, int(ys.max()) - 5), (120, 30), 0, 0, 360, 255, -1)
    return (sh > 0) & (person == 0)


def _frame(rng, bg, person, shadow=True, colour=(60, 90, 170)) -> np.ndarray:
    img = bg.copy()
    if shadow:
        img[_shadow_mask(person)] *= 0.6
    xx = np.arange(W, dtype=np.float32)[None, :]
    xc = np.nonzero(person)[1].mean()
    shade = 0.55 + 0.45 * np.cos(np.clip((xx - xc) / 70.0, -1.5, 1.5))  # lit from the front
    cloth = np.array(colour, np.float32) * np.repeat(shade, H, axis=0)[..., None]
    cloth += rng.normal(0, 8, size=cloth.shape).astype(np.float32)  # fabric texture
    img[person > 0] = cloth[person > 0]
    img += rng.normal(0, NOISE, size=img.shape).astype(np.float32)
    return np.clip(img, 0, 255).astype(np.uint8)


@pytest.fixture(scope="module")
def scene():
    rng = np.random.default_rng(SEED)
    bg = _background(rng)
    backgrounds = [np.clip(bg + rng.normal(0, NOISE, bg.shape), 0, 255).astype(np.uint8) for _ in range(20)]
    truths = [_person_mask(260 + 25 * k, 230 + 5 * k) for k in range(4)]
    frames = [_frame(rng, bg, m) for m in truths]
    return backgrounds, frames, truths


@pytest.mark.parametrize("config", [SilhouetteConfig(), SilhouetteConfig(method="knn"), SilhouetteConfig(scale=1.0),
                                    SilhouetteConfig(scale=1.0, close_px=7), SilhouetteConfig(refine_boundary=False)],
                         ids=["mog2-half-resolution", "knn", "mog2-full-resolution", "mog2-full-resolution-closing",
                              "mog2-half-resolution-unrefined"])
def test_silhouettes_match_true_masks(config, scene):
    backgrounds, frames, truths = scene
    model = BackgroundModel(config).fit(["cam"], {"cam": backgrounds})
    for img, truth in zip(frames, truths):
        mask = model.segment({"cam": img})["cam"]
        assert mask.dtype == np.uint8 and mask.shape == (H, W) and set(np.unique(mask)) <= {0, 255}
        assert iou(mask, truth) >= 0.95, (config, iou(mask, truth))
        # the cast shadow is background
        shadow = _shadow_mask(truth)
        assert np.count_nonzero(mask[shadow]) < 0.05 * shadow.sum()


def test_boundary_refinement_recovers_full_resolution(scene):
    backgrounds, frames, truths = scene
    coarse = BackgroundModel(SilhouetteConfig(refine_boundary=False)).fit(["cam"], {"cam": backgrounds})
    refined = BackgroundModel(SilhouetteConfig()).fit(["cam"], {"cam": backgrounds})
    for img, truth in zip(frames, truths):
        a = iou(coarse.segment({"cam": img})["cam"], truth)
        b = iou(refined.segment({"cam": img})["cam"], truth)
        assert b > a + 0.01 and b > 0.98, (a, b)


def test_shadow_suppression_matters(scene):
    backgrounds, frames, truths = scene
    model = BackgroundModel(SilhouetteConfig(shadows=False)).fit(["cam"], {"cam": backgrounds})
    mask = model.segment({"cam": frames[0]})["cam"]
    shadow = _shadow_mask(truths[0])
    assert np.count_nonzero(mask[shadow]) > 0.5 * shadow.sum()


def test_person_is_never_learned_into_the_background(scene):
    backgrounds, frames, truths = scene
    model = BackgroundModel.fit(["cam"], {"cam": backgrounds}, SilhouetteConfig(history=20))
    first = model.segment({"cam": frames[0]})["cam"]
    for _ in range(60):
        last = model.segment({"cam": frames[0]})["cam"]
    np.testing.assert_array_equal(first, last)


def test_clean_mask_fills_small_holes_keeps_person_components():
    m = np.zeros((H, W), np.uint8)
    cv2.rectangle(m, (100, 100), (300, 400), 255, -1)
    m[200:210, 200:210] = 0  # small hole: filled
    m[300:360, 150:250] = 0  # big hole (between arm and torso): kept
    cv2.rectangle(m, (320, 100), (340, 300), 255, -1)  # a limb cut off, 4221 px
    m[450:455, 500:505] = 255  # a speck
    cfg = SilhouetteConfig(open_px=0, close_px=0)
    out = clean_mask(m, cfg)
    assert out[205, 205] == 255 and out[330, 200] == 0
    assert out[200, 330] == 255 and out[452, 502] == 0
    largest = clean_mask(m, SilhouetteConfig(open_px=0, close_px=0, keep="largest"))
    assert largest[200, 330] == 0 and largest[150, 150] == 255
    opened = clean_mask(m, SilhouetteConfig(open_px=7, close_px=0, min_component_area_px=0, keep="all"))
    assert opened[452, 502] == 0  # the opening removes specks


def test_given_masks_are_normalised():
    m = np.zeros((4, 5), np.uint16)
    m[1, 2] = 7
    out = masks_from_images({"a": m, "b": np.stack([m, m, m], axis=2).astype(bool)})
    assert out["a"].dtype == np.uint8 and out["a"][1, 2] == 255 and out["a"].sum() == 255
    assert out["b"][1, 2] == 255


def test_bad_inputs_are_errors(scene):
    backgrounds, frames, _ = scene
    rig = Rig.default(n_cameras=2)
    with pytest.raises(SequenceError, match="C2"):
        BackgroundModel().fit(rig, {"C1": backgrounds})
    with pytest.raises(SequenceError, match="different sizes"):
        BackgroundModel().fit(["a"], {"a": [backgrounds[0], backgrounds[1][:100]]})
    model = BackgroundModel().fit(["a"], {"a": backgrounds[:3]})
    with pytest.raises(InputDataError, match="'b'"):
        model.segment({"b": frames[0]})
    with pytest.raises(SequenceError, match="shape"):
        model.segment({"a": frames[0][:-2]})
    with pytest.raises(InputDataError, match="uint8"):
        model.segment({"a": frames[0].astype(np.float32)})
    with pytest.raises(InputDataError, match="before fit"):
        BackgroundModel().segment({"a": frames[0]})
    with pytest.raises(InputDataError, match="method"):
        SilhouetteConfig(method="median")


def test_grey_images():
    """Single-channel cameras (HumanEva has four): a dim scene, a light-grey person."""
    rng = np.random.default_rng(SEED + 1)
    bg = 0.6 * _background(rng)
    grey = lambda img: cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)  # noqa: E731
    backgrounds = [grey(np.clip(bg + rng.normal(0, NOISE, bg.shape), 0, 255).astype(np.uint8)) for _ in range(20)]
    truth = _person_mask(300, 240)
    frame = grey(_frame(rng, bg, truth, colour=(200, 200, 200)))
    for cfg in (SilhouetteConfig(scale=1.0), SilhouetteConfig()):
        mask = BackgroundModel(cfg).fit(["cam"], {"cam": backgrounds}).segment({"cam": frame})["cam"]
        assert iou(mask, truth) >= 0.95, (cfg.scale, iou(mask, truth))


def test_sequence_masks_bypass_subtraction_else_model(tmp_path, scene):
    from hybridtrack.sequence import Sequence
    from hybridtrack.silhouettes import frame_silhouettes

    backgrounds, frames, truths = scene
    rig = Rig.default(n_cameras=2, size=(W, H))
    rig.save(tmp_path)
    for name in rig.names:
        for sub, items in (("images", frames[:2]), ("background", backgrounds[:5]), ("masks", truths[:2])):
            d = tmp_path / sub / name
            d.mkdir(parents=True)
            for k, img in enumerate(items):
                cv2.imwrite(str(d / f"{k:06d}.png"), img)
    seq = Sequence.open(tmp_path)
    model = BackgroundModel.from_sequence(seq)
    frame = seq.read_frame(1)
    given = frame_silhouettes(frame, model)
    np.testing.assert_array_equal(given["C2"], truths[1])
    frame.masks = None
    assert iou(frame_silhouettes(frame, model)["C2"], truths[1]) >= 0.95
    with pytest.raises(InputDataError, match="no precomputed masks"):
        frame_silhouettes(frame)


def test_mixed_boundary_pixels_go_to_the_side_that_covers_most(scene):
    """An antialiased person (rendered at 4x and averaged down): boundary pixels mix colours."""
    backgrounds, _, _ = scene
    rng = np.random.default_rng(SEED + 2)
    bg = backgrounds[0].astype(np.float32)
    big = np.zeros((4 * H, 4 * W), np.uint8)
    cv2.ellipse(big, (4 * 320, 4 * 220), (4 * 45, 4 * 150), 10, 0, 360, 255, -1)
    cover = cv2.resize(big.astype(np.float32) / 255.0, (W, H), interpolation=cv2.INTER_AREA)
    truth = cover >= 0.5
    person = np.array([40, 60, 200], np.float32)
    img = bg * (1 - cover[..., None]) + person * cover[..., None] + rng.normal(0, NOISE, bg.shape).astype(np.float32)
    img = np.clip(img, 0, 255).astype(np.uint8)
    ious = {}
    for mixed in (False, True):
        model = BackgroundModel(SilhouetteConfig(mixed_pixels=mixed)).fit(["cam"], {"cam": backgrounds})
        ious[mixed] = iou(model.segment({"cam": img})["cam"], truth)
    assert ious[True] >= 0.98 and ious[True] > ious[False] + 0.005, ious
