"""The library calls behind the command line: everything the CLI does is callable from here."""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

import numpy as np

from .body import BodyDimensions
from .errors import InputDataError, ModelFileError


def load_prior(path):
    from .prior import VQPCAPrior

    path = Path(path)
    if not path.exists():
        raise ModelFileError(f"{path}: model file not found (make one with 'hybridtrack train MOTION --out {path}')")
    return VQPCAPrior.load(path)


def make_tracker(prior, method="hybrid", particles=None, threads=0, seed=0, body=None, config=None,
                 body_model=None, **filter_overrides):
    """A :class:`Tracker` for ``method``; ``config`` (a TrackerConfig) gives every other setting;
    ``body_model`` (``"cylinders"``/``"rounded"``, None: the config's) the body's surface model."""
    from .tracker import Tracker, TrackerConfig

    if isinstance(body, (str, Path)):
        body = BodyDimensions.load(body)
    base = config or TrackerConfig()
    filt = dataclasses.replace(base.filter, method=method, n_particles=particles, **filter_overrides)
    cfg = dataclasses.replace(base, filter=filt, threads=threads, seed=seed,
                              body_model=base.body_model if body_model is None else body_model)
    return Tracker(cfg, prior=prior, body=body)


def check_frames(start: int, stop: int | None, n_frames: int) -> tuple[int, int]:
    """The range ``start:stop`` (``stop`` None: to the end) of a sequence of ``n_frames``, as
    tracked: ``stop`` past the end is cut to it; a range that starts past the end is an error
    that shows the range as given."""
    typed = f"{start}:{'' if stop is None else stop}"
    if start < 0 or (stop is not None and stop <= start):
        raise InputDataError(f"--frames {typed}: expected 0 <= A < B")
    if start >= n_frames:
        raise InputDataError(f"--frames {typed}: the sequence has {n_frames} frames (0:{n_frames}); "
                             f"A must be below {n_frames}")
    return start, n_frames if stop is None else min(stop, n_frames)


def track_sequence(sequence, model, out, method="hybrid", particles=None, threads=0, seed=0, start=0, stop=None,
                   body=None, init_from_ground_truth=False, overlays=None, plots=False, progress=False,
                   config=None, resume=False, overwrite=False, export=(), post_filter=None, background="auto",
                   videos=False, echo=None, body_model=None, occluders="auto", calibration_fix="off",
                   passes="1") -> dict:
    """Track a sequence folder and write ``out``; returns the summary (also in summary.json).

    An ``out`` that holds a run is refused unless ``resume`` (continue it after its last
    finished frame, with the results of an uninterrupted run) or ``overwrite`` (replace every
    output of the old run). ``export``: formats of :mod:`hybridtrack.export` to write as well
    (``("trc", "c3d")``). ``config.smoother``: the tracker's fixed-lag smoother (on by default);
    ``post_filter``: a :mod:`hybridtrack.smoothing` filter config for the whole track at the end.
    Nothing is written when the arguments are wrong.

    ``body``: a :class:`BodyDimensions`, a body file, None or ``"model"`` (the model's), or
    ``"estimate"`` (what ``hybridtrack track`` does unless told): the person's body estimated from
    the first seconds (:func:`hybridtrack.calibrate.calibrate_sequence`, self-initialised, the
    model's body when the hull is poor or the estimate does not fit better), written to
    ``OUT/body.json`` and reported in the summary under ``"body_estimate"``; a resumed run reuses
    ``OUT/body.json``. The library's default stays the model's body (bench/table2.py's Table II
    and the demo track with the training skeleton's, as they were measured).

    ``background``: ``"auto"`` (``background/``, or estimated from the take when it is missing;
    ``echo`` gets the message), ``"plate"`` or ``"estimate"``. The summary holds the IoU of the
    projected model against the masks per camera per frame (``model_iou``) and how the background
    was made (``background``); ``videos`` writes ``out/overlay_<camera>.mp4``. ``body_model``: the
    body's surface model (``"cylinders"``, the paper's and the default, or ``"rounded"``), recorded
    in the summary's config. ``occluders``: ``"auto"`` (``SEQ/occluders/``, else estimated from the
    take with 6 cameras or more: :func:`hybridtrack.occlusion.occluders_for`, ``echo`` gets what
    was found), ``"none"`` or a folder of ``<camera>.png`` masks; the summary's ``"occluders"``
    says which.

    ``calibration_fix``: ``"auto"`` checks the rig against the silhouettes of 24 frames spread
    over the range (the front end's, before any multi-view step;
    :func:`hybridtrack.calibration_check.front_end_fix`) and, only when one camera clearly
    stands out, shifts its principal point for the whole run (``echo`` gets which and why; the
    summary's ``"calibration_fix"``; a :class:`~hybridtrack.sequence.Sequence` passed in has its
    ``rig`` replaced); a rig that agrees is used as it is (the same object).
    ``"off"`` (the library's default; ``hybridtrack track``'s is ``auto``) skips the check.

    ``passes``: ``"1"`` (the library's default), ``"2"``, ``"3"`` or ``"auto"`` (``hybridtrack
    track``'s default: 3 where the background is estimated from the take, 1 with a plate or the
    sequence's own masks, so studio takes run as before). With more than one
    (:mod:`hybridtrack.passes`): the footage settings (the clean-up scaled with the frames' height,
    ``lost_distance`` 3000, 300 contour points, the worst view weighted 0.5 in the final
    refinement), and each later pass estimates the background again with the previous track's
    model left out, the body estimated from the hull (pass 2) and refitted to the masks; only the
    last pass is written. ``echo`` gets a message per pass; the summary's ``"passes"`` records
    each pass's mean IoU."""
    from .calibration_check import CALIBRATION_FIX_MODES, check_frames as fix_frames, front_end_fix
    from .evaluate import plot_joint_angles
    from .export import FORMATS, export_run
    from .overlay import iou_summary, model_mask_iou, write_overlay_videos
    from .pipeline import FrontEnd, track, write_overlays
    from .rundir import prepare_out_dir
    from .sequence import Sequence

    unknown = [f for f in export if f not in FORMATS]
    if unknown:
        raise InputDataError(f"--export {','.join(export)}: unknown format {unknown[0]!r}; choose from {', '.join(FORMATS)}")
    if calibration_fix not in CALIBRATION_FIX_MODES:
        raise InputDataError(f"calibration_fix must be one of {', '.join(CALIBRATION_FIX_MODES)}, got {calibration_fix!r}")
    seq = sequence if hasattr(sequence, "read_frame") else Sequence.open(sequence)
    check_frames(start, stop, seq.n_frames)
    from .passes import footage_config, frame_height, resolve_passes

    estimated = not getattr(seq, "has_masks", False) and (
        background == "estimate" or (background == "auto" and not getattr(seq, "has_background", True)))
    n_passes = resolve_passes(passes, estimated)
    if n_passes > 1 and not estimated:
        raise InputDataError(f"passes={passes}: more passes re-estimate the background from the take; this run "
                             "has a plate or its own masks (use passes 1 or auto)")
    prior = model if hasattr(model, "assign") else load_prior(model)
    fe = fix = None
    if calibration_fix == "auto":
        # The front end first (its background, estimated from the take or learnt from the plate,
        # does not depend on the rig); the check segments 24 frames with it before any multi-view
        # step uses the calibration, and a correction replaces the rig for everything after.
        from .tracker import TrackerConfig

        base = config or TrackerConfig()
        fe = FrontEnd(seq, base.silhouettes, base.hull, background=background, keep_masks=True, echo=echo, threads=threads)
        fix = front_end_fix(fe, fix_frames(*check_frames(start, stop, seq.n_frames)))
        if fix.applied:
            seq.rig = fix.apply(seq.rig)
            if fe.consistency is not None:
                from .consistency import MultiViewConsistency

                fe.consistency = MultiViewConsistency(seq.rig, fe.consistency.config)
        if echo is not None:
            echo(fix.message)
    estimate = None
    if isinstance(body, str) and body == "model":
        body = None
    if isinstance(body, str) and body == "estimate":
        from .calibrate import calibrate_sequence, load_estimate

        saved = Path(out) / "body.json"
        # A resumed run tracks on with the body its first part estimated (the same numbers).
        estimate = load_estimate(saved) if resume and saved.exists() else None
        if estimate is None:
            estimate = calibrate_sequence(seq, prior, frames=(start, stop), threads=threads, seed=seed,
                                          body_model=body_model or (config.body_model if config else None))
        body = estimate.body
    # The take's frame rate, where the sequence knows it, so that a prior learnt at another rate
    # is used at this one (FilterConfig.fps; hybridtrack.rate).
    rate = {} if (config is not None and config.filter.fps is not None) or getattr(seq, "fps_source", "default") == "default" \
        else {"fps": float(seq.fps)}
    if n_passes > 1:
        from .tracker import TrackerConfig

        # The footage settings go with the passes (hybridtrack.passes): the clean-up scaled with the frames' height.
        config = footage_config(config or TrackerConfig(), frame_height(seq))
    tracker = make_tracker(prior, method, particles, threads, seed, body, config=config, body_model=body_model, **rate)
    # The front end first: a take too short for its own background is refused before anything
    # is written.
    if fe is None or fe.silhouette_config != tracker.config.silhouettes or fe.hull_config != tracker.config.hull:
        fe = FrontEnd(seq, tracker.config.silhouettes, tracker.config.hull, background=background, keep_masks=True,
                      echo=echo, threads=tracker.config.threads)
    from .occlusion import occluders_for

    _, occ_info = occluders_for(fe, occluders, range(*check_frames(start, stop, seq.n_frames)))
    if echo is not None:
        echo(occ_info["message"])
    mode = prepare_out_dir(out, resume=resume, overwrite=overwrite)
    if estimate is not None:
        from .calibrate import save_body

        # Written before tracking, so that a run killed midway resumes with this body.
        save_body(estimate, Path(out) / "body.json")
    first, end = check_frames(start, stop, seq.n_frames)
    run_info = {
        "model": None if hasattr(model, "assign") else str(Path(model).resolve()),
        "body_file": None if body is None or not isinstance(body, (str, Path)) else str(Path(body).resolve()),
        "frames": {"start": first, "stop": end, "requested": f"{start}:{'' if stop is None else stop}"},
        "method": method, "particles": int(tracker.proposal.n_particles), "seed": int(seed), "threads": int(threads),
        "init_from_ground_truth": bool(init_from_ground_truth), "out_mode": mode,
        "calibration_fix": {"mode": calibration_fix, **({} if fix is None else fix.to_dict())},
    }
    records = []
    if n_passes > 1:
        from .passes import earlier_passes

        if echo is not None:
            echo(f"{n_passes} passes (the background estimated from the take): each later pass estimates it again "
                 "with the previous track's model left out")
        fe, tracker, records = earlier_passes(seq, fe, tracker, n_passes, first, end, echo=echo,
                                              threads=tracker.config.threads)
        run_info["passes"] = {"mode": str(passes), "passes": n_passes, "body": tracker.body.to_dict()}
    result, summary = track(seq, tracker, out_dir=out, start=start, stop=stop,
                            init_from_ground_truth=init_from_ground_truth, progress=progress,
                            resume=mode == "resume", run_info=run_info, post_filter=post_filter, front_end=fe)
    arrays = result.to_arrays() if len(result) else None
    summary["occluders"] = occ_info
    summary["calibration_fix"] = run_info["calibration_fix"]
    est = fe.background_estimate
    summary["background"] = {"estimated": est is not None, "frames": None if est is None else est.n_frames,
                             "method": None if est is None else est.config.method,
                             "unseen_fraction": None if est is None else est.unseen_fraction,
                             "multi_view_consistency": fe.consistency is not None}
    if arrays is not None and not seq.has_masks:
        per_frame = model_mask_iou(arrays, seq.rig, fe.masks, tracker.body)
        summary["model_iou"] = {"max_height_px": fe.masks.max_height, "summary": iou_summary(per_frame), "per_frame": per_frame}
        if n_passes > 1:
            from .passes import all_cameras_at_least, mean_iou

            last = {"pass": n_passes, "mean_iou": mean_iou(per_frame), "all_cameras_at_least_0.7": all_cameras_at_least(per_frame),
                    "reinitialisations": summary.get("reinitialisations"), "written": True}
            summary["passes"] = {**run_info["passes"], "per_pass": records + [last]}
            if echo is not None:
                echo(f"pass {n_passes} of {n_passes} (written): mean IoU {last['mean_iou']:.3f}, every camera >= 0.7 "
                     f"on {100 * last['all_cameras_at_least_0.7']:.0f} % of the frames")
    if n_passes == 1 and str(passes) != "1":
        summary["passes"] = {"mode": str(passes), "passes": 1}
    if estimate is not None:
        summary["body_estimate"] = estimate.to_dict()
    (Path(out) / "summary.json").write_text(json.dumps(summary, indent=2))
    for fmt in export:
        export_run(out, fmt)
    if videos and arrays is not None:
        write_overlay_videos(seq, arrays, out, fe.masks, tracker.body)
    if overlays or plots:
        gt = seq.ground_truth
        if overlays:
            write_overlays(seq, arrays, Path(out) / "overlays", every=overlays, gt=gt)
        if plots:
            gt_dict = None
            if gt is not None and getattr(gt, "poses", None) is not None:
                gt_dict = {"poses": np.asarray(gt.poses), "frames": np.asarray(gt.frames)}
            plot_joint_angles(arrays, gt_dict, Path(out) / "joint_angles.png")
    return summary


def comparison_table(rows: list[dict]) -> str:
    """A table like the paper's Table II from rows of method, particles, seconds, metrics.

    ``s/frame`` and ``wall fps``: the run's one definition, frames over the wall clock from the
    start of the first frame to the end of the last (the first frame's global search included);
    ``s/frame`` is its inverse."""
    head = f"{'method':<8} {'particles':>9} {'s/frame':>8} {'wall fps':>8} {'MPJPE mm':>9} {'RMSE mm':>8} {'angle deg':>9} {'>100mm':>7}"
    lines = [head, "-" * len(head)]
    for r in rows:
        m = r.get("metrics", {})
        ang = m.get("angle_rmse_deg")
        lines.append(f"{r['method']:<8} {r['particles']:>9} {r['seconds']:>8.3f} {r.get('wall_fps', float('nan')):>8.1f} "
                     f"{m.get('mpjpe_mm', float('nan')):>9.1f} {m.get('rmse_mm', float('nan')):>8.1f} "
                     f"{(float('nan') if ang is None else ang):>9.1f} {m.get('frames_over_100mm', -1):>7}")
    return "\n".join(lines)


def run_demo(out="demo_out", n_frames=60, motion="walk", threads=0, seed=0, methods=("hybrid", "icp", "pf"),
             echo=print, size=(640, 480)) -> list[dict]:
    """Generate, render, train, track with every method and compare, with no input files."""
    from .cameras import Rig
    from .mocap import procedural
    from .prior import VQPCAPrior
    from .synth import SynthConfig, render_sequence
    from .proposals import PROPOSALS

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    body = BodyDimensions()
    train = procedural.generate(motion, 200, fps=60.0, seed=seed + 1, body=body)
    test = procedural.generate(motion, n_frames, fps=60.0, seed=seed + 2, body=body)
    echo(f"[demo] generated a {motion} motion: {train.n_frames} training and {test.n_frames} test frames")
    prior = VQPCAPrior(n_regions=20, n_dims=3, random_state=seed).fit(train.poses)
    prior.body = body
    prior.save(out / "model.npz")
    echo(f"[demo] trained the motion prior (M = 20 regions, m = 3 dimensions) -> {out / 'model.npz'}")
    seq_dir = render_sequence(test, out / "sequence", rig=Rig.default(7, size), config=SynthConfig(seed=seed))
    echo(f"[demo] rendered 7 cameras x {size[0]}x{size[1]} -> {seq_dir}")
    rows = []
    for method in methods:
        summary = track_sequence(seq_dir, prior, out / method, method=method, threads=threads, seed=seed,
                                 overwrite=True)   # the demo's own folder: a second demo replaces it
        rows.append({"method": method, "particles": PROPOSALS[method]().n_particles,
                     "seconds": summary["timing"]["seconds_per_frame"],
                     "wall_fps": summary["timing"]["frames_per_second"], "metrics": summary.get("metrics", {})})
        m = summary.get("metrics", {})
        echo(f"[demo] {method}: RMSE {m.get('rmse_mm', float('nan')):.1f} mm, "
             f"{summary['timing']['frames_per_second']:.1f} frames/s")
    table = comparison_table(rows)
    (out / "comparison.txt").write_text(table + "\n")
    echo("")
    echo(table)
    echo(f"\n[demo] done in {time.perf_counter() - t0:.0f} s; outputs in {out.resolve()}")
    return rows


__all__ = ["load_prior", "make_tracker", "track_sequence", "comparison_table", "run_demo"]
