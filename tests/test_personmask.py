"""The colour-model refinement of a mask (GrabCut seeded by the mask and the plate): a false
region that looks like the scene goes, a hole inside the person is filled, bad input is refused."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from hybridtrack.errors import InputDataError
from hybridtrack.personmask import ColourRefineConfig, ColourRefinedBackground, refine_mask

H, W = 240, 160


def _scene(seed=0):
    rng = np.random.default_rng(seed)
    plate = np.clip(cv2.GaussianBlur(rng.normal(120, 30, (H, W, 3)), (0, 0), 3), 0, 255).astype(np.uint8)
    person = np.zeros((H, W), np.uint8)
    cv2.ellipse(person, (80, 120), (28, 80), 0, 0, 360, 255, -1)
    img = plate.copy()
    skin = np.clip(rng.normal([60, 90, 200], 8, (H, W, 3)), 0, 255).astype(np.uint8)  # BGR, reddish
    img[person > 0] = skin[person > 0]
    noisy = np.clip(img.astype(np.int16) + rng.integers(-3, 4, img.shape), 0, 255).astype(np.uint8)
    return plate, noisy, person


def _iou(a, b):
    a, b = a > 0, b > 0
    return np.count_nonzero(a & b) / np.count_nonzero(a | b)


def test_a_false_region_goes_and_a_hole_is_filled():
    plate, img, person = _scene()
    mask = person.copy()
    cv2.rectangle(mask, (100, 60), (140, 110), 255, -1)  # flicker beside the person, the scene's colour
    cv2.circle(mask, (80, 150), 10, 0, -1)               # a hole: the person's colour missed
    assert _iou(mask, person) < 0.85
    out = refine_mask(img, mask, plate)
    assert out.shape == mask.shape and out.dtype == np.uint8
    assert _iou(out, person) > 0.95
    hole = np.zeros_like(mask)
    cv2.circle(hole, (80, 150), 8, 255, -1)
    assert np.mean(out[hole > 0] > 0) > 0.9
    # Without a plate the false region's inside is "sure person" (the mask eroded): only its
    # edges and the hole can move, and nothing gets worse.
    assert _iou(refine_mask(img, mask), person) >= _iou(mask, person)


def test_masks_at_another_resolution_and_the_wrapper():
    plate, img, person = _scene(1)
    small = cv2.resize(person, (W // 2, H // 2), interpolation=cv2.INTER_NEAREST)
    out = refine_mask(img, small, plate, ColourRefineConfig(height=120))
    assert out.shape == small.shape and _iou(out, small) > 0.9

    class Fixed:
        names = ("C1",)

        def segment_one(self, name, image):
            return person

    wrapped = ColourRefinedBackground(Fixed(), {"C1": plate})
    assert _iou(wrapped.segment({"C1": img})["C1"], person) > 0.95
    # An empty mask comes back unchanged.
    assert not refine_mask(img, np.zeros_like(person), plate).any()


def test_bad_input_is_refused():
    plate, img, person = _scene()
    with pytest.raises(InputDataError, match="BGR uint8"):
        refine_mask(img.astype(np.float32), person)
    with pytest.raises(InputDataError, match="plate of shape"):
        refine_mask(img, person, plate[:10])
    with pytest.raises(InputDataError, match="height"):
        ColourRefineConfig(height=4)
