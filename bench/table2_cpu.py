"""Table II's three sequences, hybrid against icp in CPU seconds, the start-up and the frames
after it timed apart (issue 12's "hybrid's time per frame at most 1.5x icp's").

    python bench/table2_cpu.py [--quick] [--seeds 3] [--work bench/work] [--obs-work bench/work/table2_cpu]
                               [--out bench/results] [--tag table2_cpu]

The sequences and priors are bench/table2.py's (rendered under ``--work``, cached; read only
when they exist). The front end (silhouettes, ``track``'s default occluder estimate, the hull)
runs once per sequence, its observations cached under ``--obs-work``, and its CPU seconds
reported apart: the same work for every method. Then each method tracks the cached
observations (``pipeline.track`` takes ``(frame, Observation)``), hybrid over ``--seeds``
seeds, icp once (deterministic), interleaved (icp, hybrid seed 0, ...). Per run: CPU seconds of
the process (all threads) of the first step (the self-initialisation: the global search, and
hybrid's limb search), per frame over the others, the frames hybrid's gate opened, and the
mean joint error of the filter's own estimates (no smoothing) and of track()'s smoothed joints.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))


def log(*a):
    print(*a, flush=True)


def observations(seq_dir: Path, cache: Path, threads: int, stop: int | None):
    """``[(frame, Observation)]`` of ``seq_dir`` through ``track``'s front end (default occluder
    estimate), cached in ``cache`` (.npz), and the front end's CPU seconds."""
    from hybridtrack.frames import Observation

    if not cache.exists():
        from hybridtrack.occlusion import occluders_for
        from hybridtrack.pipeline import FrontEnd
        from hybridtrack.sequence import Sequence
        from hybridtrack.tracker import TrackerConfig

        seq = Sequence.open(seq_dir)
        cfg = TrackerConfig(threads=threads)
        c0 = time.process_time()
        fe = FrontEnd(seq, cfg.silhouettes, cfg.hull, threads=threads)
        end = seq.n_frames if stop is None else min(stop, seq.n_frames)
        _, info = occluders_for(fe, "auto", range(0, end))
        c1 = time.process_time()
        items = [(f, o) for f, o, _ in fe.observations(0, end)]
        c2 = time.process_time()
        np.savez(cache, frames=np.array([f for f, _ in items]), counts=np.array([len(o.points) for _, o in items]),
                 points=np.concatenate([o.points for _, o in items]),
                 normals=np.concatenate([o.normals for _, o in items]),
                 cpu=np.array([c1 - c0, c2 - c1]), gt=_truth_by_frame(seq.ground_truth, end))
    with np.load(cache) as f:
        idx = np.cumsum(np.r_[0, f["counts"]])
        items = [(int(fr), Observation(f["points"][a:b], f["normals"][a:b]))
                 for fr, a, b in zip(f["frames"], idx[:-1], idx[1:])]
        return items, f["cpu"].tolist(), f["gt"]


def _truth_by_frame(gt, n: int) -> np.ndarray:
    """The ground-truth joints ``(n, J, 3)`` by frame index (NaN where a frame has none)."""
    if gt is None:
        return np.zeros(0)
    joints = np.asarray(gt.joints, dtype=np.float64)
    out = np.full((n,) + joints.shape[1:], np.nan)
    for i, f in enumerate(np.asarray(gt.frames).astype(int)):
        if 0 <= f < n:
            out[f] = joints[i]
    return out


def run(method, prior, items, gt_joints, seed, threads):
    from hybridtrack.api import make_tracker
    from hybridtrack.pipeline import track

    from robustness import timed_steps  # bench/robustness.py

    tracker = make_tracker(prior, method, threads=threads, seed=seed)
    step_cpu = timed_steps(tracker)
    c0 = time.process_time()
    result, _ = track(items, tracker)
    total = time.process_time() - c0
    joints = np.stack([r.joints for r in result.frames])
    out = {"cpu_total": total, "cpu_init": step_cpu[0], "cpu_track": float(np.mean(step_cpu[1:])),
           "sampled": int(sum(bool(r.ess > 1.0 + 1e-9) for r in result.frames[1:])), "frames": len(items)}
    if len(gt_joints):
        frames = np.array([f for f, _ in items])
        out["mpjpe"] = float(np.nanmean(np.linalg.norm(joints - gt_joints[frames], axis=2)))
        out["mpjpe_smoothed"] = float(np.nanmean(np.linalg.norm(result.joints - gt_joints[frames], axis=2)))
    return out


def main(argv=None):
    import table2

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--work", default=str(ROOT / "bench" / "work"), help="bench/table2.py's work folder")
    ap.add_argument("--obs-work", default=str(ROOT / "bench" / "work" / "table2_cpu"))
    ap.add_argument("--motions", default="walking,jogging,boxing")
    ap.add_argument("--out", default=str(ROOT / "bench" / "results"))
    ap.add_argument("--tag", default="table2_cpu")
    ap.add_argument("--quick", action="store_true", help="one seed, the first 60 frames")
    args = ap.parse_args(argv)
    seeds = 1 if args.quick else args.seeds
    stop = 60 if args.quick else None
    obs_work = Path(args.obs_work)
    obs_work.mkdir(parents=True, exist_ok=True)
    results = {"args": " ".join(argv if argv is not None else sys.argv[1:]) or "(defaults)", "motions": {}}
    for motion in args.motions.split(","):
        seq_dir, prior, split = table2.prepare(motion, Path(args.work))
        items, fe_cpu, gt = observations(seq_dir, obs_work / f"{motion}_{stop or 'all'}.npz", args.threads, stop)
        runs = {"icp": [], "hybrid": []}
        for seed in range(seeds):
            if seed == 0:
                runs["icp"].append(run("icp", prior, items, gt, 0, args.threads))
            runs["hybrid"].append(run("hybrid", prior, items, gt, seed, args.threads))
        results["motions"][motion] = {"split": split, "front_end_cpu": fe_cpu, "frames": len(items), "runs": runs}
        h, i = runs["hybrid"], runs["icp"][0]
        mean = {k: float(np.mean([r[k] for r in h])) for k in h[0]}
        log(f"{motion}: {len(items)} frames; hybrid MPJPE {mean.get('mpjpe', np.nan):.2f} (icp {i.get('mpjpe', np.nan):.2f}) mm; "
            f"CPU per frame incl. start-up {1e3 * mean['cpu_total'] / len(items):.2f} / {1e3 * i['cpu_total'] / len(items):.2f} ms "
            f"({mean['cpu_total'] / i['cpu_total']:.2f}x), after the first {1e3 * mean['cpu_track']:.2f} / "
            f"{1e3 * i['cpu_track']:.2f} ms ({mean['cpu_track'] / i['cpu_track']:.2f}x), start-up "
            f"{1e3 * mean['cpu_init']:.0f} / {1e3 * i['cpu_init']:.0f} ms; sampled {mean['sampled']:.1f}; front end "
            f"(common) {1e3 * sum(fe_cpu) / len(items):.1f} ms/frame")
    out = Path(args.out)
    (out / f"{args.tag}.json").write_text(json.dumps(results, indent=1))
    write_report(results, out / f"{args.tag}.md")


def write_report(results, path: Path):
    lines = ["# Table II's sequences: hybrid against icp in CPU time", "",
             f"From `python bench/table2_cpu.py {results['args']}`. CPU seconds of the process (all threads); "
             "hybrid mean over seeds, icp one run; the front end (silhouettes, the default occluder estimate, the hull) "
             "is the same for both and timed once.", "",
             "| motion | frames | MPJPE hybrid / icp (mm) | CPU ms/frame, start-up included: hybrid / icp (ratio) "
             "| after the first frame: hybrid / icp (ratio) | start-up ms: hybrid / icp | hybrid frames sampled "
             "| front end ms/frame (common) | end to end ratio |", "|---|---|---|---|---|---|---|---|---|"]
    for motion, r in results["motions"].items():
        h, i = r["runs"]["hybrid"], r["runs"]["icp"][0]
        n = r["frames"]
        m = {k: float(np.mean([x[k] for x in h])) for k in h[0]}
        fe = sum(r["front_end_cpu"])
        lines.append(f"| {motion} | {n} | {m.get('mpjpe', np.nan):.2f} / {i.get('mpjpe', np.nan):.2f} | "
                     f"{1e3 * m['cpu_total'] / n:.2f} / {1e3 * i['cpu_total'] / n:.2f} ({m['cpu_total'] / i['cpu_total']:.2f}) | "
                     f"{1e3 * m['cpu_track']:.2f} / {1e3 * i['cpu_track']:.2f} ({m['cpu_track'] / i['cpu_track']:.2f}) | "
                     f"{1e3 * m['cpu_init']:.0f} / {1e3 * i['cpu_init']:.0f} | {m['sampled']:.1f} / {n - 1} | "
                     f"{1e3 * fe / n:.1f} | {(m['cpu_total'] + fe) / (i['cpu_total'] + fe):.2f} |")
    path.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
