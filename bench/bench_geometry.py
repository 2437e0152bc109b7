"""Nearest points + D (Eqs 30-31) for S = 2000 scene points and N = 40 poses: the Rust core on
1 and 2 threads against the NumPy reference, all measured in one run.

    PYTHONPATH=python python bench/bench_geometry.py

Prints the figures and writes bench/results/geometry.txt.
"""

import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _scene import BODY, particles, scene  # noqa: E402

from hybridtrack import _reference as ref  # noqa: E402
from hybridtrack.geometry import distance_term  # noqa: E402

S, N = 2000, 40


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
    t1 = best_of(lambda: distance_term(poses, pts, nrm, BODY, threads=1), 7)
    t2 = best_of(lambda: distance_term(poses, pts, nrm, BODY, threads=2), 7)
    tr = best_of(lambda: [ref.distance_term(x, pts, nrm, BODY) for x in poses[:4]], 1) * N / 4
    d_rust = distance_term(poses[:4], pts, nrm, BODY)
    d_ref = np.array([ref.distance_term(x, pts, nrm, BODY) for x in poses[:4]])
    lines = [
        f"nearest points + D, S = {S} points, N = {N} poses ({platform.processor() or platform.machine()}, "
        f"{os.cpu_count()} cores, best of 7; reference timed on 4 poses and scaled)",
        f"  Rust, 1 thread : {t1 * 1e3:8.2f} ms per frame  {t1 / N * 1e6:8.1f} us per pose  {t1 / (N * S) * 1e9:6.1f} ns per point",
        f"  Rust, 2 threads: {t2 * 1e3:8.2f} ms per frame  {t2 / N * 1e6:8.1f} us per pose",
        f"  NumPy reference: {tr * 1e3:8.1f} ms per frame",
        f"  speed-up 2 vs 1 thread: {t1 / t2:.2f}x;  Rust (1 thread) vs NumPy: {tr / t1:.0f}x",
        f"  max |D_rust - D_reference| over 4 poses: {np.abs(d_rust - d_ref).max():.2e}",
    ]
    text = "\n".join(lines)
    print(text)
    out = Path(__file__).resolve().parent / "results" / "geometry.txt"
    out.parent.mkdir(exist_ok=True)
    out.write_text(text + "\n")


if __name__ == "__main__":
    main()
