"""Several passes over a take whose background was estimated from the take itself (``track --passes``).

A take without empty-scene frames (real footage: the person was there when recording started)
gets its background from its own frames (:mod:`hybridtrack.background`); where the person
stands in one place for long, that plate holds his ghost, and the masks miss him there. Each
later pass estimates the background again with the previous pass's track (its model's
silhouette, dilated by :data:`EXCLUSION_MARGIN` of the image height) left out of the vote
(:func:`hybridtrack.background.person_regions_from_track`), tracks again on the new masks
(refined to them in the loop, :mod:`hybridtrack.mask_refine`) and, after each later pass's
tracking, refits the body to the masks over that track's poses
(:func:`hybridtrack.silhouette_fit.fit_body_to_masks`) and tracks once more with it; the second
pass first estimates the body from the new hull (:func:`hybridtrack.calibrate.estimate_body`).
This is what ``bench/real_footage.py`` did (README "Real footage"), moved here so that
``hybridtrack track`` does it itself.

The footage settings (:func:`footage_config`) go with the passes, and only there: the silhouette
clean-up scaled with the frames' height (a closing of 9 px and holes to 3,000 px at 1,920 px
high, never below the library's defaults), :data:`FOOTAGE_LOST_DISTANCE`, 300 contour points per
view and the worst view weighted :data:`FOOTAGE_FINAL_BALANCE` when the written track is refined
to the masks again. All were tuned on one take (Pose2Sim's demo; nothing held out).
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from .errors import InputDataError

PASSES_MODES = ("auto", "1", "2", "3")

#: The tracker's re-initialisation threshold on D (mm^2) on real footage: the cylinder model on a
#: real body's hull leaves D at 1,400-1,600 in every frame of the demo (~300 on renders), so the
#: library's 600 re-initialised every third frame. Tuned on the demo.
FOOTAGE_LOST_DISTANCE = 3000.0
#: The worst view's weight when the written track is refined to the masks again on real footage
#: (``MaskRefineConfig.after_smoother_balance``; the library's 0). Tuned on the demo.
FOOTAGE_FINAL_BALANCE = 0.5
#: Contour points per view on real footage (the tracker's 150; on the demo the mean IoU per
#: camera rose from 0.45-0.49 to 0.49-0.56 with 300).
FOOTAGE_CONTOUR_POINTS = 300
#: The later passes' exclusion: the previous model dilated by this fraction of the image height.
EXCLUSION_MARGIN = 0.03
#: The silhouette clean-up tuned on 1,920-px-high frames: closing (px) and largest hole filled (px^2).
CLEANUP_AT_1920 = (9, 3000)


def resolve_passes(passes, background_estimated: bool) -> int:
    """The number of passes: ``"auto"`` is 3 where the background was estimated from the take
    and 1 with an empty plate (studio takes run as before, bit-identical)."""
    p = str(passes)
    if p not in PASSES_MODES:
        raise InputDataError(f"passes must be one of {', '.join(PASSES_MODES)}, got {passes!r}")
    if p == "auto":
        return 3 if background_estimated else 1
    return int(p)


def footage_silhouettes(image_height: int, base=None):
    """``base`` (a SilhouetteConfig) with the clean-up tuned on 1,920-px frames scaled to
    ``image_height`` px (the same sizes in the scene): closing ``9 * h / 1920`` px, holes to
    ``3000 * (h / 1920)^2`` px, never below ``base``'s (the library's are sized for 480 px)."""
    from .silhouettes import SilhouetteConfig

    base = base or SilhouetteConfig()
    s = float(image_height) / 1920.0
    close = max(base.close_px, int(round(CLEANUP_AT_1920[0] * s)))
    holes = max(base.max_hole_area_px, int(round(CLEANUP_AT_1920[1] * s * s)))
    return dataclasses.replace(base, close_px=close, max_hole_area_px=holes)


def frame_height(sequence) -> int:
    """The tallest camera's frame height in px (its first frame's)."""
    hs = []
    for name in sequence.camera_names:
        img = sequence.read_camera(0, name)[0]
        hs.append(int(img.shape[0]))
    return max(hs)


def footage_config(config, image_height: int):
    """``config`` (a TrackerConfig) with the footage settings of the passes (module docstring)."""
    hull = dataclasses.replace(config.hull, points_per_view=max(config.hull.points_per_view, FOOTAGE_CONTOUR_POINTS))
    filt = dataclasses.replace(config.filter, lost_distance=max(config.filter.lost_distance, FOOTAGE_LOST_DISTANCE))
    mr = config.refine_masks
    if mr.after_smoother_balance == 0.0:
        mr = dataclasses.replace(mr, after_smoother_balance=FOOTAGE_FINAL_BALANCE)
    return dataclasses.replace(config, silhouettes=footage_silhouettes(image_height, config.silhouettes), hull=hull,
                               filter=filt, refine_masks=mr)


def front_end_with(sequence, silhouettes, hull, model, estimate, threads: int = 0, consistency=True):
    """A :class:`hybridtrack.pipeline.FrontEnd` on ``sequence`` with the background ``model``
    (and its ``estimate``) given, not estimated again; multi-view pruning on, masks kept."""
    from .pipeline import FrontEnd

    class _NoBackground:   # FrontEnd estimates a background unless the take reports masks
        def __init__(self, take):
            self._take = take
            self.has_masks = True

        def __getattr__(self, k):
            return getattr(self._take, k)

    fe = FrontEnd(_NoBackground(sequence), silhouettes, hull, keep_masks=True, consistency=consistency,
                  threads=threads)
    fe.sequence = sequence
    fe.background, fe.background_estimate = model, estimate
    return fe


def mask_sets(masks, frames, names) -> list[dict]:
    """Per frame of ``frames``, ``camera -> stored mask`` (the cameras that have one)."""
    out = []
    for f in np.asarray(frames).astype(int):
        ms = {n: masks.get(int(f), n) for n in names}
        out.append({n: m for n, m in ms.items() if m is not None})
    return out


class _Items(list):
    """Observations ``(frame, Observation, seconds)`` with the take's frame rate (the smoother's)."""

    fps = 60.0


def mean_iou(per_frame: dict) -> float | None:
    v = [x for vals in per_frame.values() for x in vals if x is not None]
    return float(np.mean(v)) if v else None


def all_cameras_at_least(per_frame: dict, threshold: float = 0.7) -> float | None:
    v = np.array([[np.nan if x is None else x for x in vals] for vals in per_frame.values()], dtype=float)
    return float(np.mean(np.all(np.nan_to_num(v, nan=0.0) >= threshold, axis=0))) if v.size else None


def earlier_passes(sequence, fe, tracker, n_passes: int, start: int, end: int, echo=None, threads: int = 0):
    """Passes ``1 .. n_passes - 1`` of the take (module docstring), not written: returns
    ``(front_end, tracker, records)``: the last pass's front end (the background estimated
    again without the last track's model) and tracker (its body refitted), for the caller to
    track and write the final pass with, and one record per pass (mean IoU of its track against
    its masks, frames with every camera >= 0.7, re-initialisations, seconds, body)."""
    from .background import fit_from_take, person_regions_from_track
    from .calibrate import CalibrateConfig, estimate_body, prior_reference
    from .mask_refine import mask_source
    from .overlay import model_mask_iou
    from .pipeline import track
    from .silhouette_fit import fit_body_to_masks
    from .tracker import Tracker

    def say(msg):
        if echo is not None:
            echo(msg)

    def tracker_with(body, refine: bool):
        # the first pass as the single command has it; the later ones refine to the masks in the loop
        cfg = tracker.config if refine else dataclasses.replace(
            tracker.config, refine_masks=dataclasses.replace(tracker.config.refine_masks, mode="off"))
        return Tracker(cfg, prior=tracker.prior, body=body)

    def observe(front):
        items = _Items(front.observations(start, end))
        items.fps = float(getattr(sequence, "fps", 60.0) or 60.0)
        return items

    def run(items, trk, front):
        src = mask_source(front.masks, sequence.rig) if trk.config.refine_masks.mode != "off" else None
        result, summary = track(items, trk, masks=src)
        return result.to_arrays(), summary

    records = []
    body = tracker.body
    arrays = None
    for k in range(1, n_passes + 1):
        t0 = time.perf_counter()
        if k == 1:
            items = observe(fe)
            arrays, summary = run(items, tracker_with(body, refine=False), fe)
        else:
            # a later pass: the background without the previous track's model, tracked, the body
            # refitted to the masks, tracked again (the final pass's last tracking is the caller's)
            exclude = person_regions_from_track(arrays, sequence.rig, body, margin=EXCLUSION_MARGIN)
            model, estimate = fit_from_take(sequence.camera_names, lambda i, n: sequence.read_camera(i, n)[0],
                                            sequence.n_frames, tracker.config.silhouettes,
                                            where=str(getattr(sequence, "folder", "the take")), exclude=exclude)
            fe = front_end_with(sequence, tracker.config.silhouettes, tracker.config.hull, model, estimate,
                                threads=threads)
            say(f"pass {k} of {n_passes}: the background estimated again with pass {k - 1}'s model left out")
            items = observe(fe)
            if k == 2:
                est = estimate_body([(o.points, o.normals) for _, o, _ in items], arrays["pose"][:len(items)],
                                    prior_reference(body, CalibrateConfig()), threads=threads)
                body = est.body
                say(f"pass {k}: body from the hull: {est.to_dict().get('message', '')}")
            arrays, summary = run(items, tracker_with(body, refine=True), fe)
            fit = fit_body_to_masks(arrays["pose"], mask_sets(fe.masks, arrays["frames"], sequence.camera_names),
                                    sequence.rig, body)
            body = fit.body
            say(f"pass {k}: body refitted to the masks: {fit.message}")
            if k == n_passes:
                return fe, tracker_with(body, refine=True), records
            arrays, summary = run(items, tracker_with(body, refine=True), fe)
        ious = model_mask_iou(arrays, sequence.rig, fe.masks, body)
        rec = {"pass": k, "mean_iou": mean_iou(ious), "all_cameras_at_least_0.7": all_cameras_at_least(ious),
               "reinitialisations": int(np.asarray(arrays["reinitialised"]).sum()) - 1,
               "seconds": time.perf_counter() - t0}
        records.append(rec)
        say(f"pass {k} of {n_passes}: mean IoU {rec['mean_iou']:.3f}, every camera >= 0.7 on "
            f"{100 * rec['all_cameras_at_least_0.7']:.0f} % of the frames, {rec['seconds']:.0f} s")
    raise InputDataError(f"passes: {n_passes} is below 2")


__all__ = ["PASSES_MODES", "all_cameras_at_least", "mean_iou", "resolve_passes", "footage_config", "footage_silhouettes", "front_end_with", "mask_sets",
           "earlier_passes", "FOOTAGE_LOST_DISTANCE", "FOOTAGE_FINAL_BALANCE", "FOOTAGE_CONTOUR_POINTS"]
