"""The tracker's in-loop refinement to the masks (``TrackerConfig.refine_masks``) on renders with
ground truth: does it help or hurt the joint error?

    nice -n 10 python bench/bench_mask_refine.py [--quick] [--motions walking,punches] [--cameras 7,3]
                                                 [--frames 40] [--seeds 0,1] [--tag mask_refine_real4]

Real motion capture (bench/robustness.py's clips: the prior trained on another actor than the
test, held out), rendered by ``hybridtrack.synth`` (its true masks; the studio rig of
bench/robustness.py, 640 x 480, 60 Hz), the hull computed from the masks (150 contour points per
view, the tracker's default) for 7 cameras and for a 3-camera subset (a loose hull, where the
masks' outline says most). The observations and the masks are cached under ``--work``. Then the
hybrid filter (40 particles, self-initialised, the test actor's body) tracks each take with the
refinement off and on (``MaskRefineConfig(mode="on")``, its defaults: nothing was tuned on these
renders), over ``--seeds``. Reported: mean joint error (MPJPE, mm) of the filter's own
estimates (the refined ones where it is on), the worst frame, the projected model's mean IoU
against the masks, and the refinement's CPU ms per frame (this process's CPU time around the
step, all threads; the tracker's wall-clock share is in ``FrameResult.timings["mask_refine"]``).
Results: ``bench/results/<tag>.md`` and ``.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "python"))
sys.path.insert(0, str(ROOT / "bench"))

import robustness as rb  # noqa: E402


def takes(motion: str, n_frames: int, cameras: tuple[int, ...], work: Path):
    """``{n_cameras: (rig, [(frame, Observation)], [masks per frame])}``, the test clip and the prior."""
    from hybridtrack.cameras import Rig
    from hybridtrack.frames import Observation
    from hybridtrack.hull import HullConfig, visual_hull
    from hybridtrack.synth import Renderer, SynthConfig, body_scale

    train, test = rb.clips(motion, work)
    prior = rb.train_prior(train)
    rig = Rig.default(rb.N_CAMERAS, rb.SIZE, **rb.STUDIO)
    names = list(rig.names)
    out = {}
    path = work / f"maskrefine_{motion}_{n_frames}.npz"
    if not path.exists():
        renderer = Renderer(rig, SynthConfig(noise="none", seed=0), scale=body_scale(test.joints))
        frames = [renderer.render_frame(test.joints[t], {k: v[t] for k, v in test.extras.items()}, t).masks
                  for t in range(n_frames)]
        np.savez_compressed(path, names=np.array(names),
                            masks=np.packbits(np.stack([[f[n] for n in names] for f in frames]), axis=-1))
    with np.load(path) as f:
        packed = f["masks"]
    w = rb.SIZE[0]
    masks = [{n: np.unpackbits(packed[t, i], axis=-1, count=w).astype(bool) for i, n in enumerate(names)}
             for t in range(n_frames)]
    for k in cameras:
        sub = rig if k == len(names) else rig.subset([names[i] for i in
                                                      np.round(np.linspace(0, len(names), k, endpoint=False)).astype(int)])
        ms = [{n: m[n] for n in sub.names} for m in masks]
        obs_path = work / f"maskrefine_obs_{motion}_{n_frames}_{k}.npz"
        if not obs_path.exists():
            obs = []
            for m in ms:
                h = visual_hull(m, sub, HullConfig(points_per_view=150))
                obs.append(Observation(h.points, h.normals))
            np.savez(obs_path, **rb._pack(obs))
        with np.load(obs_path) as f:
            obs = rb._unpack({key: f[key] for key in ("counts", "points", "normals")})
        out[k] = (sub, list(enumerate(obs)), ms)
    return out, test, prior


def run_one(prior, body, rig, items, masks, gt, seed, mode, threads):
    from hybridtrack.api import make_tracker
    from hybridtrack.overlay import MaskStore, iou_summary, model_mask_iou
    from hybridtrack.pipeline import track
    from hybridtrack.mask_refine import MaskRefineConfig, mask_source
    from hybridtrack.tracker import TrackerConfig

    store = MaskStore()
    for t, m in enumerate(masks):
        for n, a in m.items():
            store.put(t, n, a.astype(np.uint8))
    config = TrackerConfig(refine_masks=MaskRefineConfig(mode=mode))
    tracker = make_tracker(prior, "hybrid", threads=threads, seed=seed, body=body, config=config)
    source = mask_source(store, rig)
    cpu0 = time.process_time()
    result, _ = track(items, tracker, masks=source if mode != "off" else None)
    cpu_all = time.process_time() - cpu0
    joints = np.stack([r.joints for r in result.frames])
    err = np.linalg.norm(joints - gt[: len(joints)], axis=2).mean(axis=1)
    arrays = {"frames": np.arange(len(result.frames)), "pose": np.stack([r.pose for r in result.frames])}
    per = model_mask_iou(arrays, rig, store, tracker.body)
    ious = [v for vals in per.values() for v in vals if v is not None]
    wall = [r.timings.get("mask_refine") for r in result.frames if "mask_refine" in r.timings]
    return {"mpjpe": float(err.mean()), "worst": float(err.max()), "over100": int((err > 100).sum()),
            "iou": float(np.mean(ious)), "cpu_s_per_frame": cpu_all / len(items),
            "refine_wall_ms": float(1e3 * np.mean(wall)) if wall else None,
            "reinit": int(sum(r.reinitialised for r in result.frames)) - 1}


def speed(prior, test, rig, items, masks, n: int = 10) -> dict:
    """CPU ms per frame (one thread, ``time.process_time``) of ``refine_to_masks`` from the filter's
    poses of a run with the refinement off, on ``n`` frames: with the search's shared base pose
    (what the tracker does), without it, and of the Python post-filter ``refine_poses_to_masks``
    (OpenCV renders) on the same frames; and the IoU each reaches."""
    from hybridtrack.api import make_tracker
    from hybridtrack.body import JointLimits
    from hybridtrack.overlay import MaskStore
    from hybridtrack.pipeline import track
    from hybridtrack.mask_refine import FrameMasks, MaskRefineConfig, refine_to_masks
    from hybridtrack.silhouette_fit import refine_poses_to_masks

    tracker = make_tracker(prior, "hybrid", threads=1, seed=0, body=test.body)
    result, _ = track(items, tracker)
    poses = np.stack([r.pose for r in result.frames])
    pick = np.linspace(1, len(poses) - 1, n).astype(int)
    store = MaskStore()
    for t in pick:
        for name, a in masks[t].items():
            store.put(int(t), name, a.astype(np.uint8))
    fms = {int(t): FrameMasks(rig, {c.name: store.get(int(t), c.name) for c in rig}) for t in pick}
    cfg, lim, out = MaskRefineConfig(mode="on"), JointLimits(), {}
    for label, shared in (("kernel, shared base", True), ("kernel, no shared base", False)):
        t0, after = time.process_time(), []
        for t in pick:
            after.append(refine_to_masks(poses[t], fms[int(t)], test.body, lim, cfg, threads=1,
                                         shared_base=shared)[1]["iou_after"])
        out[label] = {"cpu_ms_per_frame": 1e3 * (time.process_time() - t0) / n, "iou_after": float(np.mean(after))}
    ms = [{c.name: store.get(int(t), c.name) for c in rig} for t in pick]
    t0 = time.process_time()
    _, before, after = refine_poses_to_masks(poses[pick], ms, rig, test.body, lim)
    out["python post-filter (refine_poses_to_masks)"] = {"cpu_ms_per_frame": 1e3 * (time.process_time() - t0) / n,
                                                         "iou_after": float(np.nanmean(after))}
    out["before"] = float(np.nanmean(before))
    return out


def no_plate(work: Path, cameras: tuple[int, ...], n_frames: int = 40) -> list[str]:
    """Renders with no empty-scene frames (the background estimated from the take, the path
    ``auto`` turns the refinement on for): a procedural walk (30 Hz, 320 x 240, the default rig),
    the prior trained on another procedural walk (other seed), tracked by ``track_sequence``
    with ``refine_masks`` off and ``auto``; the joint error and the mean IoU."""
    from hybridtrack.api import track_sequence
    from hybridtrack.cameras import Rig
    from hybridtrack.mocap import procedural
    from hybridtrack.prior import VQPCAPrior
    from hybridtrack.mask_refine import MaskRefineConfig
    from hybridtrack.synth import SynthConfig, render_sequence
    from hybridtrack.tracker import TrackerConfig

    prior = VQPCAPrior(n_regions=8, n_dims=3, random_state=0).fit(procedural.generate("walk", 120, fps=30.0, seed=6).poses)
    lines = ["| cameras | refinement | MPJPE mm | mean IoU | refinement wall ms/frame |", "|---|---|---|---|---|"]
    for k in cameras:
        seq = work / f"noplate_walk_{k}"
        if not (seq / "ground_truth.npz").exists():
            clip = procedural.generate("walk", n_frames, fps=30.0, seed=5 + k)
            render_sequence(clip, seq, rig=Rig.default(k, (320, 240)), config=SynthConfig(size=(320, 240), seed=2, n_background=0))
        for mode in ("off", "auto"):
            s = track_sequence(seq, prior, work / f"noplate_out_{k}_{mode}", threads=1, overwrite=True,
                               config=TrackerConfig(refine_masks=MaskRefineConfig(mode=mode)))
            ious = [x for v in s["model_iou"]["per_frame"].values() for x in v if x is not None]
            ms = s["timing"]["stages_ms_mean"].get("mask_refine")
            lines.append(f"| {k} | {mode} | {s['metrics']['mpjpe_mm']:.1f} | {np.mean(ious):.3f} | "
                         + ("" if ms is None else f"{ms:.0f}") + " |")
            print(lines[-1], flush=True)
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="walking, 3 cameras, 20 frames, one seed")
    ap.add_argument("--motions", default="walking,punches")
    ap.add_argument("--cameras", default="7,3")
    ap.add_argument("--frames", type=int, default=40)
    ap.add_argument("--seeds", default="0,1")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--work", default=str(ROOT / "bench" / "work" / "robustness"))
    ap.add_argument("--out", default=str(ROOT / "bench" / "results"))
    ap.add_argument("--tag", default="mask_refine_real4")
    ap.add_argument("--no-plate", action="store_true",
                    help="only renders with no empty-scene frames (the background estimated, where 'auto' refines): "
                         "procedural walks, --cameras, tracked by track_sequence, refinement off and auto")
    ap.add_argument("--speed", action="store_true",
                    help="only the step's CPU time: refine_to_masks with and without the shared base pose, and the "
                         "Python post-filter, on 10 frames of the first motion and each --cameras (one thread)")
    args = ap.parse_args(argv)
    if args.quick:
        args.motions, args.cameras, args.frames, args.seeds = "walking", "3", 20, "0"
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    rows = []
    t_all = time.perf_counter()
    if args.no_plate:
        lines = [f"# Renders with no empty-scene frames (`python bench/bench_mask_refine.py {' '.join(sys.argv[1:] if argv is None else argv)}`)",
                 "", "A procedural walk, 40 frames at 30 Hz, 320 x 240, the default rig; the background estimated from the "
                 "take; the prior trained on another procedural walk (held out: another seed); `track_sequence` with "
                 "`refine_masks` off and auto (on here: the background was estimated); smoothed track (the default lag).", ""]
        lines += no_plate(work, tuple(int(c) for c in args.cameras.split(",")))
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / f"{args.tag}_noplate.md").write_text("\n".join(lines) + "\n")
        return 0
    if args.speed:
        motion = args.motions.split(",")[0]
        data, test, prior = takes(motion, args.frames, tuple(int(c) for c in args.cameras.split(",")), work)
        lines = [f"# CPU time of the refinement step (`python bench/bench_mask_refine.py {' '.join(sys.argv[1:] if argv is None else argv)}`)",
                 "", f"{motion}, 10 frames, the filter's poses (refinement off) refined to the renderer's masks (640 x 480), "
                 "one thread, `time.process_time`.", "",
                 "| cameras | search | CPU ms per frame | mean IoU before -> after |", "|---|---|---|---|"]
        for k, (rig, items, masks) in data.items():
            sp = speed(prior, test, rig, items, masks)
            for label, v in sp.items():
                if label != "before":
                    lines.append(f"| {k} | {label} | {v['cpu_ms_per_frame']:.0f} | {sp['before']:.3f} -> {v['iou_after']:.3f} |")
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / f"{args.tag}_speed.md").write_text("\n".join(lines) + "\n")
        print("\n".join(lines))
        return 0
    for motion in args.motions.split(","):
        data, test, prior = takes(motion, args.frames, tuple(int(c) for c in args.cameras.split(",")), work)
        for k, (rig, items, masks) in data.items():
            for seed in (int(s) for s in args.seeds.split(",")):
                for mode in ("off", "on"):
                    r = run_one(prior, test.body, rig, items, masks, test.joints, seed, mode, args.threads)
                    r.update(motion=motion, cameras=k, seed=seed, mode=mode)
                    rows.append(r)
                    print(f"[mask-refine] {motion} {k} cams seed {seed} {mode}: MPJPE {r['mpjpe']:.1f} mm, worst "
                          f"{r['worst']:.1f}, IoU {r['iou']:.3f}, CPU {1e3 * r['cpu_s_per_frame']:.0f} ms/frame"
                          + (f", refinement {r['refine_wall_ms']:.0f} ms wall" if r["refine_wall_ms"] else ""), flush=True)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / f"{args.tag}.json").write_text(json.dumps(rows, indent=1))
    lines = [f"# In-loop refinement to the masks on renders (`python bench/bench_mask_refine.py {' '.join(sys.argv[1:] if argv is None else argv)}`)",
             "", f"{args.frames} frames at 60 Hz per take, hybrid 40 particles, self-initialised, the test actor's body, "
             "the renderer's true masks; the filter's own estimates. Held out: the test actors never train the prior; "
             "nothing of the refinement was tuned on these renders.", "",
             "| motion | cameras | refinement | MPJPE mm (mean over seeds) | per seed | worst frame mm | IoU | CPU ms/frame (whole step) | refinement wall ms/frame |",
             "|---|---|---|---|---|---|---|---|---|"]
    keys = sorted({(r["motion"], r["cameras"], r["mode"]) for r in rows}, key=lambda x: (x[0], -x[1], x[2] != "off"))
    for m, k, mode in keys:
        rr = [r for r in rows if (r["motion"], r["cameras"], r["mode"]) == (m, k, mode)]
        wall = [r["refine_wall_ms"] for r in rr if r["refine_wall_ms"]]
        seeds = " / ".join(f"{r['mpjpe']:.1f}" for r in rr)
        lines.append(f"| {m} | {k} | {mode} | {np.mean([r['mpjpe'] for r in rr]):.1f} | {seeds} | "
                     f"{np.mean([r['worst'] for r in rr]):.0f} | {np.mean([r['iou'] for r in rr]):.3f} | "
                     f"{1e3 * np.mean([r['cpu_s_per_frame'] for r in rr]):.0f} | "
                     + (f"{np.mean(wall):.0f} |" if wall else " |"))
    lines += ["", f"Whole bench {(time.perf_counter() - t_all) / 60:.1f} min (load {os.getloadavg()[0]:.0f} on {os.cpu_count()} cores)."]
    (out / f"{args.tag}.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
