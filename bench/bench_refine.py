"""Force/moment refinement (Eqs 32-41): time per particle and per frame for N = 40 particles
and S = 2000 scene points, Rust against the NumPy reference iteration, 1 thread against 2, and
the log-log slope of the time against S and against N.

    PYTHONPATH=python python bench/bench_refine.py

Prints the figures and writes bench/results/refine.txt. The machine is shared: the load average
is printed with the figures, and each figure is the best of several repeats.
"""

import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_geometry import BODY, particles, scene, truth_pose  # noqa: E402

from hybridtrack import _reference as ref  # noqa: E402
from hybridtrack.body import JointLimits, joint_positions  # noqa: E402
from hybridtrack.refine import RefineConfig, refine, refine_step  # noqa: E402

from _report import report  # bench/_report.py: this script's folder is first on sys.path

S, N = 2000, 40
LIMITS = JointLimits()


def best_of(f, repeat):
    times = []
    out = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = f()
        times.append(time.perf_counter() - t0)
    return min(times), out


def slope(xs, ys):
    return float(np.polyfit(np.log(xs), np.log(ys), 1)[0])


def main():
    lines = [f"force/moment refinement; {os.cpu_count()} cores, load average at start {os.getloadavg()[0]:.2f}"]
    pts, nrm = scene(S)
    poses = particles(N)
    cfg = RefineConfig()
    refine(poses[:2], pts, nrm, BODY, LIMITS, cfg, threads=2)  # warm up the pools
    # 1 and 2 threads alternate, so that a change in the machine's load hits both alike.
    t1 = t2 = np.inf
    for _ in range(9):
        a, r1 = best_of(lambda: refine(poses, pts, nrm, BODY, LIMITS, cfg, threads=1), 1)
        b, r2 = best_of(lambda: refine(poses, pts, nrm, BODY, LIMITS, cfg, threads=2), 1)
        t1, t2 = min(t1, a), min(t2, b)
    assert all(np.array_equal(a, b) for a, b in zip(r1, r2))
    it = r1.iterations.mean()
    passes = N * (1 + it)  # the start's correspondences plus one pass per iteration
    err = np.linalg.norm(joint_positions(r1.poses, BODY) - joint_positions(truth_pose(), BODY), axis=-1).mean(-1)
    lines += [
        f"N = {N} particles, S = {S} points (3 mm noise, 10 % outliers), starts up to 15 deg / 50 mm off, defaults {cfg}",
        f"  iterations per particle: mean {it:.2f}, max {r1.iterations.max()}; mean joint error after: median {np.median(err):.2f} mm",
        f"  1 thread : {t1 * 1e3:7.1f} ms per frame  {t1 / N * 1e3:6.2f} ms per particle  "
        f"{t1 / passes * 1e6:6.1f} us per nearest-point pass  {t1 / (passes * S) * 1e9:5.1f} ns per point",
        f"  2 threads: {t2 * 1e3:7.1f} ms per frame  {t2 / N * 1e3:6.2f} ms per particle  ({t1 / t2:.2f}x; identical results)",
        f"  frames/s from refinement alone on 2 threads: {1 / t2:.1f}",
    ]
    # One iteration, Rust against the NumPy reference.
    x = poses[0]
    tr1, a = best_of(lambda: refine_step(x, pts, nrm, BODY, LIMITS, cfg), 20)
    trr, b = best_of(lambda: ref.refine_step(x, pts, nrm, BODY, LIMITS), 2)
    lines += [
        f"one iteration of one pose (nearest points + forces/moments + step), S = {S}:",
        f"  Rust {tr1 * 1e3:.3f} ms, NumPy reference {trr * 1e3:.1f} ms: {trr / tr1:.0f}x; max |difference| {np.abs(a - b).max():.1e}",
    ]
    # Growth with S and with N (one thread, a fixed budget of 10 iterations).
    fixed = RefineConfig(max_iter=10, tol=0.0, min_improvement=0.0)
    sizes = [500, 1000, 2000, 4000, 8000]
    ts, tpi = [], []
    for s in sizes:
        p, n = scene(s, seed=2)
        t, r = best_of(lambda: refine(poses, p, n, BODY, LIMITS, fixed, threads=1), 5)
        ts.append(t)
        tpi.append(t / (N * (1 + r.iterations.mean())))
    lines.append(f"time against S (N = {N}, 1 thread, max_iter 10, tol = min_improvement = 0):")
    lines += [f"  S = {s:5d}: {t * 1e3:7.1f} ms per frame, {q * 1e6:6.1f} us per pass" for s, t, q in zip(sizes, ts, tpi)]
    lines.append(f"  log-log slope: {slope(sizes, ts):.2f} (frame time), {slope(sizes, tpi):.2f} (per pass)")
    counts = [10, 20, 40, 80, 160]
    tn = []
    many = particles(max(counts), seed=3)
    for m in counts:
        t, _ = best_of(lambda: refine(many[:m], pts, nrm, BODY, LIMITS, fixed, threads=1), 5)
        tn.append(t)
    lines.append(f"time against N (S = {S}, 1 thread, same settings):")
    lines += [f"  N = {m:4d}: {t * 1e3:7.1f} ms" for m, t in zip(counts, tn)]
    lines.append(f"  log-log slope: {slope(counts, tn):.2f}")
    lines.append(f"load average at end {os.getloadavg()[0]:.2f}")
    report(lines, Path(__file__).resolve().parent / "results" / "refine.txt")


if __name__ == "__main__":
    main()
