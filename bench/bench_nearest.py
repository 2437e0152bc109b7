"""The refinement's nearest-point pass against a plain scalar loop of the same work compiled in the
same crate (rust/src/nearest/scalar.rs: every point against all ten parts, no bounds, no hints),
in ns per scene point, from one run.

    python bench/bench_nearest.py [--quick]

Scenes: the hull points of the end-to-end bench's generated walk (bench/bench_tracking.py
caches them) at the true pose of every tenth frame, and bench_geometry's synthetic 2000-point
scene (3 mm noise, 10 % outliers). For each: the twin, the production pass without hints (a
pose's first pass), with hints from a pass at the same pose (the refinement's later passes) and
the refinement's whole per-point work (nearest points, D and the force sums). Each figure is the
best of the repeats, the passes alternating inside the core so they see the same machine.
Written to bench/results/nearest.txt.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np

from _report import report  # bench/_report.py: this script's folder is first on sys.path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "bench"))


def main(argv=None):
    from bench_geometry import particles, scene, truth_pose
    from bench_tracking import make_observations

    from hybridtrack import _core
    from hybridtrack.body import BodyDimensions
    from hybridtrack.geometry import LikelihoodConfig

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=30)
    ap.add_argument("--quick", action="store_true", help="5 repeats")
    ap.add_argument("--work", default=str(ROOT / "bench" / "work" / "tracking"))
    ap.add_argument("--out", default=str(ROOT / "bench" / "results" / "nearest.txt"))
    args = ap.parse_args(argv)
    repeats = 5 if args.quick else args.repeats
    body = BodyDimensions().to_array()
    lk = LikelihoodConfig()._as_core()
    work = Path(args.work)
    data = np.load(make_observations(work, 120))
    gt = np.load(work / "seq_120" / "ground_truth.npz")
    edges = np.r_[0, np.cumsum(data["counts"])]
    lines = [f"nearest-point pass against its plain scalar twin (same crate), ns per scene point, best of {repeats}; "
             f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at start"]

    def row(label, pose, pts, nrm):
        t = _core.time_nearest_passes(np.ascontiguousarray(pose, dtype=np.float64), body, np.ascontiguousarray(pts),
                                      np.ascontiguousarray(nrm), lk, repeats)
        lines.append(f"  {label:34s} twin {t[0]:6.1f}  pass {t[1]:6.1f} ({t[1] / t[0]:.2f}x)  hinted {t[2]:6.1f} "
                     f"({t[2] / t[0]:.2f}x)  refinement pass incl. sums {t[3]:6.1f}")
        return t

    walk = [row(f"walk frame {i} ({data['counts'][i]} points)", gt["poses"][i], data["points"][edges[i]:edges[i + 1]],
                data["normals"][edges[i]:edges[i + 1]]) for i in range(0, len(data["counts"]), 10)]
    m = np.mean(walk, axis=0)
    lines.append(f"  walk, mean over {len(walk)} frames:        twin {m[0]:6.1f}  pass {m[1]:6.1f} ({m[1] / m[0]:.2f}x)  "
                 f"hinted {m[2]:6.1f} ({m[2] / m[0]:.2f}x)  refinement pass {m[3]:6.1f}  (target: pass <= 1.0x twin)")
    pts, nrm = scene(2000)
    row("synthetic, true pose (2000 points)", truth_pose(), pts, nrm)
    row("synthetic, a perturbed start", particles(1)[0], pts, nrm)
    lines.append(f"load average at end {os.getloadavg()[0]:.2f}")
    report(lines, args.out)


if __name__ == "__main__":
    main()
