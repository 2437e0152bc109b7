"""The background estimated from the take itself (no empty-scene frames): the plate of a rendered
scene recovered, the bystander kept in the background, too-short takes refused."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from hybridtrack.background import (BackgroundEstimateConfig, BackgroundEstimateError, estimate_camera, fit_from_take,
                                    plate_median,
                                    plate_mode)
from hybridtrack.cameras import Rig
from hybridtrack.errors import HybridTrackError, InputDataError
from hybridtrack.mocap import procedural
from hybridtrack.silhouettes import SilhouetteConfig
from hybridtrack.synth import Renderer, SynthConfig

SEED = 20261215
SIZE = (160, 120)
N = 60


@pytest.fixture(scope="module")
def renderer():
    return Renderer(Rig.default(3, SIZE), SynthConfig(size=SIZE, seed=1))


def _frames(renderer, kind):
    clip = procedural.generate(kind, N, fps=30.0, seed=3)
    return clip, [renderer.render_frame(clip.joints[i], None, i) for i in range(N)]


@pytest.fixture(scope="module")
def walk(renderer):
    return _frames(renderer, "walk")


@pytest.fixture(scope="module")
def box(renderer):
    return _frames(renderer, "box")


def _truth(renderer, k):
    """The renderer's empty scene of camera k as BGR float (what its noise-free frames show)."""
    return cv2.cvtColor(np.clip(renderer.backgrounds[k] + 0.5, 0, 255).astype(np.uint8), cv2.COLOR_RGB2BGR).astype(np.float32)


def _errors(renderer, frames, method):
    out = []
    for k, name in enumerate(renderer.names):
        cb = estimate_camera(name, lambda i, n: frames[i].images[n], N, BackgroundEstimateConfig(method=method))
        err = np.abs(cb.plate - _truth(renderer, k)).mean(axis=2)
        cover = np.mean([f.masks[name] for f in frames], axis=0)
        out.append((err, cover))
    return out


def test_plate_recovered_when_the_person_walks_through(renderer, walk):
    # Noise "default": sensor sigma 4 grey levels, a shadow, JPEG-free. Errors in grey levels
    # (mean over the channels). Measured: 0.9-1.4 over the image, 1.3-4.6 on the pixels the person
    # covered in some but at most half of the 60 frames.
    _, frames = walk
    for err, cover in _errors(renderer, frames, "mode"):
        passed = (cover > 0) & (cover <= 0.5)
        assert passed.sum() > 1000
        assert err.mean() < 2.0
        assert err[passed].mean() < 6.0


def test_plate_recovered_when_the_person_stays_near_one_place(renderer, box):
    # Boxing on the spot: 1.4-1.9 % of each image is never uncovered (no take can show it) and the
    # shadow under the feet stays put (it is the background's, for the subtraction). Measured: mean
    # error 3.3-4.0 over the image; on the pixels uncovered at least half the time 13-26.
    _, frames = box
    for err, cover in _errors(renderer, frames, "mode"):
        assert 0.0 < np.mean(cover == 1.0) < 0.03
        assert err.mean() < 5.0
        # Where the person never goes, the scene itself, but for the shadow around the feet
        # (measured: 1.9 % of those pixels off by more than 20).
        assert np.mean(err[cover == 0] > 20) < 0.03


def test_mode_keeps_a_value_present_in_a_minority_of_frames():
    # A pixel that shows the scene (100) in 30 % of the frames and a spread of person values in the
    # rest: the median gives a person value, the mode the scene.
    rng = np.random.default_rng(SEED)
    K = 40
    stack = np.empty((K, 8, 8, 3), np.uint8)
    scene = np.full((8, 8, 3), 100, np.uint8)
    for t in range(K):
        stack[t] = scene if t % 10 < 3 else rng.integers(140, 255, (8, 8, 3), dtype=np.uint8)
    plate, support = plate_mode(stack, 2.5)
    np.testing.assert_allclose(plate, 100.0)
    np.testing.assert_allclose(support, 12 / K)
    assert np.all(np.abs(plate_median(stack) - 100) > 30)


def test_bystander_stays_background(renderer, walk):
    # A second figure standing still, composited behind the walking person in every frame.
    clip, frames = walk
    still = renderer.render_frame(clip.joints[0] + np.array([900.0, 900.0, 0.0]), None, 0)
    images = []
    for f in frames:
        view = {}
        for name in renderer.names:
            by = still.masks[name] & ~f.masks[name]
            img = f.images[name].copy()
            img[by] = still.images[name][by]
            view[name] = img
        images.append(view)
    shown = [n for n in renderer.names if still.masks[n].sum() > 200]
    assert shown, "the bystander must be in view"
    model, est = fit_from_take(renderer.names, lambda i, name: images[i][name], N, SilhouetteConfig())
    assert est.n_frames == N
    ious = {n: [] for n in shown}
    for t in (10, 30, 50):
        masks = model.segment(images[t])
        for n in shown:
            person = frames[t].masks[n]
            by = still.masks[n] & ~person
            m = masks[n] > 0
            assert np.mean(m[by]) < 0.05, (t, n)  # the bystander is not foreground
            ious[n].append(np.count_nonzero(m & person) / max(1, np.count_nonzero(m | person)))
    # The person is (measured at 160 x 120: mean IoU 0.68-0.84 over the views; the renderer's
    # own empty-scene frames give 0.76-0.84 here).
    for n in shown:
        assert np.mean(ious[n]) > 0.5, (n, ious[n])


def test_too_short_a_take_is_refused():
    with pytest.raises(BackgroundEstimateError, match="camera 'C1'.*3 frames") as info:
        estimate_camera("C1", lambda i, n: np.zeros((20, 20, 3), np.uint8), 3)
    assert isinstance(info.value, HybridTrackError)
    with pytest.raises(InputDataError, match="method"):
        BackgroundEstimateConfig(method="mean")


@pytest.fixture(scope="module")
def no_plate_sequence(tmp_path_factory):
    """A rendered walk with no background/ frames: 3 cameras, 320 x 240, 40 frames."""
    from hybridtrack.synth import render_sequence

    clip = procedural.generate("walk", 40, fps=30.0, seed=5)
    out = render_sequence(clip, tmp_path_factory.mktemp("seq") / "seq", rig=Rig.default(3, (320, 240)),
                          config=SynthConfig(size=(320, 240), seed=2, n_background=0))
    assert not any((out / "background").rglob("*.jpg"))  # only empty camera folders
    return out


def test_a_sequence_without_background_tracks(no_plate_sequence, tmp_path, capsys):
    import json

    from hybridtrack.api import track_sequence
    from hybridtrack.prior import VQPCAPrior

    train = procedural.generate("walk", 120, fps=30.0, seed=6)
    prior = VQPCAPrior(n_regions=8, n_dims=3, random_state=0).fit(train.poses)
    # The background from all 40 frames (a walk of 16 frames leaves the person in the plate
    # wherever he spent most of them); the first 16 frames tracked.
    summary = track_sequence(no_plate_sequence, prior, tmp_path / "out", threads=1, stop=16, echo=print)
    said = capsys.readouterr().out
    assert "background was estimated" in said and "40 of its 40 frames" in said
    assert summary["complete"] and summary["frames_done"] == 16
    assert summary["background"]["estimated"] and summary["background"]["frames"] == 40
    assert json.loads((tmp_path / "out" / "summary.json").read_text())["background"]["frames"] == 40
    # The model's silhouette against the masks, per camera per frame.
    ious = summary["model_iou"]["per_frame"]
    assert sorted(ious) == ["C1", "C2", "C3"] and all(len(v) == 16 for v in ious.values())
    # Measured: mean IoU 0.58-0.70 per camera, joint error 40 mm (32 mm and IoU 0.78-0.83 with
    # the renderer's empty-scene frames).
    assert np.nanmean([x for v in ious.values() for x in v if x is not None]) > 0.5
    assert summary["metrics"]["mpjpe_mm"] < 60.0


def test_a_take_too_short_for_its_background_is_a_clear_error(tmp_path):
    from hybridtrack.api import track_sequence
    from hybridtrack.prior import VQPCAPrior
    from hybridtrack.synth import render_sequence

    clip = procedural.generate("walk", 3, fps=30.0, seed=5)
    seq = render_sequence(clip, tmp_path / "short", rig=Rig.default(3, (96, 72)),
                          config=SynthConfig(size=(96, 72), seed=2, n_background=0))
    prior = VQPCAPrior(n_regions=2, n_dims=2, random_state=0).fit(procedural.generate("walk", 40, seed=1).poses)
    with pytest.raises(BackgroundEstimateError, match=r"short.*no background/ and only 3 frames"):
        track_sequence(seq, prior, tmp_path / "out")


def test_known_person_regions_remove_the_ghost_of_a_person_who_stays(renderer, box):
    # Boxing on the spot: where the person covers a pixel in 50-90 % of the frames, the densest
    # value is his (a ghost in the plate). Given where he is (here the renderer's masks, dilated
    # by a pixel; on real footage the first track's model), the vote uses only the frames that
    # show the scene. Measured (30 frames sampled): mean error there 48-81 grey levels without,
    # 9-24 with; over the image 3.3-4.0 without, 1.6-1.9 with.
    from hybridtrack.background import estimate_frames

    _, frames = box
    c = BackgroundEstimateConfig(max_frames=30)
    kernel = np.ones((3, 3), np.uint8)

    def read(i, name):
        return frames[i].images[name]

    without = estimate_frames(renderer.names, read, N, c)
    given = estimate_frames(renderer.names, read, N, c,
                            exclude=lambda i, n: cv2.dilate(frames[i].masks[n].astype(np.uint8) * 255, kernel))
    for k, name in enumerate(renderer.names):
        cover = np.mean([f.masks[name] for f in frames], axis=0)
        ghost = (cover > 0.5) & (cover < 0.9)
        assert ghost.sum() > 100
        e0 = np.abs(without.cameras[name].plate - _truth(renderer, k)).mean(axis=2)
        e1 = np.abs(given.cameras[name].plate - _truth(renderer, k)).mean(axis=2)
        assert e0[ghost].mean() > 30.0, name
        assert e1[ghost].mean() < 0.5 * e0[ghost].mean() and e1[ghost].mean() < 30.0, name
        assert e1.mean() < e0.mean() and e1.mean() < 2.5, name


def test_person_regions_from_a_track_cover_the_model(renderer, walk):
    from hybridtrack.background import person_regions_from_track
    from hybridtrack.overlay import model_silhouette

    clip, _ = walk
    rig = Rig.default(3, SIZE)
    track = {"frames": np.arange(5), "pose": np.vstack([clip.poses[:4], np.full((1, clip.poses.shape[1]), np.nan)])}
    exclude = person_regions_from_track(track, rig, clip.body, margin=0.05)
    for name in rig.names:
        m = exclude(2, name)
        model = model_silhouette(clip.poses[2], rig[name], clip.body, 0.25)
        assert m.shape == model.shape and model.any()
        assert np.all(m[model > 0] > 0) and np.count_nonzero(m) > np.count_nonzero(model)
        assert exclude(4, name) is None and exclude(99, name) is None
