"""The written track refined to the masks once more (mask_refine.refine_track_to_masks,
pipeline.refine_written): a frame on the wrong branch takes its neighbour's limbs, no frame ends
below its best start, frames without masks are kept; the pipeline's written track with it."""

import numpy as np
import pytest

from hybridtrack.body import BodyDimensions, JointLimits
from hybridtrack.errors import InputDataError
from hybridtrack.mask_refine import FrameMasks, MaskRefineConfig, _swap_legs, refine_track_to_masks
from hybridtrack.overlay import model_silhouette

from test_silhouette_kernel import _rig


def _walk(n=6):
    """Poses of a stride: the legs apart and swinging, the arms opposite."""
    lim = JointLimits()
    t = np.linspace(0.0, 0.5, n)
    P = np.zeros((n, 25))
    P[:, 0] = 40.0 * t
    P[:, 2] = 950.0
    P[:, 14], P[:, 18] = 0.45 - 0.3 * t, -0.35 + 0.3 * t         # hips flexed apart
    P[:, 17], P[:, 21] = 0.2, 0.6                                  # knees
    P[:, 6], P[:, 10] = -0.3, 0.3                                  # shoulders
    return np.stack([lim.clamp(p) for p in P])


def test_a_wrong_branch_takes_the_neighbours_limbs_and_no_frame_ends_worse():
    rig, body, lim = _rig(), BodyDimensions(), JointLimits()
    truth = _walk()
    store = {f: FrameMasks(rig, {c.name: model_silhouette(p, c, body, 0.5) for c in rig}, {c.name: 0.5 for c in rig})
             for f, p in zip(range(10, 16), truth)}
    store.pop(15)                                                   # the last frame has no masks
    track = truth.copy()
    track[2] = lim.clamp(_swap_legs(truth[2]) + np.r_[np.zeros(6), np.full(19, 0.05)])  # legs swapped, off a bit
    track[3, 6:10] = truth[3, 6:10] + 0.6                          # an arm far off
    track[5] += 0.1
    alt = track.copy()
    alt[4] = truth[4]                                               # the filter's own estimate better here
    track[4, 14:22] += 0.3
    cfg = MaskRefineConfig(mode="on", steps=(0.1, 0.04), max_iterations=4)
    out, info = refine_track_to_masks(track, store.get, range(10, 16), body, lim, cfg, alternatives=[alt])
    starts = [[m.score(track[k][None], body, balance=cfg.balance)[0], m.score(alt[k][None], body, balance=cfg.balance)[0]] for k, m in
              ((k, store[10 + k]) for k in range(5))]
    assert np.all(info["iou_after"][:5] >= np.max(starts, axis=1) - 1e-9)
    assert np.isnan(info["iou_after"][5]) and np.array_equal(out[5], track[5])
    # the swapped legs and the far arm come back to the truth's side
    for k in (2, 3):
        assert np.abs(out[k, 14:22] - truth[k, 14:22]).max() < 0.2, k
        assert np.abs(out[k, 6:10] - truth[k, 6:10]).max() < 0.2, k
    assert info["iou_after"][2] > 0.85 and info["iou_after"][2] > info["iou_before"][2] + 0.05
    assert info["changed"] >= 3
    with pytest.raises(InputDataError, match="alternative"):
        refine_track_to_masks(track, store.get, range(10, 16), body, lim, cfg, alternatives=[alt[:3]])


def test_the_balance_gives_the_worst_view_more_and_is_checked():
    from hybridtrack.mask_refine import refine_to_masks

    rig, body, lim = _rig(), BodyDimensions(), JointLimits()
    truth = _walk()[1]
    other = truth.copy()
    other[:3] += [90.0, 60.0, 0.0]                                  # one view's mask from a shifted body
    other[14:22] += 0.25
    masks = {c.name: model_silhouette(truth if k else other, c, body, 0.5) for k, c in enumerate(rig)}
    fm = FrameMasks(rig, masks, {c.name: 0.5 for c in rig})
    worst = {}
    for b in (0.0, 0.5):
        x, _ = refine_to_masks(truth, fm, body, lim, MaskRefineConfig(mode="on", balance=b, steps=(0.1, 0.04)))
        v = fm.iou(x[None], body)[0]
        worst[b] = (v.min(), v.mean())
    assert worst[0.5][0] > worst[0.0][0] + 0.02                     # the worst view gains
    assert worst[0.5][1] > worst[0.0][1] - 0.05                     # at a small cost in the mean
    with pytest.raises(InputDataError, match="balance"):
        MaskRefineConfig(balance=1.5)


from test_silhouette_kernel import rendered  # noqa: E402,F401  (the fixture: a 5-frame 4-camera render)


def test_the_written_track_is_the_smoothed_one_refined_to_the_masks(rendered, tmp_path):  # noqa: F811
    from hybridtrack.api import make_tracker
    from hybridtrack.mask_refine import mask_source
    from hybridtrack.pipeline import FrontEnd, frame_from_json, track
    from hybridtrack.sequence import Sequence
    from hybridtrack.smoothing import smooth_results
    from hybridtrack.tracker import TrackerConfig
    import json

    prior, clip, seq_dir = rendered
    seq = Sequence.open(seq_dir)
    runs = {}
    for after in (True, False):
        tracker = make_tracker(prior, "hybrid", particles=8, threads=1, seed=0, config=TrackerConfig(
            refine_masks=MaskRefineConfig(mode="on", steps=(0.1, 0.04), after_smoother=after)))
        fe = FrontEnd(seq, tracker.config.silhouettes, tracker.config.hull, keep_masks=True, threads=1)
        result, summary = track(seq, tracker, out_dir=tmp_path / str(after), front_end=fe)
        runs[after] = (tracker, result, summary, fe)
    tracker, result, summary, fe = runs[True]
    info = summary["smoothing"]["mask_refined"]
    assert info["frames"] == 5 and info["mean_iou_after"] >= info["mean_iou_before"]
    assert "mask_refined" not in runs[False][2]["smoothing"]
    # the same filter (the refinement after the smoother changes only what is written)
    def own(name):
        return [frame_from_json(json.loads(line)) for line in (tmp_path / name / "frames.jsonl").read_text().splitlines()]

    raw = own("True")
    assert np.array_equal(np.stack([r.pose for r in raw]), np.stack([r.pose for r in own("False")]))
    smoothed = np.stack([r.pose for r in smooth_results(raw, tracker.config.smoother, seq.fps, tracker.body, tracker.limits)])
    assert np.array_equal(runs[False][1].poses, smoothed)
    src = mask_source(fe.masks, seq.rig)
    frames = [r.frame for r in raw]
    for f, p_new, p_sm in zip(frames, result.poses, smoothed):
        m = src(f)
        b = tracker.config.refine_masks.after_smoother_balance
        assert m.score(p_new[None], tracker.body, balance=b)[0] >= m.score(p_sm[None], tracker.body, balance=b)[0] - 1e-9
    npz = np.load(tmp_path / "True" / "track.npz")
    assert np.array_equal(npz["pose"], result.poses) and np.array_equal(npz["pose_raw"], np.stack([r.pose for r in raw]))
