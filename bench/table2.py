"""Reproduce the paper's Table II on real human motion (issue 7), and report the performance.

    python bench/table2.py [--quick] [--seeds 3] [--work bench/work] [--out bench/results]

For each motion class a test sequence is rendered with the project's own renderer from real
motion capture in ../shared/data/mocap (7 cameras, 640 x 480, 60 Hz, default noise), a motion
prior is trained on ~100 other frames of the same actor (never the test frames), and each method
tracks the sequence self-initialised (no ground truth at the start). Stochastic methods run over
several seeds: mean +- std. Results: bench/results/table2.md and table2.json, fig7_error_per_sequence.png,
fig8_error_vs_regions.png. Rendered sequences are cached under --work.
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

# motion -> (train file, skeleton, raw frames), (test file, skeleton, raw frames); the data is 120 Hz,
# every 2nd frame is kept (60 Hz), so 200 raw frames are the paper's ~100 training frames.
SPLITS = {
    "walking": {"train": ("walking/07_05.amc", "walking/07.asf", (0, 200)),
                "test": ("walking/07_05.amc", "walking/07.asf", (200, 517))},
    "jogging": {"train": ("jogging/HDM_bd_jogLeftCircle4StepsRstart_001_120.amc", "jogging/HDM_bd.asf", (0, 244)),
                "test": ("jogging/HDM_bd_jogLeftCircle4StepsRstart_002_120.amc", "jogging/HDM_bd.asf", (0, 247))},
    # The kata opens with ~200 raw frames of standing still: training starts at the first punches.
    "boxing": {"train": ("boxing/135_06.amc", "boxing/135.asf", (200, 440)),
               "test": ("boxing/135_06.amc", "boxing/135.asf", (440, 1040))},
}
PAPER = {  # Table II of the paper: seconds per frame and RMSE (mm), MATLAB, 2008
    "hybrid": {"particles": 40, "seconds": {"walking": 15, "jogging": 14, "boxing": 17},
               "rmse": {"walking": 8.57, "jogging": 16.77, "boxing": 30.75}},
    "icp": {"particles": 1, "seconds": {"walking": 3, "jogging": 2, "boxing": 2},
            "rmse": {"walking": 13.56, "jogging": 666.56, "boxing": 587.75}},
    "pf": {"particles": 1000, "seconds": {"walking": 250, "jogging": 256, "boxing": 271},
           "rmse": {"walking": 32.45, "jogging": 48.82, "boxing": 137.69}},
    "apf": {"particles": "200 x 5"},
}
STEP = 2  # 120 Hz -> 60 Hz
# The jog runs a circle ~1.4 m from the centre: a HumanEva-sized rig (cameras 2.5-4 m out) loses
# it in several views, so every motion is filmed in a wider studio (cameras 5-6.5 m out, a
# standing person 40% of the image height, ~190 px).
STUDIO = {"radius": (5000.0, 6500.0), "fill": 0.4}


def log(*a):
    print(*a, flush=True)


def every(clip, k):
    from hybridtrack.mocap import MocapClip

    return MocapClip(name=clip.name, fps=clip.fps / k, joints=clip.joints[::k],
                     extras={n: v[::k] for n, v in clip.extras.items()},
                     poses=None if clip.poses is None else clip.poses[::k], body=clip.body, source=clip.source)


def load(spec):
    from hybridtrack.mocap import load_motion

    path, skel, (a, b) = spec
    clip = load_motion(DATA / path, skeleton=DATA / skel)
    return every(clip.slice(a, b), STEP)


def prepare(motion, work, regions=20, dims=3, force=False):
    """Render the test sequence (cached) and train the prior; returns (seq_dir, prior, split text)."""
    from hybridtrack.cameras import Rig
    from hybridtrack.prior import VQPCAPrior
    from hybridtrack.synth import SynthConfig, render_sequence

    split = SPLITS[motion]
    train, test = load(split["train"]), load(split["test"])
    prior = VQPCAPrior(n_regions=regions, n_dims=dims, random_state=0).fit(train.poses)
    prior.body = train.body
    seq = work / motion
    if force or not (seq / "ground_truth.npz").exists():
        t0 = time.perf_counter()
        render_sequence(test, seq, rig=Rig.default(7, (640, 480), **STUDIO), config=SynthConfig(seed=0))
        log(f"  rendered {motion}: {test.n_frames} frames in {time.perf_counter() - t0:.0f} s")
    text = (f"train {split['train'][0]} raw frames {split['train'][2][0]}:{split['train'][2][1]} "
            f"({train.n_frames} frames at 60 Hz); test {split['test'][0]} raw frames "
            f"{split['test'][2][0]}:{split['test'][2][1]} ({test.n_frames} frames at 60 Hz)")
    return seq, prior, text


def track(seq, prior, method, seed, out, threads=0, particles=None, stop=None):
    from hybridtrack.api import track_sequence

    s = track_sequence(seq, prior, out, method=method, particles=particles, threads=threads, seed=seed, stop=stop,
                       overwrite=True)   # the bench's own work folder
    return {"seconds": s["timing"]["seconds_per_frame_mean"], "tracking_seconds": s["timing"]["tracking_seconds_mean"],
            "front_end_seconds": s["timing"]["front_end_seconds_mean"], **s["metrics"],
            "reinitialisations": s.get("reinitialisations", 0),
            # What track's default occluder estimate found (nothing stands in front of these people).
            "occluders": s.get("occluders", {}).get("pixels", {}),
            "occluder_cpu_seconds": s.get("occluders", {}).get("cpu_seconds")}


def mean_std(rows, key):
    v = np.array([r[key] for r in rows], dtype=float)
    return float(v.mean()), float(v.std())


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--work", default=str(ROOT / "bench" / "work"))
    ap.add_argument("--out", default=str(ROOT / "bench" / "results"))
    ap.add_argument("--motions", default="walking,jogging,boxing")
    ap.add_argument("--methods", default="hybrid,icp,pf,apf")
    ap.add_argument("--quick", action="store_true", help="one seed, 60 frames: a smoke run")
    ap.add_argument("--no-fig8", action="store_true")
    ap.add_argument("--report-only", action="store_true", help="rewrite table2.md and the figures from table2.json")
    args = ap.parse_args(argv)
    if not DATA.exists():
        sys.exit(f"the mocap data is not at {DATA}")
    work, out = Path(args.work), Path(args.out)
    if args.report_only:
        results = json.loads((out / "table2.json").read_text())
        motions = list(results["splits"])
        methods = sorted({k.split("/")[1] for k in results["runs"]}, key=["hybrid", "icp", "pf", "apf"].index)
        write_report(results, out, motions, methods)
        return
    work.mkdir(parents=True, exist_ok=True)
    out.mkdir(parents=True, exist_ok=True)
    seeds = [0] if args.quick else list(range(args.seeds))
    stop = 60 if args.quick else None
    motions, methods = args.motions.split(","), args.methods.split(",")
    results = {"splits": {}, "runs": {}, "machine": {"cores": os.cpu_count()}}
    priors = {}
    for motion in motions:
        log(f"== {motion}")
        seq, prior, text = prepare(motion, work)
        priors[motion] = (seq, prior)
        results["splits"][motion] = text
        for method in methods:
            runs = []
            # icp is deterministic; the slow full-space filters get at most two seeds.
            for seed in ([0] if method == "icp" else seeds[:2] if method in ("pf", "apf") else seeds):
                r = track(seq, prior, method, seed, work / "runs" / f"{motion}_{method}_{seed}", stop=stop)
                runs.append(r)
                log(f"  {method:6s} seed {seed}: RMSE {r['rmse_mm']:.1f} mm, MPJPE {r['mpjpe_mm']:.1f} mm, "
                    f">100mm {r['frames_over_100mm']}, {r['seconds']:.3f} s/frame")
            results["runs"][f"{motion}/{method}"] = runs
    # Threads: one against two, hybrid on the first motion.
    seq, prior = priors[motions[0]]
    thr = {}
    for t in (1, 2):
        thr[t] = track(seq, prior, "hybrid", 0, work / "runs" / f"threads_{t}", threads=t, stop=stop or 120)
    results["threads"] = {str(t): thr[t] for t in thr}
    # Fig 8: tracking error against M.
    if not args.no_fig8:
        from hybridtrack.prior import VQPCAPrior

        motion = "jogging" if "jogging" in motions else motions[0]
        seq, _ = priors[motion]
        train = load(SPLITS[motion]["train"])
        fig8 = []
        for M in (5, 10, 20, 40, 80):
            pr = VQPCAPrior(n_regions=M, n_dims=3, random_state=0).fit(train.poses)
            pr.body = train.body
            r = track(seq, pr, "hybrid", 0, work / "runs" / f"fig8_{M}", stop=stop)
            fig8.append({"M": M, **r})
            log(f"  fig8 M={M}: RMSE {r['rmse_mm']:.1f} mm")
        results["fig8"] = {"motion": motion, "rows": fig8}
    (out / "table2.json").write_text(json.dumps(results, indent=2))
    write_report(results, out, motions, methods)
    log(f"wrote {out / 'table2.md'}")


def write_report(results, out, motions, methods):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lines = ["# Table II, reproduced on real human motion", "",
             "Made by `python bench/table2.py`. Sequences rendered by `hybridtrack synth` from real motion capture "
             "(7 cameras, 640 x 480, 60 Hz, default noise); every method self-initialised, the same likelihood "
             "(Eq 29); hybrid 40 particles, M = 20, m = 3; pf 1000 particles. Mean +- std over seeds for the "
             "stochastic methods. Paper figures (MATLAB, 2008, HumanEva) in brackets. s/frame: front end "
             "(silhouettes + hull) plus tracking, per frame, on two cores shared with other jobs; the run's wall "
             "clock is lower since the next frame's front end overlaps the tracking (see end_to_end.txt); fps = "
             "1 / (s/frame). re-inits: lost-track re-initialisations (by the refined global search, for every "
             "method).", "", "## Splits", ""]
    lines += [f"- **{m}**: {results['splits'][m]}" for m in motions]
    lines += ["", "## Results", "",
              "| motion | method | particles | s/frame | fps | MPJPE (mm) | RMSE (mm) [paper] | angle RMSE (deg) | frames > 100 mm | re-inits |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    for m in motions:
        for meth in methods:
            runs = results["runs"].get(f"{m}/{meth}")
            if not runs:
                continue
            s, _ = mean_std(runs, "seconds")
            mp, mps = mean_std(runs, "mpjpe_mm")
            rm, rms = mean_std(runs, "rmse_mm")
            an, ans = mean_std([{"a": r["angle_rmse_deg"] or float("nan")} for r in runs], "a")
            over, _ = mean_std(runs, "frames_over_100mm")
            re, _ = mean_std(runs, "reinitialisations")
            paper = PAPER.get(meth, {})
            prm = paper.get("rmse", {}).get(m)
            parts = 1 if meth == "icp" else {"hybrid": 40, "pf": 1000, "apf": "200 x 5"}[meth]
            lines.append(f"| {m} | {meth} | {parts} | {s:.3f} [{paper.get('seconds', {}).get(m, '-')}] | {1 / s:.1f} | "
                         f"{mp:.1f} +- {mps:.1f} | {rm:.1f} +- {rms:.1f} [{prm if prm is not None else '-'}] | "
                         f"{an:.1f} +- {ans:.1f} | {over:.1f} | {re:.1f} |")
    t1, t2 = results["threads"]["1"], results["threads"]["2"]
    lines += ["", "## Performance", "",
              f"- Hybrid end to end (silhouettes + hull + tracking) on {motions[0]}: 1 thread {t1['seconds']:.4f} s/frame "
              f"({1 / t1['seconds']:.1f} fps), 2 threads {t2['seconds']:.4f} s/frame ({1 / t2['seconds']:.1f} fps); "
              f"ratio {t1['seconds'] / t2['seconds']:.2f}x. Front end {t2['front_end_seconds'] * 1e3:.1f} ms, "
              f"tracking {t2['tracking_seconds'] * 1e3:.1f} ms per frame (2 threads).",
              "- Kernel benchmarks (Rust against NumPy, threads, scaling): see `geometry.txt`, `refine.txt`, `hull.txt`."]
    if "fig8" in results:
        lines += ["", f"## Tracking error against M ({results['fig8']['motion']})", "", "| M | RMSE (mm) | s/frame |", "|---|---|---|"]
        lines += [f"| {r['M']} | {r['rmse_mm']:.1f} | {r['seconds']:.3f} |" for r in results["fig8"]["rows"]]
    (out / "table2.md").write_text("\n".join(lines) + "\n")

    fig, ax = plt.subplots(figsize=(7, 4))
    w = 0.8 / len(methods)
    for k, meth in enumerate(methods):
        vals = [mean_std(results["runs"][f"{m}/{meth}"], "rmse_mm")[0] for m in motions]
        ax.bar(np.arange(len(motions)) + k * w, vals, w, label=meth)
    ax.set_xticks(np.arange(len(motions)) + w * (len(methods) - 1) / 2, motions)
    ax.set_ylabel("joint position RMSE (mm)")
    ax.set_yscale("log")
    ax.legend()
    ax.set_title("Fig 7: error per sequence")
    fig.tight_layout()
    fig.savefig(out / "fig7_error_per_sequence.png", dpi=100)
    plt.close(fig)
    if "fig8" in results:
        rows = results["fig8"]["rows"]
        fig, ax = plt.subplots(figsize=(5, 3.5))
        ax.plot([r["M"] for r in rows], [r["rmse_mm"] for r in rows], "o-")
        ax.set_xlabel("number of regions M")
        ax.set_ylabel("joint position RMSE (mm)")
        ax.set_title(f"Fig 8: tracking error vs M ({results['fig8']['motion']})")
        fig.tight_layout()
        fig.savefig(out / "fig8_error_vs_regions.png", dpi=100)
        plt.close(fig)


if __name__ == "__main__":
    main()
