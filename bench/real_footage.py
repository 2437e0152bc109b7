"""Real footage: Pose2Sim's 4-camera demo (BSD-3), tracked end to end with no empty-scene frames.

    python bench/real_footage.py [--quick] [--frames A:B] [--scale S] [--prior walking|boxing|both]
                                 [--passes 2|3|4] [--refit N] [--no-refine-pose] [--body fit|estimate|stature|model]
                                 [--one-pass] [--colour] [--fresh] [--tag T] [--cache DIR] [--refine-masks on|off]
                                 [--principal-point CAM:DU,DV] [--seed S] [--final-balance B]

Fetches ``pose2sim==0.10.49`` with pip (``pip download --no-deps``) into a cache folder (default
``bench/work/real_footage``, git-ignored), unpacks ``Pose2Sim/Demo_SinglePerson/videos/cam0{1..4}.mp4``
and ``calibration/Calib.qca.txt`` there (never into the repository), decodes every frame once at
``--scale`` of the videos' resolution into ``work/frames_<cam>_x<S>.npy`` (memory-mapped by later
runs; default 1, ``--quick`` 0.5), trains motion priors on ``../shared/data/mocap`` (CMU 07_05 "slow
walk"; CMU 135_06 karate kata for boxing), and tracks the take self-initialised, the background
estimated from the take itself (the demo has no empty-scene frames), in passes:

1. the background of the take (per-pixel mode), the training skeleton's body; this pass (its
   background, masks, hull points and track) is cached in ``work/first_<prior>_x<S>_<A>-<B>.pkl``
   (``--fresh``: computed again);
2. the background estimated again with the previous track's model left out of the vote (the
   person stays in one place for most of the take, and the first plate holds his ghost in every
   view), the body estimated from the hull (``hybridtrack.calibrate.estimate_body``), tracked;
   then (``--refit``) the body refitted to the masks over that track's poses
   (``hybridtrack.silhouette_fit.fit_body_to_masks``) and tracked again; then the poses refined
   frame by frame to the masks (``silhouette_fit.refine_poses_to_masks``, a post-filter; the
   ``*_filter_only`` rows are the filter's own track);
3. (``--passes 3``, the default) step 2 again, the exclusion from pass 2's refined track, the body kept.

``--refine-masks on``: the later passes' tracker refines each frame's estimate to the masks in
its loop (``TrackerConfig.refine_masks``, ``hybridtrack.mask_refine.refine_to_masks``: the
post-filter's search, in the Rust kernel, fed back into the filter); with ``--no-refine-pose``
the rows are the tracker's own track as written (track.npz: smoothed, then refined to the masks again,
``MaskRefineConfig.after_smoother``, with the worst view weighted ``--final-balance``, default
``REAL_FINAL_BALANCE``), ``*_smoothed_only`` (the smoother's alone) and ``*_unsmoothed`` (frames.jsonl).
``--seed``: the filter's seed; the first pass is cached per seed and principal-point shift.

``--quick`` (the development loop): frames 0:30 at half resolution, two passes, no pose
refinement (about 1 min with the first pass cached; ``--scale 0.5`` with all 100 frames: ~2 min
without the refinement). Writes to ``bench/results/`` (``--tag`` suffixes the names):

* ``real_footage.md`` / ``.json``: per prior, pass and camera the mean IoU of the projected
  model's silhouette against the mask, the fraction of frames at IoU >= 0.7 (and with every
  camera at once), frames/s, re-initialisations, D before and after frame 75, the masks'
  multi-view agreement (``MultiViewConsistency.reprojection_iou``), the body, the background
  estimate and the cap's triangulation (the calibration check); a hand-written section from
  ``## What the sheets show`` on is kept when the file is written again;
* ``real_footage_sheet.png``: a contact sheet, 6 frames x 4 cameras, model in green, the mask's
  outline in red, each tile labelled with its IoU.

There is no ground truth for this take: the IoU against the masks and the contact sheet are the
measures. Nothing is held out: it is one take, and the settings marked as this footage's
(``REAL_LOST_DISTANCE``, ``_real_silhouettes``, the passes' 3 % margin, the pose refinement's
bounds) were chosen on it."""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "python"))

from hybridtrack.api import load_prior, make_tracker  # noqa: E402
from hybridtrack.overlay import contact_sheet, iou_summary, model_mask_iou, write_overlay_videos  # noqa: E402
from hybridtrack.sequence import Sequence  # noqa: E402

WHEEL = "pose2sim==0.10.49"
DEMO = "Pose2Sim/Demo_SinglePerson/"
CAMERAS = ("cam01", "cam02", "cam03", "cam04")
MOCAP = ROOT.parent / "shared" / "data" / "mocap"
PRIORS = {
    "walking": (MOCAP / "walking" / "07_05.amc", MOCAP / "walking" / "07.asf"),
    "boxing": (MOCAP / "boxing" / "135_06.amc", MOCAP / "boxing" / "135.asf"),
}


def fetch(cache: Path) -> Path:
    """The demo as a sequence folder ``cache/demo`` (Calib.qca.txt + videos/), fetched with pip."""
    seq = cache / "demo"
    if all((seq / "videos" / f"{c}.mp4").is_file() for c in CAMERAS) and (seq / "Calib.qca.txt").is_file():
        return seq
    cache.mkdir(parents=True, exist_ok=True)
    wheels = sorted(cache.glob("pose2sim-0.10.49-*.whl"))
    old = Path.home() / ".cache" / "hybridtrack" / "pose2sim"
    if not wheels and sorted(old.glob("pose2sim-0.10.49-*.whl")):  # the bench's earlier cache folder
        import shutil

        shutil.copy2(sorted(old.glob("pose2sim-0.10.49-*.whl"))[0], cache)
        wheels = sorted(cache.glob("pose2sim-0.10.49-*.whl"))
    if not wheels:
        subprocess.run([sys.executable, "-m", "pip", "download", WHEEL, "--no-deps", "-d", str(cache), "-q"], check=True)
        wheels = sorted(cache.glob("pose2sim-0.10.49-*.whl"))
    (seq / "videos").mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(wheels[0]) as z:
        (seq / "Calib.qca.txt").write_bytes(z.read(DEMO + "calibration/Calib.qca.txt"))
        for c in CAMERAS:
            (seq / "videos" / f"{c}.mp4").write_bytes(z.read(DEMO + f"videos/{c}.mp4"))
    return seq


class CachedTake:
    """The take for the development loop: every frame of every camera decoded once, at
    ``scale`` of the videos' resolution, kept as one ``.npy`` per camera in ``work``
    (memory-mapped; later runs skip the decoding), the rig scaled to match
    (:meth:`hybridtrack.cameras.Camera.scaled`). Duck-types what the front end, the background
    estimate and the overlays read from a :class:`~hybridtrack.sequence.Sequence`."""

    has_masks = False
    has_background = False
    ground_truth = None

    def __init__(self, seq: Sequence, scale: float, work: Path):
        from hybridtrack.cameras import Rig

        self.folder = seq.folder
        self.fps = seq.fps
        self.scale = float(scale)
        self.rig = Rig(tuple(c.scaled(self.scale) if self.scale != 1.0 else c for c in seq.rig))
        self.n_frames = int(seq.n_frames)
        self._frames = {}
        work.mkdir(parents=True, exist_ok=True)
        for cam in seq.rig:
            path = work / f"frames_{cam.name}_x{self.scale:g}.npy"
            if not path.is_file():
                first = seq.read_camera(0, cam.name)[0]
                h, w = (max(1, int(round(d * self.scale))) for d in first.shape[:2])
                tmp = path.with_suffix(".tmp.npy")
                arr = np.lib.format.open_memmap(tmp, mode="w+", dtype=np.uint8, shape=(self.n_frames, h, w, 3))
                for i in range(self.n_frames):
                    img = seq.read_camera(i, cam.name)[0]
                    arr[i] = img if self.scale == 1.0 else cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA)
                arr.flush()
                del arr
                tmp.rename(path)
            self._frames[cam.name] = np.load(path, mmap_mode="r")

    @property
    def camera_names(self):
        return self.rig.names

    def read_camera(self, i: int, name: str):
        return np.ascontiguousarray(self._frames[name][int(i)]), None


def train(name: str, work: Path) -> Path:
    """The motion prior of ``name`` (M = 20, m = 3, as ``hybridtrack train`` makes it)."""
    from hybridtrack.mocap import load_motion
    from hybridtrack.prior import VQPCAPrior

    out = work / f"prior_{name}.npz"
    if not out.is_file():
        motion, skeleton = PRIORS[name]
        if not motion.is_file():
            raise SystemExit(f"{motion}: the motion capture data is missing (../shared/data/mocap)")
        clip = load_motion(motion, skeleton=skeleton)
        prior = VQPCAPrior(n_regions=20, n_dims=3, random_state=0)
        prior.fit(clip.poses, [clip.n_frames], body=clip.body, names=[clip.source])
        work.mkdir(parents=True, exist_ok=True)
        prior.save(out)
    return out


def cap_triangulation(seq: Sequence, frames) -> dict:
    """The calibration check: the cyan cap's centroid in each view, triangulated (DLT on
    undistorted points), reprojected; per camera the median and the 90th percentile of the
    reprojection error over the frames where every view sees the cap (at least 800 pixels)."""
    errs = []
    for f in frames:
        obs = []
        for cam in seq.rig:
            img = seq.read_camera(int(f), cam.name)[0]
            m = cv2.inRange(cv2.cvtColor(img, cv2.COLOR_BGR2HSV), (80, 120, 100), (100, 255, 255))
            n, _, st, cen = cv2.connectedComponentsWithStats(m)
            if n < 2:
                break
            k = 1 + int(np.argmax(st[1:, cv2.CC_STAT_AREA]))
            if st[k, cv2.CC_STAT_AREA] < 800 * getattr(seq, "scale", 1.0) ** 2:
                break
            obs.append(cen[k])
        if len(obs) != len(seq.rig):
            continue
        A = []
        for cam, uv in zip(seq.rig, obs):
            x, y = cam.pixels_to_normalized(uv[None])[0]
            P = np.hstack([cam.R, cam.T[:, None]])
            A += [x * P[2] - P[0], y * P[2] - P[1]]
        X = np.linalg.svd(np.array(A))[2][-1]
        X = X[:3] / X[3]
        errs.append([float(np.linalg.norm(cam.project(X[None])[0] - uv)) for cam, uv in zip(seq.rig, obs)])
    e = np.array(errs)
    return {"frames": len(errs), **{c.name: (float(np.median(e[:, i])), float(np.percentile(e[:, i], 90)))
                                    for i, c in enumerate(seq.rig)}} if len(errs) else {"frames": 0}


def _observe(fe, start: int, stop: int) -> list:
    """``[(frame, Observation, seconds)]`` of frames ``start .. stop - 1`` from front end ``fe``."""
    return [(i, obs, sec) for i, obs, sec in fe.observations(start, stop)]


def _track_items(items, tracker, out: Path, masks=None, rig=None):
    """Track ``items``; with ``masks`` (a MaskStore) and the tracker's ``refine_masks`` on, each
    frame's estimate is refined to them in the loop (``hybridtrack.mask_refine.refine_to_masks``)."""
    from hybridtrack.pipeline import track
    from hybridtrack.mask_refine import mask_source

    source = mask_source(masks, rig) if masks is not None and tracker.config.refine_masks.mode != "off" else None
    t0 = time.perf_counter()
    result, summary = track(items, tracker, out_dir=out, masks=source)
    return result.to_arrays(), summary, time.perf_counter() - t0


def run(seq, prior_path: Path, out: Path, frames: tuple[int, int], seed: int = 0, second_pass: bool = True,
        body_estimate: str = "estimate", colour: bool = False, margin: float = 0.03, fresh: bool = False,
        refit: int = 0, refine_pose: bool = False, n_passes: int = 2, refine_masks: str = "off",
        rig_key: str = "", final_balance: float | None = None) -> dict:
    """Track frames ``frames = (start, stop)`` of the take ``seq`` (a :class:`CachedTake`); with
    ``second_pass``, the background estimated again with the first track's model (dilated by
    ``margin`` of the image height) left out of the vote (``hybridtrack.background``, step 5: the
    plate's ghost of a person who stays in one place), the person's body from ``body_estimate``
    (``"estimate"``: ``hybridtrack.calibrate.estimate_body`` on the new hull; ``"fit"``:
    ``hybridtrack.silhouette_fit`` on the new masks; ``"stature"``; ``"model"``: the training
    skeleton's), and the take tracked again. The first pass (its background, masks, hull points
    and track) is cached in ``out/../first_<prior>_<key>.pkl`` (``fresh``: computed again): it
    does not depend on the second pass's settings. Returns both passes' IoU, the timings and
    what the last pass used."""
    import dataclasses
    import pickle
    import shutil

    from hybridtrack.background import fit_from_take, person_regions_from_track
    from hybridtrack.hull import HullConfig
    from hybridtrack.overlay import MaskStore
    from hybridtrack.pipeline import FrontEnd
    from hybridtrack.tracker import TrackerConfig

    start, stop = frames
    shutil.rmtree(out, ignore_errors=True)  # the bench's own work folder
    # 300 contour points per view, not the tracker's 150: on this take the mean IoU per camera
    # rose from 0.45-0.49 to 0.49-0.56 (the boxing prior, all 100 frames).
    config = dataclasses.replace(TrackerConfig(), silhouettes=_real_silhouettes(seq.scale),
                                 hull=HullConfig(points_per_view=300))
    prior = load_prior(prior_path)

    from hybridtrack.mask_refine import MaskRefineConfig

    def tracker_for(body=None, refine=False):
        # refine: the later passes' in-loop refinement to the masks (--refine-masks; the first pass never)
        mr = MaskRefineConfig(mode=refine_masks if refine else "off")
        if final_balance is not None:
            mr = dataclasses.replace(mr, after_smoother_balance=final_balance)
        cfg = dataclasses.replace(config, refine_masks=mr)
        return make_tracker(prior, "hybrid", threads=2, seed=seed, config=cfg, lost_distance=REAL_LOST_DISTANCE,
                            body=body)

    tracker = tracker_for()
    # rig_key: the --principal-point shifts (a first pass per rig) and the seed
    first_cache = out.parent / f"first_{prior_path.stem}_x{seq.scale:g}_{start}-{stop}{rig_key}.pkl"
    if getattr(seq, "rig_changed", False):  # a corrected rig (--calibration-fix auto): its own first pass
        first_cache = first_cache.with_name(first_cache.stem + f"_K{_fix_key(seq.rig)}.pkl")
    if first_cache.is_file() and not fresh:
        c = pickle.loads(first_cache.read_bytes())
        print(f"[real] first pass from {first_cache.name}", flush=True)
    else:
        t0 = time.perf_counter()
        fe = FrontEnd(seq, tracker.config.silhouettes, tracker.config.hull, background="auto", keep_masks=True,
                      echo=print)
        t_bg = time.perf_counter() - t0
        t1 = time.perf_counter()
        items = _observe(fe, start, stop)
        t_fe = time.perf_counter() - t1
        first, summary, t_track = _track_items(items, tracker, out / "first_pass")
        c = {"track": first, "masks": fe.masks, "estimate": fe.background_estimate, "background_seconds": t_bg,
             "seconds": t_fe + t_track, "reinitialisations": summary.get("reinitialisations")}
        first_cache.write_bytes(pickle.dumps(c))
    first = c["track"]
    masks_first = c["masks"]
    ious_first = model_mask_iou(first, seq.rig, masks_first, tracker.body)
    passes = {"first": {"ious": ious_first, "seconds": c["seconds"], "frames_per_second": len(first["frames"]) / c["seconds"],
                        "background_seconds": c["background_seconds"], "reinitialisations": c["reinitialisations"],
                        "distance": [float(d) for d in first["distance"]]}}
    track_arrays, ious, body_report, masks, estimate = first, ious_first, None, masks_first, c["estimate"]
    for k_pass in range(1, n_passes if second_pass else 1):
        name = PASS_NAMES[k_pass]
        prev, prev_body = track_arrays, tracker.body
        t2 = time.perf_counter()

        def read(i, name):
            return seq.read_camera(i, name)[0]

        exclude = person_regions_from_track(prev, seq.rig, prev_body, margin=margin)
        model, estimate = fit_from_take(seq.camera_names, read, seq.n_frames, tracker.config.silhouettes,
                                        where=str(seq.folder), exclude=exclude)
        fe = _front_end_with(seq, tracker, model, estimate)
        if colour:
            from hybridtrack.personmask import refine_front_end

            refine_front_end(fe)
        t_bg2 = time.perf_counter() - t2
        t3 = time.perf_counter()
        items = _observe(fe, start, stop)
        t_fe2 = time.perf_counter() - t3
        masks = fe.masks
        t_body = time.perf_counter()
        body = None
        if k_pass > 1:
            body = tracker.body   # a later pass keeps the body of the one before
        elif body_estimate == "stature":
            # The training skeleton scaled to the hull's tallest top (the person standing, his cap
            # the crown): stature alone, no proportions or girth.
            from hybridtrack.body import JOINT_INDEX, forward_kinematics
            from hybridtrack.calibrate import body_from_factors

            tops = [np.percentile(o.points[:, 2], 99.5) for _, o, _ in items if len(o.points) >= 200]
            floor = np.percentile(np.concatenate([o.points[:, 2] for _, o, _ in items if len(o.points)]), 0.5)
            j = forward_kinematics(np.zeros((1, 25)), tracker.body).joints[0]
            height = j[JOINT_INDEX["head"], 2] - (j[JOINT_INDEX["r_ankle"], 2] - tracker.body.foot_height)
            ratio = float((max(tops) - floor) / height)
            body = body_from_factors(tracker.body, {"scale": ratio})
            body_report = {"message": f"stature from the hull's tallest top: x{ratio:.3f}", "factors": {"scale": ratio}}
        elif body_estimate == "estimate":
            from hybridtrack.calibrate import CalibrateConfig, estimate_body, prior_reference

            # The priors centred as `track` centres them (CalibrateConfig's default: the population skeleton).
            est = estimate_body([(o.points, o.normals) for _, o, _ in items], first["pose"][:len(items)],
                                prior_reference(tracker.body, CalibrateConfig()), threads=2)
            body, body_report = est.body, est.to_dict()
        elif body_estimate == "fit":
            from hybridtrack.silhouette_fit import fit_body_to_masks

            fit = fit_body_to_masks(first["pose"], _mask_sets(masks, first, seq), seq.rig, tracker.body)
            body, body_report = fit.body, fit.to_dict()
        t_body = time.perf_counter() - t_body

        def n_fps(t):
            return len(items) / (t_fe2 + t)

        if body_report:
            print(f"[real] body ({t_body:.0f} s): {body_report['message']}", flush=True)
        tracker = tracker_for(body, refine=True)
        track_arrays, summary, t_tr2 = _track_items(items, tracker, out, masks, seq.rig)
        ious = model_mask_iou(track_arrays, seq.rig, masks, tracker.body)
        for k in range(refit):
            # The body refitted to the masks over this track's poses (hybridtrack.silhouette_fit),
            # and the take tracked again with it.
            from hybridtrack.silhouette_fit import fit_body_to_masks

            t6 = time.perf_counter()
            fit = fit_body_to_masks(track_arrays["pose"], _mask_sets(masks, track_arrays, seq), seq.rig, tracker.body)
            print(f"[real] refit {k + 1} ({time.perf_counter() - t6:.0f} s): {fit.message}", flush=True)
            passes[f"{name}_before_refit_{k + 1}"] = {"ious": ious, "seconds": t_tr2, "frames_per_second": n_fps(t_tr2),
                                                      "reinitialisations": summary.get("reinitialisations"),
                                                      "distance": [float(d) for d in track_arrays["distance"]]}
            tracker = tracker_for(fit.body, refine=True)
            track_arrays, summary, t_tr2 = _track_items(items, tracker, out, masks, seq.rig)
            ious = model_mask_iou(track_arrays, seq.rig, masks, tracker.body)
            body_report = {"message": f"{body_report['message'] if body_report else 'the training body'}; then {fit.message}",
                           "factors": {**(body_report or {}).get("factors", {}),
                                       **{f"refit_{k}": v for k, v in fit.factors.items()}}}
        if refine_pose:
            # The last track refined frame by frame to the masks (hybridtrack.silhouette_fit):
            # reported apart from the filter's own track.
            from hybridtrack.silhouette_fit import refine_poses_to_masks

            t7 = time.perf_counter()
            refined, _, _ = refine_poses_to_masks(track_arrays["pose"], _mask_sets(masks, track_arrays, seq), seq.rig,
                                                  tracker.body, tracker.limits)
            t_ref = time.perf_counter() - t7
            passes[f"{name}_filter_only"] = {"ious": ious, "seconds": t_tr2, "frames_per_second": n_fps(t_tr2),
                                            "reinitialisations": summary.get("reinitialisations"),
                                            "distance": [float(d) for d in track_arrays["distance"]]}
            track_arrays = {**track_arrays, "pose": refined}
            np.savez(out / "track_refined.npz", frames=track_arrays["frames"], pose=refined)
            ious = model_mask_iou(track_arrays, seq.rig, masks, tracker.body)
            t_tr2 += t_ref
            print(f"[real] poses refined to the masks in {t_ref:.0f} s", flush=True)
        # the first track against the new masks: what the masks alone changed
        if k_pass == 1:
            passes["first"]["ious_on_new_masks"] = model_mask_iou(first, seq.rig, masks, tracker_for().body)
        n = len(track_arrays["frames"])
        if refine_masks != "off" and not refine_pose:
            # The filter's own estimates as it made them (frames.jsonl), before the fixed-lag
            # smoother that track.npz (the rows above) holds.
            raw = _unsmoothed(out)
            passes[f"{name}_unsmoothed"] = {"ious": model_mask_iou(raw, seq.rig, masks, tracker.body), "seconds": t_tr2,
                                            "frames_per_second": n_fps(t_tr2), "reinitialisations": summary.get("reinitialisations"),
                                            "distance": [float(d) for d in raw["distance"]]}
            if "mask_refined" in summary.get("smoothing", {}):
                # track.npz is the smoothed track refined to the masks again (MaskRefineConfig.after_smoother):
                # the smoother's own track, before that, for comparison
                sm = _smoothed_only(out, tracker, seq)
                passes[f"{name}_smoothed_only"] = {"ious": model_mask_iou(sm, seq.rig, masks, tracker.body), "seconds": t_tr2,
                                                   "frames_per_second": n_fps(t_tr2),
                                                   "reinitialisations": summary.get("reinitialisations"),
                                                   "distance": [float(d) for d in sm["distance"]]}
                print(f"[real] {name}: the smoothed track refined to the masks again: {summary['smoothing']['mask_refined']}",
                      flush=True)
        ms = summary.get("timing", {}).get("stages_ms_mean", {}).get("mask_refine")
        if ms is not None:
            print(f"[real] {name}: in-loop refinement to the masks {ms:.0f} ms per frame (wall)", flush=True)
        # each pass's track kept (the out folder holds the last pass's): comparing runs frame by frame
        np.savez(out / f"track_{name}.npz", frames=track_arrays["frames"], pose=track_arrays["pose"],
                 pose_raw=_unsmoothed(out)["pose"] if (out / "frames.jsonl").is_file() else track_arrays["pose"])
        passes[name] = {"ious": ious, "background_seconds": t_bg2, "front_end_seconds": t_fe2, "seconds": t_tr2,
                            "body_seconds": t_body, "frames_per_second": n / (t_fe2 + t_tr2),
                            "reinitialisations": summary.get("reinitialisations"), "body": body_report,
                            "mask_refine_ms": summary.get("timing", {}).get("stages_ms_mean", {}).get("mask_refine"),
                            "distance": [float(d) for d in track_arrays["distance"]]}
    t5 = time.perf_counter()
    write_overlay_videos(seq, track_arrays, out, masks, tracker.body)
    t_videos = time.perf_counter() - t5
    quality = {"first": mask_quality(seq, masks_first, first), "last": mask_quality(seq, masks, track_arrays)}
    passes["mask_quality"] = quality
    (out / "passes.json").write_text(json.dumps(passes, indent=1))
    # the dev loop's cache: the last pass's masks and track, for hybridtrack.silhouette_fit and the like
    (out / "last_pass.pkl").write_bytes(pickle.dumps({"track": track_arrays, "masks": masks, "body": tracker.body}))
    return {"seq": seq, "track": track_arrays, "ious": ious, "masks": masks, "body": tracker.body, "quality": quality,
            "estimate": estimate, "n": len(track_arrays["frames"]),
            "passes": passes, "seconds": {"videos": t_videos}}


PASS_NAMES = ("first", "second", "third", "fourth")


def _unsmoothed(out: Path) -> dict:
    """``frames``, ``pose``, ``distance`` of the filter's own estimates of the run in ``out`` (frames.jsonl)."""
    rows = [json.loads(line) for line in (out / "frames.jsonl").read_text().splitlines() if line.strip()]
    return {"frames": np.array([r["frame"] for r in rows]), "pose": np.array([r["pose"] for r in rows], dtype=float),
            "distance": np.array([np.nan if r["distance"] is None else r["distance"] for r in rows], dtype=float)}


def _smoothed_only(out: Path, tracker, seq) -> dict:
    """The fixed-lag smoother's track of the run in ``out`` (frames.jsonl smoothed as track.npz
    was, before :func:`hybridtrack.pipeline.refine_written`)."""
    from hybridtrack.frames import TrackResult
    from hybridtrack.pipeline import frame_from_json
    from hybridtrack.smoothing import smooth_results

    rows = [frame_from_json(json.loads(line)) for line in (out / "frames.jsonl").read_text().splitlines() if line.strip()]
    sm = smooth_results(rows, tracker.config.smoother, float(seq.fps or 60.0), tracker.body, tracker.limits)
    return TrackResult(sm).to_arrays()


def _mask_sets(masks, track_arrays, seq) -> list[dict]:
    """Per tracked frame, ``camera -> stored mask`` (``hybridtrack.passes.mask_sets``)."""
    from hybridtrack.passes import mask_sets

    return mask_sets(masks, track_arrays["frames"], seq.camera_names)


def _front_end_with(seq, tracker, model, estimate):
    """A front end on ``seq`` with background ``model`` (and its ``estimate``), multi-view
    pruning on, masks kept (``hybridtrack.passes.front_end_with``)."""
    from hybridtrack.passes import front_end_with

    return front_end_with(seq, tracker.config.silhouettes, tracker.config.hull, model, estimate)


def mask_quality(seq: Sequence, masks, track_arrays, every: int = 10) -> dict:
    """Per camera, the mean over every ``every``-th frame of the mask's IoU with the
    reprojection of the voxels inside all four masks (``MultiViewConsistency.reprojection_iou``,
    25 mm voxels, 8 px slack, at a quarter of the videos' resolution, on a 3 m box around the
    track's mean pelvis): a measure of the masks' agreement, with no ground truth."""
    from hybridtrack.consistency import ConsistencyConfig, MultiViewConsistency

    centre = np.nanmean(np.asarray(track_arrays["pose"])[:, :3], axis=0)
    # at the same resolution whatever --scale: 480 px high (a quarter of the videos')
    cfg = ConsistencyConfig(voxel_mm=25.0, half_width_mm=1500.0, z_range_mm=(-100.0, 2300.0),
                            scale=min(1.0, 0.25 / getattr(seq, "scale", 1.0)), slack_px=8)
    mvc = MultiViewConsistency(seq.rig, cfg, center=np.array([centre[0], centre[1], 0.0]))
    vals = {c.name: [] for c in seq.rig}
    for f in np.asarray(track_arrays["frames"]).astype(int)[::every]:
        ms = {c.name: masks.get(int(f), c.name) for c in seq.rig}
        if any(m is None for m in ms.values()):
            continue
        for k, v in mvc.reprojection_iou(ms).items():
            vals[k].append(v)
    return {k: float(np.nanmean(v)) if v else None for k, v in vals.items()}


#: This footage's settings, now the library's for several passes (``hybridtrack.passes``, which
#: ``hybridtrack track --passes`` uses): the re-initialisation threshold on D (mm^2), the worst
#: view's weight in the final refinement, and the silhouette clean-up tuned on 1,920-px frames.
from hybridtrack.passes import FOOTAGE_FINAL_BALANCE as REAL_FINAL_BALANCE  # noqa: E402
from hybridtrack.passes import FOOTAGE_LOST_DISTANCE as REAL_LOST_DISTANCE  # noqa: E402


def _real_silhouettes(scale: float = 1.0):
    """The clean-up of 1,920-px frames at ``scale`` of that resolution (``hybridtrack.passes.footage_silhouettes``)."""
    from hybridtrack.passes import footage_silhouettes

    return footage_silhouettes(1920 * scale)


def _mean_iou(per_frame: dict) -> float:
    return float(np.nanmean([v for vals in per_frame.values() for v in vals if v is not None]))


def _all_cameras_at_least(per_frame: dict, threshold: float = 0.7) -> float:
    """The fraction of frames at which every camera's IoU is at least ``threshold``."""
    v = np.array([[np.nan if x is None else x for x in vals] for vals in per_frame.values()], dtype=float)
    return float(np.mean(np.all(np.nan_to_num(v, nan=0.0) >= threshold, axis=0)))


def _frames(text: str) -> tuple[int, int]:
    a, _, b = text.partition(":")
    try:
        return int(a or 0), int(b or 100)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--frames wants A:B, got {text!r}") from None


def shifted_principal_points(rig, specs: list[str]):
    """``rig`` with each ``"CAM:DU,DV"`` camera's principal point moved by ``(DU, DV)`` px (a
    diagnostic of a calibration file's error: ``hybridtrack.calibration_check``'s refit)."""
    from hybridtrack.calibration_check import shift_principal_point

    for spec in specs:
        try:
            name, rest = spec.split(":")
            du, dv = (float(v) for v in rest.split(","))
        except ValueError:
            raise SystemExit(f"--principal-point {spec!r}: expected CAM:DU,DV (e.g. cam03:22.0,18.6)") from None
        if name not in rig.names:
            raise SystemExit(f"--principal-point {spec!r}: no camera {name!r} (the rig has {', '.join(rig.names)})")
        rig = shift_principal_point(rig, name, (du, dv))
    return rig


def calibration_fix_for(take, frames, n: int = 24, offset: int = 0, height: int = 480) -> dict:
    """``hybridtrack track --calibration-fix auto`` on the take: the rig checked against the
    silhouettes of ``n`` frames spread over ``frames`` (moved by ``offset``), outlined at
    ``height`` px, before any multi-view step (the background estimated from the take, per-pixel
    mode, as the first pass has it; the library's default silhouette clean-up, as ``track`` has
    it: with this bench's 1920-px clean-up, closing 9 px, the check is unstable, README "The
    calibration, checked"); the camera that clearly stands out, if any, shifted in ``take.rig``.
    Returns the fix's record (its shift in full-resolution px)."""
    from hybridtrack.calibration_check import check_frames, front_end_fix
    from hybridtrack.pipeline import FrontEnd

    t0 = time.perf_counter()
    fe = FrontEnd(take, None, consistency=False, threads=2)
    picks = [f + offset for f in check_frames(*frames, n) if f + offset < frames[1]]
    fix = front_end_fix(fe, picks, height)
    take.rig = fix.apply(take.rig)
    rec = fix.to_dict()
    if fix.applied:
        rec["shift_px_full_resolution"] = [v / take.scale for v in fix.shift_px]
    rec["seconds_with_background"] = time.perf_counter() - t0
    rec["settings"] = {"frames": n, "offset": offset, "height_px": height}
    return rec


def _fix_key(rig) -> str:
    """A short digest of the rig's intrinsics: the first pass's cache is per calibration."""
    import hashlib

    return hashlib.sha1(np.concatenate([np.asarray(c.K).ravel() for c in rig]).tobytes()).hexdigest()[:8]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true",
                    help="the development loop: frames 0:30 at half resolution, two passes, no pose refinement")
    ap.add_argument("--frames", type=_frames, default=None, help="track frames A:B only (default 0:100)")
    ap.add_argument("--scale", type=float, default=None,
                    help="the videos' resolution times this (default 1; --quick 0.5: 544 x 960; the IoU is at 480 px "
                         "high either way)")
    ap.add_argument("--prior", choices=("walking", "boxing", "both"), default="walking")
    ap.add_argument("--colour", action="store_true", help="refine the second pass's masks by colour (GrabCut)")
    ap.add_argument("--one-pass", action="store_true", help="no second pass (the background and body of the first)")
    ap.add_argument("--body", choices=("fit", "estimate", "stature", "model"), default="estimate",
                    help="the second pass's body: fitted to the masks (hybridtrack.silhouette_fit), estimate_body on "
                         "the hull, the training skeleton scaled to the hull's top, or as is")
    ap.add_argument("--margin", type=float, default=0.03,
                    help="the second pass's exclusion: the first model dilated by this fraction of the image height")
    ap.add_argument("--refit", type=int, default=1,
                    help="after the second track: the body refitted to the masks over its poses, tracked again (times)")
    ap.add_argument("--no-refine-pose", dest="refine_pose", action="store_false",
                    help="keep the filter's poses (default: each pass's last track refined frame by frame to the masks, "
                         "hybridtrack.silhouette_fit)")
    ap.add_argument("--passes", type=int, choices=(2, 3, 4), default=3,
                    help="passes: each after the first estimates the background again with the previous track's model "
                         "left out of the vote")
    ap.add_argument("--refine-masks", choices=("off", "on"), default="off",
                    help="the later passes' tracker refines each frame's estimate to the masks in the loop "
                         "(hybridtrack.mask_refine.refine_to_masks, fed back into the filter); the first pass never")
    ap.add_argument("--principal-point", action="append", default=[], metavar="CAM:DU,DV",
                    help="a diagnostic: shift CAM's principal point by (DU, DV) full-resolution px before tracking "
                         "(bench/check_qca.py's refit, e.g. cam03:22.0,18.6); repeatable")
    ap.add_argument("--seed", type=int, default=0, help="the filter's seed (every pass)")
    ap.add_argument("--final-balance", type=float, default=REAL_FINAL_BALANCE,
                    help="MaskRefineConfig.after_smoother_balance (the worst view's weight when the smoothed track is "
                         f"refined to the masks again; default {REAL_FINAL_BALANCE:g}, this footage's; the library's is 0)")
    ap.add_argument("--calibration-fix", choices=("auto", "off"), default="off",
                    help="'auto': check the rig against the take's silhouettes (hybridtrack.calibration_check."
                         "front_end_fix, as 'hybridtrack track --calibration-fix auto' does) and shift the principal "
                         "point of a camera that clearly stands out, before tracking (instead of --principal-point)")
    ap.add_argument("--fix-frames", type=int, default=24, help="--calibration-fix: frames checked (default 24, as track)")
    ap.add_argument("--fix-offset", type=int, default=0,
                    help="--calibration-fix: the checked frames moved by this many frames (a subset a person could "
                         "not tell apart from the default's)")
    ap.add_argument("--fix-height", type=int, default=480, help="--calibration-fix: the outlines' height px (default 480)")
    ap.add_argument("--fresh", action="store_true", help="compute the first pass again (not from the work folder)")
    ap.add_argument("--tag", default="", help="a suffix for the results' file names (a variant's run)")
    ap.add_argument("--cache", type=Path, default=ROOT / "bench" / "work" / "real_footage",
                    help="the fetched demo, the decoded frames and the passes' caches (git-ignored)")
    ap.add_argument("--results", type=Path, default=ROOT / "bench" / "results")
    args = ap.parse_args(argv)
    args.results = args.results.resolve()
    args.argv = list(sys.argv[1:] if argv is None else argv)
    args.frames = args.frames or ((0, 30) if args.quick else (0, 100))
    args.scale = args.scale or (0.5 if args.quick else 1.0)
    if args.quick:
        args.passes, args.refine_pose = 2, False
    priors = ["boxing", "walking"] if args.prior == "both" else [args.prior]
    seq_dir = fetch(args.cache)
    work = args.cache / "work"
    t_all = time.perf_counter()
    t0 = time.perf_counter()
    seq = Sequence.open(seq_dir)
    rig_key = "" if not args.seed else f"_seed{args.seed}"
    if args.principal_point:
        seq.rig = shifted_principal_points(seq.rig, args.principal_point)
        # the cached first pass of the file's calibration is not this rig's: one cache per shift
        rig_key += "_pp" + "_".join(s.replace(":", "").replace(",", "_") for s in args.principal_point)
    take = CachedTake(seq, args.scale, work)
    print(f"[real] take at x{args.scale:g} ready in {time.perf_counter() - t0:.1f} s", flush=True)
    args.fix = None
    if args.calibration_fix == "auto":
        args.fix = calibration_fix_for(take, args.frames, args.fix_frames, args.fix_offset, args.fix_height)
        take.rig_changed = args.fix["applied"]
        print(f"[real] {args.fix['message']}", flush=True)
    runs = {}
    for p in priors:
        print(f"[real] tracking with the {p} prior", flush=True)
        runs[p] = run(take, train(p, work), work / f"out_{p}{args.tag}", args.frames, second_pass=not args.one_pass,
                      colour=args.colour, body_estimate=args.body, margin=args.margin, fresh=args.fresh,
                      refit=args.refit, refine_pose=args.refine_pose,
                      n_passes=args.passes, refine_masks=args.refine_masks, seed=args.seed, rig_key=rig_key,
                      final_balance=args.final_balance)
        report(runs, args, time.perf_counter() - t_all)  # after each prior: a long run keeps what it finished
    return 0


NOTES = "## What the sheets show"


def report(runs: dict, args, t_all: float) -> None:
    """Write ``real_footage.md``, ``.json`` and the contact sheet for the priors run so far."""
    means = {p: _mean_iou(r["ious"]) for p, r in runs.items()}
    best = max(means, key=means.get)
    r = runs[best]
    n = r["n"]
    frames = [int(f) for f in np.asarray(r["track"]["frames"])]
    picks = [frames[int(round(k))] for k in np.linspace(0, len(frames) - 1, 6)]
    args.results.mkdir(parents=True, exist_ok=True)
    suffix = ("_quick" if args.quick else "") + args.tag
    sheet = contact_sheet(r["seq"], r["track"], picks, args.results / f"real_footage_sheet{suffix}.png", r["masks"], r["body"],
                          300, r["ious"])
    cap = cap_triangulation(r["seq"], frames[::5])
    two = not args.one_pass
    lines = ["# Real footage: Pose2Sim's Demo_SinglePerson (4 x 1088/1080 x 1920, 60 fps, no empty scene)", "",
             f"`python bench/real_footage.py {' '.join(args.argv)}`".replace(" `", "`")
             + f"; frames {args.frames[0]}-{args.frames[1] - 1} ({n}), the videos at x{args.scale:g} of their resolution "
             "(the silhouettes at half of that), hybrid filter (40 particles), self-initialised, "
             f"`lost_distance` {REAL_LOST_DISTANCE:.0f}, 300 contour points per view. First pass: the background estimated "
             "from the take (per-pixel mode, `hybridtrack.background`), multi-view consistency pruning and hole filling "
             "(`hybridtrack.consistency`), the training skeleton's body."
             + (" Second pass: the background estimated again with the first track's model (dilated by 3 % of the image "
                "height) left out of the vote (step 5 of `hybridtrack.background`), "
                + {"estimate": "the body estimated from the new hull and the first track (`hybridtrack.calibrate.estimate_body`)",
                   "stature": "the training skeleton scaled to the hull's tallest top (stature only)",
                   "model": "the training skeleton's body",
                   "fit": "the body's stature and radii fitted to the new masks over the first track's poses "
                          "(`hybridtrack.silhouette_fit`)"}[args.body] + ", tracked again"
                + (", masks refined by colour (`hybridtrack.personmask`)" if args.colour else "")
                + (f"; the body then refitted to the masks over that track's poses (`silhouette_fit.fit_body_to_masks`) "
                   f"and tracked again ({args.refit}x)" if args.refit else "")
                + ("; the last track's poses refined frame by frame to the masks (`silhouette_fit.refine_poses_to_masks`, "
                   "a post-filter: the rows `*_filter_only` are the filter's own track)" if args.refine_pose else "")
                + (f"; {args.passes} passes, each later one excluding the previous (refined) track's model" if args.passes > 2 else "") + "." if two else "")
             + " No ground truth exists: the IoU is the projected cylinder model's silhouette against the mask the tracker "
             "used, at a quarter of the resolution; nothing is held out (one take; every frame is reported).", "",
             "| prior | pass | camera | mean IoU | min IoU | frames with IoU >= 0.7 |", "|---|---|---|---|---|---|"]
    for p, rr in runs.items():
        for k, pas in rr["passes"].items():
            if k == "mask_quality":
                continue
            for name, st in iou_summary(pas["ious"]).items():
                lines.append(f"| {p} | {k} | {name} | {st['mean']:.3f} | {st['min']:.3f} | "
                             f"{100 * st['fraction_at_least_0.7']:.0f} % |")
    lines += ["", "| prior | pass | mean IoU | frames with every camera >= 0.7 | first track on the new masks | "
              "frames/s (front end + tracking) | re-initialisations | mean D frames 0-74 / 75-99 (mm^2) |",
              "|---|---|---|---|---|---|---|---|"]
    for p, rr in runs.items():
        for k, pas in rr["passes"].items():
            if k == "mask_quality":
                continue
            d = np.asarray(pas["distance"])
            cross = f"{_mean_iou(pas['ious_on_new_masks']):.3f}" if "ious_on_new_masks" in pas else ""
            lines.append(f"| {p} | {k} | {_mean_iou(pas['ious']):.3f} | {100 * _all_cameras_at_least(pas['ious']):.0f} % | "
                         f"{cross} | {pas['frames_per_second']:.2f} | {pas['reinitialisations']} | "
                         f"{np.mean(d[:75]):.0f} / {np.mean(d[75:]) if len(d) > 75 else float('nan'):.0f} |")
    q = r["quality"]
    lines += ["", f"Mask quality without ground truth ({best} prior's run): per camera, the mean over every 10th frame "
              "of the mask's IoU with the reprojection of the voxels inside all four masks (25 mm voxels; 0.82-0.85 for "
              "a render's true masks at 20 mm): first pass "
              + ", ".join(f"{k} {v:.3f}" for k, v in q["first"].items() if v is not None) + "; last pass "
              + ", ".join(f"{k} {v:.3f}" for k, v in q["last"].items() if v is not None) + "."]
    body = next((v["body"] for k, v in reversed(r["passes"].items()) if isinstance(v, dict) and v.get("body")), None)
    if body:
        lines += ["", f"Body estimate: {body.get('message', '')} Factors: "
                  + ", ".join(f"{k} {v:.3f}" for k, v in body.get("factors", {}).items()) + "."]
    est = r["estimate"]
    lines += ["", f"Better prior: **{best}** (mean IoU over cameras and frames "
              + ", ".join(f"{p} {m:.3f}" for p, m in means.items()) + f"). Whole bench {t_all / 60:.1f} min "
              f"(load average {os.getloadavg()[0]:.0f} on {os.cpu_count()} cores at the end).", "",
              f"Background (last pass): {est.n_frames} frames per camera; camera noise (median step between frames) "
              + ", ".join(f"{n_}: {c.sigma:.1f}" for n_, c in est.cameras.items()) + "; pixels never seen uncovered "
              + ", ".join(f"{n_}: {100 * c.unseen_fraction:.2f} %" for n_, c in est.cameras.items()) + ".", "",
              f"Calibration check (cap centroid triangulated from the 4 views, {cap.get('frames', 0)} frames): reprojection "
              "error median / 90th percentile px " + ", ".join(f"{k}: {v[0]:.1f} / {v[1]:.1f}" for k, v in cap.items() if k != "frames")
              + " (the centroid of a cap's visible part moves with the viewpoint, so this bounds the calibration's error from above).",
              "", ("Calibration: the file's (`--calibration-fix off`)." if getattr(args, "fix", None) is None else
                   f"Calibration: `--calibration-fix auto` ({args.fix['settings']['frames']} frames, offset "
                   f"{args.fix['settings']['offset']}, outlines {args.fix['settings']['height_px']} px high, "
                   f"{args.fix['seconds_with_background']:.0f} s with the background): {args.fix['message']}. Per camera, "
                   "held-out px as calibrated -> shifted: " + ", ".join(
                       f"{c['name']} {c['held_out_px']:.1f} -> {c['held_out_shifted_px']:.1f} ({c['shift_px'][0]:+.2f}, "
                       f"{c['shift_px'][1]:+.2f})" for c in args.fix["checks"]) + "."),
              "", f"Contact sheet: `{sheet.relative_to(ROOT) if sheet.is_relative_to(ROOT) else sheet}` (frames {picks}, the {best} prior, last pass)."]
    md = args.results / f"real_footage{suffix}.md"
    # The hand-written part (what the contact sheet shows, looked at by a person) is kept.
    kept = md.read_text().partition(NOTES)[2] if md.is_file() and NOTES in md.read_text() else ""
    md.write_text("\n".join(lines) + "\n" + (f"\n{NOTES}{kept}" if kept else ""))
    summary = {p: {k: ({"per_camera": iou_summary(v["ious"]), "mean_iou": _mean_iou(v["ious"]),
                        "all_cameras_at_least_0.7": _all_cameras_at_least(v["ious"]),
                        "frames_per_second": v["frames_per_second"], "reinitialisations": v["reinitialisations"]}
                       if k != "mask_quality" else v) for k, v in rr["passes"].items()} for p, rr in runs.items()}
    if getattr(args, "fix", None) is not None:
        summary["calibration_fix"] = args.fix
    (args.results / f"real_footage{suffix}.json").write_text(json.dumps(summary, indent=1))
    print("\n".join(lines), flush=True)


if __name__ == "__main__":
    raise SystemExit(main())
