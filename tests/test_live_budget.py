"""The live budget (``--budget auto``) on a fake clock, its levels applied to a real tracker and
front end, the cameras' order, and deferred decoding."""

import dataclasses

import numpy as np
import pytest

from hybridtrack.errors import InputDataError
from hybridtrack.live import (
    Budget,
    BudgetConfig,
    BudgetController,
    BudgetLevel,
    Deferred,
    camera_order,
    resolve,
    scaled_backgrounds,
)

PERIOD = 1 / 30


class FakeClock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


def _feed(ctl, clock, busy, n, dt=PERIOD):
    levels = []
    for _ in range(n):
        clock.now += dt
        levels.append(ctl.update(busy))
    return levels


def test_controller_steps_down_while_behind_and_back_up_when_it_catches_up():
    clock = FakeClock()
    ctl = BudgetController(PERIOD, BudgetConfig(dwell=1.0, probe=15.0), clock)
    n_levels = len(ctl.config.levels)
    # Behind (50 ms of work per 33 ms frame): one level cheaper per second, down to the last.
    levels = _feed(ctl, clock, 0.050, 30 * (n_levels + 2))
    assert levels[0] == 0 and levels[-1] == n_levels - 1
    changes = [t for t, _ in ctl.changes]
    assert np.all(np.diff(changes) >= 1.0 - 1e-9) and len(changes) == n_levels - 1
    assert np.all(np.diff(levels) >= 0)  # never back up while behind
    # Caught up (10 ms, under low = 0.6 periods): back to level 0, one level per dwell.
    levels = _feed(ctl, clock, 0.010, 30 * (n_levels + 2))
    assert levels[-1] == 0 and np.all(np.diff(levels) <= 0)


def test_controller_holds_a_level_that_fits_and_probes_the_one_above_later():
    clock = FakeClock()
    ctl = BudgetController(PERIOD, BudgetConfig(dwell=1.0, probe=15.0, high=0.9, low=0.6), clock)
    _feed(ctl, clock, 0.040, 45)  # level 0 too slow -> 1
    assert ctl.level == 1
    # Level 1 takes 25 ms: it fits (< 0.9 periods) but not by enough to go back (> 0.6 periods),
    # and level 0 was measured too slow: it stays ...
    levels = _feed(ctl, clock, 0.025, 30 * 10)
    assert set(levels) == {1}
    # ... until 15 s after level 0 was left, when level 0 is tried again.
    levels = _feed(ctl, clock, 0.025, 30 * 6)
    assert 0 in levels
    # Slower again there: back to 1, where it stays while it fits.
    levels = _feed(ctl, clock, 0.040, 10)
    assert levels[-1] == 1
    assert set(_feed(ctl, clock, 0.025, 30 * 5)) == {1}


def test_controller_ignores_a_single_slow_instant():
    clock = FakeClock()
    ctl = BudgetController(PERIOD, BudgetConfig(dwell=1.0, alpha=0.2), clock)
    _feed(ctl, clock, 0.010, 60)
    levels = _feed(ctl, clock, 0.200, 1) + _feed(ctl, clock, 0.010, 60)
    # One 200 ms spike lifts the smoothed time to ~48 ms for a frame or two, under the 3 needed
    # after a change (none here) it may step once, never further.
    assert max(levels) <= 1 and levels[-1] == 0


def test_budget_settings_are_checked():
    with pytest.raises(InputDataError):
        BudgetLevel(particles=0)
    with pytest.raises(InputDataError):
        BudgetConfig(levels=(BudgetLevel(0.5),))
    with pytest.raises(InputDataError):
        BudgetConfig(low=0.9, high=0.5)
    with pytest.raises(InputDataError):
        BudgetController(0.0)


def test_camera_order_spreads_the_kept_cameras_around():
    from hybridtrack.cameras import Rig

    rig = Rig.default(7, (640, 480))
    order = camera_order(rig)
    assert sorted(order) == sorted(rig.names) and order[0] == rig.names[0]
    axes = {c.name: np.asarray(c.R)[2] for c in rig}
    # The second camera kept is the one looking most against the first.
    cos = {n: float(axes[n] @ axes[order[0]]) for n in rig.names if n != order[0]}
    assert order[1] == min(cos, key=cos.get)
    # Any 5 kept: no two neighbours of the 7 left out side by side.
    dropped = sorted(rig.names.index(n) for n in order[5:])
    assert (dropped[1] - dropped[0]) % 7 not in (1, 6)


def test_deferred_decodes_once_and_only_when_used():
    calls = []

    def decode():
        calls.append(1)
        return np.ones((2, 2, 3), np.uint8)

    d = Deferred(decode)
    assert calls == []
    assert resolve(d).shape == (2, 2, 3) and resolve(d) is resolve(d) and len(calls) == 1
    img = np.zeros((1, 1, 3), np.uint8)
    assert resolve(img) is img
    assert resolve(Deferred(lambda: None)) is None


def test_budget_levels_apply_to_the_tracker_and_front_end_and_level_0_restores(tmp_path):
    from scenes import rendered_walk, walk_prior

    from hybridtrack.api import make_tracker
    from hybridtrack.live.run import LiveFrontEnd
    from hybridtrack.sequence import Sequence
    from hybridtrack.silhouettes import BackgroundModel
    from hybridtrack.tracker import TrackerConfig

    prior, _ = walk_prior(tmp_path, 60, clip_seed=11, n_regions=4, fps=30.0)
    rendered_walk(tmp_path / "seq", 4, clip_seed=12, cameras=4, size=(160, 120), fps=30.0, seed=3, n_background=4)
    seq = Sequence.open(tmp_path / "seq")
    cfg = TrackerConfig()
    bg = BackgroundModel.from_sequence(seq, cfg.silhouettes)
    tracker = make_tracker(prior, "hybrid", particles=8, threads=1, seed=0)
    fe = LiveFrontEnd(seq.rig, bg, cfg.hull)
    levels = (BudgetLevel(), BudgetLevel(0.25, 0.5, 1, boundary=False, scale=0.5))
    scaled = scaled_backgrounds(levels, lambda c: BackgroundModel.from_sequence(seq, c), cfg.silhouettes)
    assert list(scaled) == [0.5] and scaled[0.5].config.scale == cfg.silhouettes.scale / 2
    budget = Budget(tracker, fe, BudgetController(PERIOD, BudgetConfig(levels=levels, min_particles=2)), scaled)
    images = [{n: seq.read_camera(i, n)[0] for n in seq.camera_names} for i in range(4)]
    tracker.step(fe.observe(images[0])[0], 0)
    tracker.step(fe.observe(images[1])[0], 1)
    assert len(tracker.particles) == 8
    best = tracker.particles[np.argsort(-tracker.weights.log_w, kind="stable")[:2]]
    budget.apply(1)
    assert tracker.proposal.n_particles == 2 and len(tracker.particles) == len(tracker.weights) == 2
    assert len(tracker.regions) == 2
    assert {tuple(x) for x in tracker.particles} == {tuple(x) for x in best}
    assert fe.hull_config.points_per_view == cfg.hull.points_per_view // 2
    assert fe.cameras == 3 and fe.background is not bg
    obs, used, _ = fe.observe(images[2])
    assert len(used) == 3 and len(obs.points) > 0 and set(used) == set(fe.order[:3])
    # A camera missing from the instant is replaced by the next in the order.
    missing = {n: im for n, im in images[2].items() if n != fe.order[0]}
    assert set(fe.observe(missing)[1]) == set(fe.order[1:4])
    # At half the resolution, without the boundary refinement: a coarser silhouette of the same
    # person (on these 160 x 120 views, 40 x 30 pixels are processed).
    assert fe.background.config.scale == cfg.silhouettes.scale / 2 and not fe.background.full_res_
    name = seq.camera_names[0]
    full, coarse = bg.segment_one(name, images[2][name]), fe.background.segment_one(name, images[2][name])
    iou = np.count_nonzero((full > 0) & (coarse > 0)) / np.count_nonzero((full > 0) | (coarse > 0))
    assert full.shape == coarse.shape and np.any(full != coarse) and iou > 0.4, iou
    r = tracker.step(obs, 2)
    assert len(tracker.particles) in (1, 2) and np.all(np.isfinite(r.pose))
    budget.apply(0)
    assert tracker.proposal.n_particles == 8 and fe.cameras is None
    assert fe.hull_config is cfg.hull and fe.background is bg
    tracker.step(fe.observe(images[3])[0], 3)
    # 8 again, or particle 0 alone when the gate found refinement alone enough.
    assert len(tracker.particles) in (1, 8)
    assert dataclasses.asdict(levels[1])["cameras"] == 1


def test_folder_frames_are_decoded_only_when_used_and_a_broken_one_is_left_out(tmp_path):
    import time

    import cv2

    from hybridtrack.live import FolderSource
    from hybridtrack.live.run import LiveFrontEnd

    img = np.full((8, 10, 3), 90, np.uint8)
    src = FolderSource("C1", tmp_path, poll=0.005, stop_after=0.3)
    # Written after the source opened (files there before are the past), before it starts: the
    # first listing finds both, however late the thread runs.
    cv2.imwrite(str(tmp_path / ".000001.png"), img)
    (tmp_path / ".000001.png").rename(tmp_path / "000001.png")
    (tmp_path / "000002.png").write_bytes(b"not an image")
    got = []
    src.start(got.append, time.monotonic())
    src.join(10)
    assert src.done and src.error is None
    assert [p.index for p in got] == [1, 2] and all(isinstance(p.image, Deferred) for p in got)
    np.testing.assert_array_equal(resolve(got[0].image), img)
    assert resolve(got[1].image) is None

    class Background:  # segments anything decoded
        names = ("C1",)

        def segment_one(self, name, image):
            return np.zeros(image.shape[:2], np.uint8)

    from hybridtrack.cameras import Rig

    fe = LiveFrontEnd(Rig.default(2, (10, 8)), Background())
    assert fe._mask("C1", got[0].image)[1].shape == (8, 10)
    name, mask, problem = fe._mask("C1", got[1].image)
    assert mask is None and "C1" in problem and "could not be decoded" in problem
