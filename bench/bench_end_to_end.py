"""End-to-end speed of the hybrid tracker at 7 x 640 x 480: frames per second and where the time
goes (reading, silhouettes, hull, tracking), 1 thread against 2, in one run.

    python bench/bench_end_to_end.py [--frames 120] [--out bench/results/end_to_end.txt]

Uses a generated walk (no outside data), centred in the default HumanEva-sized rig (a 2 s jog
at 2.5 m/s would leave its ~3 m capture volume). The figures are printed and written to --out.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None):
    from hybridtrack.api import track_sequence
    from hybridtrack.body import BodyDimensions
    from hybridtrack.cameras import Rig
    from hybridtrack.hull import visual_hull
    from hybridtrack.mocap import procedural
    from hybridtrack.pipeline import FrontEnd
    from hybridtrack.prior import VQPCAPrior
    from hybridtrack.sequence import Sequence
    from hybridtrack.synth import SynthConfig, center_clip, render_sequence
    from hybridtrack.tracker import TrackerConfig

    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--frames", type=int, default=120)
    ap.add_argument("--work", default=str(ROOT / "bench" / "work" / "end_to_end"))
    ap.add_argument("--out", default=str(ROOT / "bench" / "results" / "end_to_end.txt"))
    args = ap.parse_args(argv)
    work = Path(args.work)
    body = BodyDimensions()
    seq_dir = work / "seq"
    if not (seq_dir / "ground_truth.npz").exists():
        clip, _ = center_clip(procedural.generate("walk", args.frames, fps=60.0, seed=2, body=body))
        render_sequence(clip, seq_dir, rig=Rig.default(7, (640, 480)), config=SynthConfig(seed=0), overwrite=True)
    prior = VQPCAPrior(n_regions=20, n_dims=3, random_state=0).fit(procedural.generate("walk", 200, 60.0, seed=1, body=body).poses)
    prior.body = body
    seq = Sequence.open(seq_dir)
    cfg = TrackerConfig()
    lines = [f"end to end, hybrid (40 particles), 7 cameras x 640 x 480, {seq.n_frames} frames of a generated walk; "
             f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at start"]

    # Stage by stage, one thread, no overlap.
    fe = FrontEnd(seq, cfg.silhouettes, cfg.hull)
    n = min(30, seq.n_frames)
    t_read = t_sil = t_hull = 0.0
    points = []
    for i in range(n):
        t0 = time.perf_counter()
        frame = seq.read_frame(i)
        t1 = time.perf_counter()
        masks = fe.background.segment(frame.images)
        t2 = time.perf_counter()
        hull = visual_hull(masks, seq.rig, cfg.hull)
        t3 = time.perf_counter()
        t_read += t1 - t0
        t_sil += t2 - t1
        t_hull += t3 - t2
        points.append(len(hull.points))
    lines.append(f"  stages (1 thread, mean of {n} frames): read 7 JPEGs {t_read / n * 1e3:.1f} ms, silhouettes "
                 f"{t_sil / n * 1e3:.1f} ms, hull {t_hull / n * 1e3:.1f} ms ({np.mean(points):.0f} points)")
    out = {}
    for threads in (1, 2):
        s = track_sequence(seq, prior, work / f"run_{threads}", method="hybrid", threads=threads, seed=0,
                           overwrite=True)   # the bench's own work folder
        t = s["timing"]
        steady = (s["frames_done"] - 1) / max(t["wall_seconds"] - t["first_frame_seconds"], 1e-9)
        out[threads] = steady
        lines.append(f"  {threads} thread(s): wall {t['frames_per_second_wall']:.1f} frames/s overall, {steady:.1f} frames/s "
                     f"after the first (initialisation) frame; per frame: front end {t['front_end_seconds_mean'] * 1e3:.1f} ms, "
                     f"tracking {t['tracking_seconds_mean'] * 1e3:.1f} ms; first frame {t['first_frame_seconds']:.2f} s; "
                     f"RMSE {s['metrics']['rmse_mm']:.1f} mm")
    lines.append(f"  2 threads against 1: {out[2] / out[1]:.2f}x (steady state); target 30 frames/s: "
                 f"{'met' if out[2] >= 30 else f'missed by {30 / out[2]:.1f}x'}")
    text = "\n".join(lines)
    print(text)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(text + "\n")


if __name__ == "__main__":
    main()
