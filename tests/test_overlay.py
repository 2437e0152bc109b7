"""The model drawn into the cameras: silhouettes, IoU, the mask store, overlay videos."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from hybridtrack.body import BodyDimensions, rest_pose
from hybridtrack.cameras import Rig
from hybridtrack.errors import InputDataError
from hybridtrack.geometry import sample_surface
from hybridtrack.overlay import MaskStore, draw_overlay, iou, iou_summary, model_silhouette


def test_iou():
    a = np.zeros((10, 10), np.uint8)
    b = a.copy()
    a[:, :5] = 255
    b[:, 2:7] = 1
    assert iou(a, b) == pytest.approx(30 / 70)
    assert iou(a, a) == 1.0
    assert np.isnan(iou(np.zeros((3, 3)), np.zeros((3, 3))))
    with pytest.raises(InputDataError):
        iou(a, np.zeros((3, 3)))


def test_model_silhouette_covers_its_own_surface_and_nothing_far():
    body = BodyDimensions()
    pose = rest_pose()
    pose[6] = 0.8  # right arm forward
    pose[15] = -0.5  # a hip bent
    rng = np.random.default_rng(7)
    surface = sample_surface(pose, 12000, body, rng=rng, visible_only=False).points
    for cam in Rig.default(4, (320, 240)):
        sil = model_silhouette(pose, cam, body)
        assert sil.shape == (240, 320) and sil.dtype == np.uint8
        uv = np.round(cam.project(surface)).astype(int)
        ok = (uv[:, 0] >= 0) & (uv[:, 0] < 320) & (uv[:, 1] >= 0) & (uv[:, 1] < 240)
        inside = sil[uv[ok, 1], uv[ok, 0]] > 0
        assert inside.mean() > 0.99, cam.name  # every surface point falls in the silhouette
        # and no bigger than the surface's own footprint (its samples, closed and grown by 2 px)
        foot = np.zeros_like(sil)
        foot[uv[ok, 1], uv[ok, 0]] = 255
        foot = cv2.dilate(cv2.morphologyEx(foot, cv2.MORPH_CLOSE, np.ones((5, 5), np.uint8)), np.ones((5, 5), np.uint8))
        assert np.mean(foot[sil > 0] > 0) > 0.97, cam.name
    assert not model_silhouette(np.full(25, np.nan), cam, body).any()


def test_mask_store_round_trip_and_summary():
    store = MaskStore(max_height=60)
    m = np.zeros((120, 160), np.uint8)
    m[30:90, 40:100] = 255
    store.put(3, "C1", m)
    got = store.get(3, "C1")
    assert got.shape == (60, 80) and store.scale("C1") == 0.5
    assert iou(got, cv2.resize(m, (80, 60), interpolation=cv2.INTER_NEAREST)) == 1.0
    assert store.get(4, "C1") is None and (3, "C1") in store
    s = iou_summary({"C1": [0.9, None, 0.5, 0.75]})["C1"]
    assert s["mean"] == pytest.approx(0.7166, abs=1e-3) and s["min"] == 0.5 and s["frames"] == 3
    assert s["fraction_at_least_0.7"] == 0.5
    img = draw_overlay(np.zeros((120, 160, 3), np.uint8), m, m, "C1")
    assert img.shape == (120, 160, 3) and img[60, 70, 1] > 0  # the model tinted green
