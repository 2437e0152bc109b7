"""Nearest points + D (Eqs 30-31) for S = 2000 scene points and N = 40 poses: the Rust core on
1 and 2 threads against the NumPy reference, all measured in one run.

    PYTHONPATH=python python bench/bench_geometry.py

Prints the figures and writes bench/results/geometry.txt.
"""

import os
import platform
import time
from pathlib import Path

import numpy as np

from hybridtrack import _reference as ref
from hybridtrack.body import N_DOF, BodyDimensions
from hybridtrack.geometry import distance_term

from _report import report  # bench/_report.py: this script's folder is first on sys.path

S, N = 2000, 40
BODY = BodyDimensions()


# The synthetic scene both benchmarks share: the model's own surface at a standing pose with
# 3 mm noise and 10 % outliers, and particles perturbed by up to 15 degrees per joint and 50 mm.
def truth_pose():
    x = np.zeros(N_DOF)
    x[2], x[5] = 1000.0, 0.4
    x[6:10] = (0.5, -0.4, 0.1, 0.8)
    x[10:14] = (0.2, 0.5, -0.1, 0.6)
    x[14:18] = (0.3, 0.0, 0.05, -0.5)
    x[18:22] = (-0.1, 0.05, 0.0, -0.2)
    x[22:25] = (0.1, 0.0, 0.2)
    return x


def scene(count, seed=0):
    rng = np.random.default_rng(seed)
    return ref.sample_surface(truth_pose(), BODY, count, rng, noise=3.0, outliers=0.1)


def particles(count, seed=1, deg=15.0, mm=50.0):
    rng = np.random.default_rng(seed)
    d = np.concatenate([rng.uniform(-mm, mm, (count, 3)), np.radians(rng.uniform(-deg, deg, (count, N_DOF - 3)))], 1)
    return truth_pose() + d


def best_of(f, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return min(times)


def main():
    pts, nrm = scene(S)
    poses = particles(N)
    distance_term(poses, pts, nrm, BODY, threads=2)  # warm up the pools
    # 1 and 2 threads alternate, so that a change in the machine's load hits both alike.
    t1 = t2 = np.inf
    for _ in range(11):
        t1 = min(t1, best_of(lambda: distance_term(poses, pts, nrm, BODY, threads=1), 1))
        t2 = min(t2, best_of(lambda: distance_term(poses, pts, nrm, BODY, threads=2), 1))
    tr = best_of(lambda: [ref.distance_term(x, pts, nrm, BODY) for x in poses[:4]], 1) * N / 4
    d_rust = distance_term(poses[:4], pts, nrm, BODY)
    d_ref = np.array([ref.distance_term(x, pts, nrm, BODY) for x in poses[:4]])
    lines = [
        f"nearest points + D, S = {S} points, N = {N} poses ({platform.processor() or platform.machine()}, "
        f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}, best of 11; reference timed on 4 poses and scaled)",
        f"  Rust, 1 thread : {t1 * 1e3:8.2f} ms per frame  {t1 / N * 1e6:8.1f} us per pose  {t1 / (N * S) * 1e9:6.1f} ns per point",
        f"  Rust, 2 threads: {t2 * 1e3:8.2f} ms per frame  {t2 / N * 1e6:8.1f} us per pose",
        f"  NumPy reference: {tr * 1e3:8.1f} ms per frame",
        f"  speed-up 2 vs 1 thread: {t1 / t2:.2f}x;  Rust (1 thread) vs NumPy: {tr / t1:.0f}x",
        f"  max |D_rust - D_reference| over 4 poses: {np.abs(d_rust - d_ref).max():.2e}",
    ]
    report(lines, Path(__file__).resolve().parent / "results" / "geometry.txt")


if __name__ == "__main__":
    main()
