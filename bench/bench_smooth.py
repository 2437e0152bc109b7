"""Smooth motion (issue 18): how much the tracked joints jitter, against the truth's, and what the
post-hoc filters of hybridtrack.smoothing do to jitter, accuracy, joint velocities and delay.

    nice -n 10 python bench/bench_smooth.py [--quick] [--work bench/work/smooth] [--out bench/results]

Sequences are rendered by ``hybridtrack.synth.render_sequence`` from real motion capture in
../shared/data/mocap (7 cameras, 640 x 480, 60 Hz, default noise; the studio of table2.py).
Priors are trained on one actor per motion class (jogging: HDM05 bd take 001; walking: CMU 07,
the first 200 raw frames). Each filter's parameter is chosen on the *tuning* sequences (the
training actors' other takes or frames: HDM05 bd take 002, CMU 07 frames 200-517) and the
chosen settings are reported on the *held-out* sequences, actors the prior and the choice never
saw (HDM05 dg and tr, CMU 35). ``--quick``: one tuning and one held-out sequence (bd 002, dg
008), 60 frames each, a smoke run of a few minutes.

Measures, per method (hybrid, icp) and smoothing option, over the 15 joints against the mocap
joints: mean joint error (MPJPE), the worst frame's mean error, jitter = mean
|x[t+1] - 2 x[t] + x[t-1]| (mm/frame^2) against the truth's, joint-velocity RMSE (mm/s), the lag
(frames; the shift that best aligns the track with the truth) and the look-ahead each option
needs (frames of delay it adds to a live output; "all" = offline only).

Rendered sequences and tracks are cached under --work (delete it, or --force, to redo them).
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
DATA = (ROOT / ".." / "shared" / "data" / "mocap").resolve()
STEP = 2  # 120 Hz -> 60 Hz
FPS = 60.0
STUDIO = {"radius": (5000.0, 6500.0), "fill": 0.4}

# name -> (motion class, file, skeleton, raw frames, role)
SEQUENCES = {
    "jog_bd_002": ("jogging", "jogging/HDM_bd_jogLeftCircle4StepsRstart_002_120.amc", "jogging/HDM_bd.asf", (0, 247), "tune"),
    "walk_07_b": ("walking", "walking/07_05.amc", "walking/07.asf", (200, 517), "tune"),
    "jog_dg_008": ("jogging", "jogging/HDM_dg_jogLeftCircle4StepsRstart_008_120.amc", "jogging/HDM_dg.asf", (0, 203), "held-out"),
    "jog_tr_014": ("jogging", "jogging/HDM_tr_jogLeftCircle4StepsRstart_014_120.amc", "jogging/HDM_tr.asf", (0, 250), "held-out"),
    "walk_35": ("walking", "walking/35_01.amc", "walking/35.asf", (0, 358), "held-out"),
}
QUICK = ("jog_bd_002", "jog_dg_008")
PRIORS = {
    "jogging": ("jogging/HDM_bd_jogLeftCircle4StepsRstart_001_120.amc", "jogging/HDM_bd.asf", (0, 244)),
    "walking": ("walking/07_05.amc", "walking/07.asf", (0, 200)),
}
METHODS = ("hybrid", "icp")


def filter_grid():
    """Every smoothing option tried on the tuning sequences: family -> [(label, config)]."""
    from hybridtrack.smoothing import ButterworthConfig, KalmanConfig, NoFilter, SavgolConfig, SmootherConfig

    grid = {"none": [("none", NoFilter())]}
    grid["butterworth"] = [(f"butterworth {c:g} Hz", ButterworthConfig(cutoff_hz=c, order=2)) for c in (3, 4, 5, 6, 8, 10)]
    grid["savgol"] = [(f"savgol {w} frames", SavgolConfig(window=w, polyorder=2)) for w in (7, 11, 15, 19, 25, 31)]
    qs = (250, 500, 1000, 2000, 4000)
    grid["kalman"] = [(f"kalman q={q} deg/s2", KalmanConfig(process_noise_deg=q, process_noise_mm=10 * q)) for q in qs]
    grid["kalman-D"] = [(f"kalman-D q={q} deg/s2", KalmanConfig(process_noise_deg=q, process_noise_mm=10 * q,
                                                                weight_by_distance=True)) for q in qs]
    grid["kalman-causal"] = [(f"kalman causal q={q} deg/s2", KalmanConfig(process_noise_deg=q, process_noise_mm=10 * q,
                                                                          causal=True)) for q in (250, 500, 1000, 2000, 4000, 8000)]
    # The tracker's own smoother (SmootherConfig): the Kalman smoother run online, each frame
    # output `lag` frames late; lag 0 (causal, for live use) with a looser model.
    grid["in-filter"] = [(f"in-filter lag {lag}", SmootherConfig(lag=lag)) for lag in (2, 5, 10)]
    grid["in-filter"] += [(f"in-filter lag 0, q={q} deg/s2", SmootherConfig(
        lag=0, kalman=KalmanConfig(process_noise_deg=float(q), process_noise_mm=10.0 * q))) for q in (4000, 8000)]
    return grid


#: Families shown whole on the held-out sequences (their settings are design choices, not tuned).
SHOW_ALL = ("in-filter",)


def look_ahead(cfg) -> str:
    from hybridtrack.smoothing import KalmanConfig, NoFilter, SavgolConfig, SmootherConfig

    if isinstance(cfg, SmootherConfig):
        return str(cfg.lag)
    if isinstance(cfg, NoFilter) or (isinstance(cfg, KalmanConfig) and cfg.causal):
        return "0"
    if isinstance(cfg, SavgolConfig):
        return str(cfg.window // 2)
    return "all"


def log(*a):
    print(*a, flush=True)


def load_clip(path, skel, raw, n_frames=None):
    from hybridtrack.mocap import MocapClip, load_motion

    clip = load_motion(DATA / path, skeleton=DATA / skel).slice(*raw)
    k = STEP
    clip = MocapClip(name=clip.name, fps=clip.fps / k, joints=clip.joints[::k],
                     extras={n: v[::k] for n, v in clip.extras.items()},
                     poses=None if clip.poses is None else clip.poses[::k], body=clip.body, source=clip.source)
    return clip if n_frames is None else clip.slice(0, min(n_frames, clip.n_frames))


def prepare(name, work, n_frames, force):
    from hybridtrack.cameras import Rig
    from hybridtrack.synth import SynthConfig, render_sequence

    motion, path, skel, raw, role = SEQUENCES[name]
    folder = work / "sequences" / f"{name}_{n_frames or 'all'}"
    if force or not (folder / "ground_truth.npz").exists():
        clip = load_clip(path, skel, raw, n_frames)
        t0 = time.perf_counter()
        render_sequence(clip, folder, rig=Rig.default(7, (640, 480), **STUDIO), config=SynthConfig(seed=0), overwrite=True)
        log(f"  rendered {name}: {clip.n_frames} frames in {time.perf_counter() - t0:.0f} s")
    return folder


def train(motion):
    from hybridtrack.prior import VQPCAPrior

    path, skel, raw = PRIORS[motion]
    clip = load_clip(path, skel, raw)
    prior = VQPCAPrior(n_regions=20, n_dims=3, random_state=0).fit(clip.poses)
    prior.body = clip.body
    return prior


def raw_config(**changes):
    """A tracker config with the in-filter smoother off: the filter's own estimates, which the
    bench smooths itself (the tracker runs the same FixedLagSmoother on them)."""
    from hybridtrack.smoothing import SmootherConfig
    from hybridtrack.tracker import TrackerConfig

    return TrackerConfig(smoother=SmootherConfig(lag=None), **changes)


def track(seq, prior, method, out, force, config=None):
    """Track ``seq`` (cached), the smoother off unless ``config`` says otherwise: returns
    (poses, distance, frames, body, seconds per frame)."""
    from hybridtrack.api import track_sequence
    from hybridtrack.body import BodyDimensions

    if force or not (out / "track.npz").exists() or not (out / "summary.json").exists():
        track_sequence(seq, prior, out, method=method, seed=0, config=config or raw_config(), overwrite=True)
    summary = json.loads((out / "summary.json").read_text())
    with np.load(out / "track.npz") as z:
        poses, distance, frames = z["pose"], z["distance"], z["frames"]
    return poses, distance, frames, BodyDimensions.from_dict(summary["body"]), summary["timing"]["seconds_per_frame_mean"]


def truth(seq):
    with np.load(seq / "ground_truth.npz") as z:
        return np.asarray(z["joints"]), np.asarray(z["frames"]).astype(int)


def measure(joints, gt):
    from hybridtrack.smoothing import delay_frames, jitter, velocity_rmse

    err = np.linalg.norm(joints - gt, axis=2)
    per_frame = np.nanmean(err, axis=1)
    return {"mpjpe": float(np.nanmean(err)), "worst": float(np.nanmax(per_frame)), "jitter": jitter(joints),
            "jitter_truth": jitter(gt), "vel_rmse": velocity_rmse(joints, gt, FPS), "lag": delay_frames(joints, gt)}


def evaluate(runs, grid):
    """Every option on every run: rows keyed by (sequence, method, label)."""
    from dataclasses import asdict

    from hybridtrack.body import forward_kinematics
    from hybridtrack.smoothing import SmootherConfig, smooth_track

    rows = {}
    for (name, method), run in runs.items():
        for family, options in grid.items():
            for label, cfg in options:
                t0 = time.perf_counter()
                if isinstance(cfg, SmootherConfig):
                    joints = forward_kinematics(fixed_lag(run["poses"], cfg.kalman, cfg.lag), run["body"]).joints
                    record = asdict(cfg)
                else:
                    joints = smooth_track(run["poses"], cfg, FPS, run["body"], distance=run["distance"]).joints
                    record = cfg.to_dict()
                sec = time.perf_counter() - t0
                rows[(name, method, label)] = {**measure(joints, run["gt"]), "family": family,
                                               "filter_seconds": sec, "look_ahead": look_ahead(cfg),
                                               "config": record}
    return rows


def choose(rows, grid, tune):
    """Per family, the option with the lowest joint-velocity RMSE on the tuning runs (each run's
    figure relative to its unfiltered one, averaged over runs and methods)."""
    chosen = {}
    for family, options in grid.items():
        if family in SHOW_ALL:
            continue
        def score(label):
            return np.mean([rows[(n, m, label)]["vel_rmse"] / rows[(n, m, "none")]["vel_rmse"] for n in tune for m in METHODS])
        chosen[family] = min((label for label, _ in options), key=score)
    return chosen


def table(rows, names, labels, title):
    head = ["sequence", "method", "smoothing", "MPJPE mm", "worst frame mm", "jitter mm/f2 (truth)", "jitter / truth",
            "velocity RMSE mm/s", "lag frames", "look-ahead frames"]
    out = [f"### {title}", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for n in names:
        for m in METHODS:
            for label in labels:
                r = rows[(n, m, label)]
                out.append(f"| {n} | {m} | {label} | {r['mpjpe']:.1f} | {r['worst']:.1f} | {r['jitter']:.2f} ({r['jitter_truth']:.2f}) | "
                           f"{r['jitter'] / r['jitter_truth']:.2f} | {r['vel_rmse']:.0f} | {r['lag']:+.2f} | {r['look_ahead']} |")
    return out


def summary_table(rows, names, labels, title):
    """Means over sequences, per method and option."""
    out = [f"### {title}", "", "| method | smoothing | MPJPE mm | worst frame mm | jitter / truth | velocity RMSE mm/s | lag frames | look-ahead |",
           "|---|---|---|---|---|---|---|---|"]
    for m in METHODS:
        for label in labels:
            rs = [rows[(n, m, label)] for n in names]
            mean = {k: float(np.mean([r[k] for r in rs])) for k in ("mpjpe", "worst", "vel_rmse", "lag")}
            ratio = float(np.mean([r["jitter"] / r["jitter_truth"] for r in rs]))
            out.append(f"| {m} | {label} | {mean['mpjpe']:.1f} | {mean['worst']:.1f} | {ratio:.2f} | {mean['vel_rmse']:.0f} | "
                       f"{mean['lag']:+.2f} | {rs[0]['look_ahead']} |")
    return out


def track_stepped(seq, prior, out):
    """Hybrid, stepped frame by frame to read the particle set after each frame (cached): the
    poses and D as ``track`` gives them, and the weighted spread of the particles about the
    estimate per pose entry, ``(T, 25)`` (angles' differences wrapped)."""
    from hybridtrack.api import make_tracker
    from hybridtrack.pipeline import FrontEnd
    from hybridtrack.sequence import Sequence

    path = out / "stepped.npz"
    if not path.exists():
        sq = Sequence.open(seq)
        tr = make_tracker(prior, "hybrid", seed=0, config=raw_config())
        fe = FrontEnd(sq, tr.config.silhouettes, tr.config.hull)
        poses, dist, var, frames = [], [], [], []
        for i, obs, _ in fe.observations():
            r = tr.step(obs, i)
            w = tr.weights.w
            d = tr.particles - r.pose
            d[:, 3:] = -((-d[:, 3:] + np.pi) % (2 * np.pi) - np.pi)
            poses.append(r.pose)
            dist.append(r.distance)
            var.append(w @ d**2)
            frames.append(i)
        out.mkdir(parents=True, exist_ok=True)
        np.savez(path, pose=np.array(poses), distance=np.array(dist), var=np.array(var), frames=np.array(frames))
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


def fixed_lag(poses, cfg, lag, weights=None):
    from hybridtrack.smoothing import FixedLagSmoother

    fl = FixedLagSmoother(cfg, FPS, lag=lag)
    out = []
    for t, p in enumerate(poses):
        o = fl.push(p, 1.0 if weights is None else weights[t])
        if o is not None:
            out.append(o)
    return np.array(out + fl.flush())


def study(names, work, priors, n_frames, kalman_cfg, force):
    """Smoothing in the filter, the candidates, on the tuning sequences: (a) a fixed-lag Kalman
    smoother of the filter's estimates (lags 0-10), its measurements weighted equally, by D, or
    by the particle set's spread; (b) the weighted-mean estimate instead of the MAP particle;
    (c) a stronger temporal pull in the refinement (icp's refinement starts at the
    constant-velocity prediction, and the stiffness pulls each joint towards it)."""
    from hybridtrack.body import forward_kinematics
    from hybridtrack.refine import RefineConfig
    from hybridtrack.smoothing import distance_weights
    from hybridtrack.tracker import FilterConfig

    rows = {}
    r_ang = np.radians(kalman_cfg.measurement_noise_deg) ** 2
    r = np.r_[[kalman_cfg.measurement_noise_mm**2] * 3, [r_ang] * 22]
    for name in names:
        motion = SEQUENCES[name][0]
        seq = work / "sequences" / f"{name}_{n_frames or 'all'}"
        gt_all, gt_frames = truth(seq)
        tag = f"{name}_{n_frames or 'all'}"
        st = track_stepped(seq, priors[motion], work / "runs" / f"{tag}_hybrid_stepped")
        poses, _, frames, body, _ = track(seq, priors[motion], "hybrid", work / "runs" / f"{tag}_hybrid", False)
        same = bool(np.array_equal(st["pose"], poses))
        lookup = {int(f): i for i, f in enumerate(gt_frames)}
        gt = gt_all[[lookup[int(f)] for f in frames]]
        base = {"hybrid": poses}
        variants = {"hybrid estimate=mean": ("hybrid", raw_config(filter=FilterConfig(estimate="mean"))),
                    "icp": ("icp", raw_config()),
                    "icp stiffness 20": ("icp", raw_config(refine=RefineConfig(stiffness=20.0))),
                    "icp stiffness 60": ("icp", raw_config(refine=RefineConfig(stiffness=60.0)))}
        for label, (method, cfg) in variants.items():
            out = work / "runs" / f"{tag}_{label.replace(' ', '_').replace('=', '-')}"
            if force or not (out / "track.npz").exists():
                from hybridtrack.api import track_sequence

                track_sequence(seq, priors[motion], out, method=method, seed=0, config=cfg, overwrite=True)
            with np.load(out / "track.npz") as z:
                base[label] = z["pose"]
        for label, p in base.items():
            rows[(name, label, "none")] = measure(forward_kinematics(p, body).joints, gt)
        w_d = distance_weights(st["distance"])
        # The particles' spread as extra measurement variance: R = r + var  =>  w = r / (r + var).
        w_s = r / (r + st["var"])
        for lag in (0, 2, 5, 10):
            for wl, w in (("equal", None), ("by D", w_d), ("by particle spread", w_s)):
                j = forward_kinematics(fixed_lag(poses, kalman_cfg, lag, w), body).joints
                rows[(name, "hybrid", f"fixed lag {lag}, weights {wl}")] = measure(j, gt)
            for label in ("icp", "icp stiffness 20", "hybrid estimate=mean"):
                j = forward_kinematics(fixed_lag(base[label], kalman_cfg, lag), body).joints
                rows[(name, label, f"fixed lag {lag}, weights equal")] = measure(j, gt)
        log(f"  study {name}: stepped hybrid identical to track: {same}; particle spread median "
            f"{np.degrees(np.sqrt(np.median(st['var'][:, 3:]))):.2f} deg, {np.sqrt(np.median(st['var'][:, :3])):.1f} mm")
    return rows


def study_table(rows, names):
    keys = sorted({(v, o) for (_, v, o) in rows}, key=lambda k: (k[0], k[1] != "none", k[1]))
    out = ["### Smoothing in the filter: candidates (tuning sequences, mean over sequences)", "",
           "| tracker | smoothing | MPJPE mm | worst frame mm | jitter / truth | velocity RMSE mm/s | lag frames |",
           "|---|---|---|---|---|---|---|"]
    for v, o in keys:
        rs = [rows[(n, v, o)] for n in names if (n, v, o) in rows]
        ratio = np.mean([r["jitter"] / r["jitter_truth"] for r in rs])
        out.append(f"| {v} | {o} | {np.mean([r['mpjpe'] for r in rs]):.1f} | {np.mean([r['worst'] for r in rs]):.1f} | "
                   f"{ratio:.2f} | {np.mean([r['vel_rmse'] for r in rs]):.0f} | {np.mean([r['lag'] for r in rs]):+.2f} |")
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="two sequences of 60 frames: a smoke run")
    ap.add_argument("--frames", type=int, default=None, help="at most this many frames per sequence (60 Hz)")
    ap.add_argument("--work", default=str(ROOT / "bench" / "work" / "smooth"))
    ap.add_argument("--out", default=str(ROOT / "bench" / "results"))
    ap.add_argument("--force", action="store_true", help="render and track again")
    ap.add_argument("--study", action="store_true",
                    help="also measure the candidates for smoothing in the filter on the tuning sequences")
    args = ap.parse_args(argv)
    if not DATA.exists():
        sys.exit(f"the mocap data is not at {DATA}")
    t_start = time.perf_counter()
    work, out = Path(args.work), Path(args.out)
    work.mkdir(parents=True, exist_ok=True)
    out.mkdir(parents=True, exist_ok=True)
    names = list(QUICK) if args.quick else list(SEQUENCES)
    n_frames = args.frames or (60 if args.quick else None)
    tune = [n for n in names if SEQUENCES[n][4] == "tune"]
    held = [n for n in names if SEQUENCES[n][4] == "held-out"]
    log(f"bench_smooth: {'quick' if args.quick else 'full'}; tuning {tune}, held out {held}; "
        f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    priors = {}
    runs = {}
    for name in names:
        motion = SEQUENCES[name][0]
        seq = prepare(name, work, n_frames, args.force)
        if motion not in priors:
            priors[motion] = train(motion)
        gt, gt_frames = truth(seq)
        for method in METHODS:
            t0 = time.perf_counter()
            poses, distance, frames, body, spf = track(seq, priors[motion], method,
                                                       work / "runs" / f"{name}_{n_frames or 'all'}_{method}", args.force)
            lookup = {int(f): i for i, f in enumerate(gt_frames)}
            runs[(name, method)] = {"poses": poses, "distance": distance, "body": body, "seconds_per_frame": spf,
                                    "gt": gt[[lookup[int(f)] for f in frames]]}
            log(f"  {name} {method}: {len(poses)} frames, {spf:.3f} s/frame ({time.perf_counter() - t0:.0f} s)")
    # The tracker's own default (the smoother on, lag 5) on one tuning sequence, against the bench's
    # post-hoc run of the same fixed-lag smoother on the raw estimates.
    from hybridtrack.body import forward_kinematics
    from hybridtrack.smoothing import SmootherConfig
    from hybridtrack.tracker import TrackerConfig

    name = tune[0] if tune else names[0]
    seq = work / "sequences" / f"{name}_{n_frames or 'all'}"
    default = track(seq, priors[SEQUENCES[name][0]], "hybrid", work / "runs" / f"{name}_{n_frames or 'all'}_hybrid_default",
                    args.force, config=TrackerConfig())
    raw = runs[(name, "hybrid")]
    posthoc = forward_kinematics(fixed_lag(raw["poses"], SmootherConfig().kalman, SmootherConfig().lag), raw["body"]).joints
    check = float(np.nanmax(np.abs(forward_kinematics(default[0], default[3]).joints - posthoc)))
    log(f"  default track (lag {SmootherConfig().lag}) on {name} against the post-hoc fixed-lag smoother: "
        f"max joint difference {check:.2e} mm")
    grid = filter_grid()
    rows = evaluate(runs, grid)
    chosen = choose(rows, grid, tune)
    log("chosen on the tuning sequences: " + ", ".join(f"{f}: {l}" for f, l in chosen.items()))
    all_labels = [label for opts in grid.values() for label, _ in opts]
    picked = [label for f in grid for label in ([l for l, _ in grid[f]] if f in SHOW_ALL else [chosen[f]])]
    lines = ["# Smooth motion: jitter, accuracy and delay of the tracked joints", "",
             f"Made by `python bench/bench_smooth.py{' --quick' if args.quick else ''}`. Sequences rendered by "
             "`hybridtrack.synth.render_sequence` from real mocap (7 cameras, 640 x 480, 60 Hz, default noise). "
             "Priors: jogging trained on HDM05 bd take 001, walking on CMU 07 raw frames 0-200. Tuning sequences "
             f"(the filters' parameters chosen here): {', '.join(tune)}. Held out (other actors, never used to choose): "
             f"{', '.join(held)}. Every method self-initialised, seed 0.", "",
             "Jitter: mean |x[t+1] - 2x[t] + x[t-1]| over the 15 joints (mm/frame^2); the truth's in brackets. "
             "Velocity RMSE: joint velocities (first differences x 60) against the truth's. Lag: the shift (frames) "
             "that best aligns the track with the truth (> 0: late). Look-ahead: the frames of future a filter needs "
             "(the delay it adds to a live output; 'all': offline only).", "",
             "Each family's parameter was chosen by the lowest velocity RMSE on the tuning sequences (relative to "
             "the unfiltered track, averaged over runs): " + "; ".join(f"{f}: **{l}**" for f, l in chosen.items()) + ". "
             "In-filter: the tracker's own fixed-lag smoother (`SmootherConfig`, Kalman q = 2000 deg/s^2, 20000 "
             "mm/s^2), each frame's output `lag` frames late, here run on the raw tracks (the tracker runs the same "
             "`FixedLagSmoother` as the frames come; `hybridtrack track` with its defaults on "
             f"{name} gives the same joints to {check:.1e} mm).", ""]
    if held:
        lines += summary_table(rows, held, picked, "Held-out sequences, mean over sequences (the chosen settings)") + [""]
        lines += table(rows, held, picked, "Held-out sequences, each") + [""]
    lines += summary_table(rows, tune, all_labels, "Tuning sequences, every setting tried (mean over sequences)") + [""]
    if args.study:
        from hybridtrack.smoothing import filter_from_dict

        kalman = filter_from_dict(rows[(tune[0], METHODS[0], chosen["kalman"])]["config"])
        srows = study(tune, work, priors, n_frames, kalman, args.force)
        lines += study_table(srows, tune) + [""]
    (out / "smooth.md").write_text("\n".join(lines) + "\n")
    txt = [f"bench_smooth ({'quick' if args.quick else 'full'}), {time.strftime('%Y-%m-%d %H:%M')}, "
           f"{os.cpu_count()} cores, {time.perf_counter() - t_start:.0f} s in all (renders and tracks cached in --work "
           "are reused; s/frame below is from the run that made each track)"]
    txt += [f"track {n} {m}: {len(r['poses'])} frames, {r['seconds_per_frame']:.3f} s/frame" for (n, m), r in runs.items()]
    for (n, m, label), r in sorted(rows.items()):
        txt.append(f"{n:12s} {m:6s} {label:28s} mpjpe {r['mpjpe']:6.1f} worst {r['worst']:6.1f} jitter {r['jitter']:6.2f} "
                   f"(truth {r['jitter_truth']:5.2f}) vel {r['vel_rmse']:6.0f} lag {r['lag']:+.2f} "
                   f"filter {r['filter_seconds'] * 1e3:.0f} ms")
    (out / "smooth.txt").write_text("\n".join(txt) + "\n")
    log(f"wrote {out / 'smooth.md'} ({time.perf_counter() - t_start:.0f} s)")


if __name__ == "__main__":
    main()
