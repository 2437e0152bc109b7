"""Retargeting error of every real mocap take: the model's FK joints against the mocap joints.

    PYTHONPATH=python python bench/bench_retarget.py

Prints a table and writes bench/results/retarget.txt. For each take: frames, time to read and
retarget, the error (mean, 95th percentile, max, mm) after least squares, the analytic error
before it, the worst joint, and the mean error when the joint limits are widened by 1 rad (to
show how much of the error the default limits cause).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from hybridtrack.body import JOINT_NAMES, JointLimits
from hybridtrack.mocap import load_motion, retarget
from hybridtrack.mocap.retarget import joint_errors

ROOT = Path(__file__).resolve().parents[1]
DATA = (ROOT / "../shared/data/mocap").resolve()
OUT = ROOT / "bench/results/retarget.txt"


def dataset(path: Path) -> str:
    n = path.name
    if n.startswith("HDM"):
        return "HDM05"
    if n.endswith(".bvh"):
        return "Bandai Namco"
    return "CMU"


def main() -> int:
    if not DATA.is_dir():
        print(f"no mocap data at {DATA}", file=sys.stderr)
        return 1
    files = sorted(DATA.glob("*/*.amc")) + sorted(DATA.glob("*/*.bvh"))
    wide = JointLimits(lower=tuple(v - 1.0 for v in JointLimits().lower), upper=tuple(v + 1.0 for v in JointLimits().upper))
    rows, per_set = [], {}
    header = (f"{'take':<52} {'set':<13} {'frames':>6} {'time s':>6} {'mean':>6} {'p95':>6} {'max':>6} "
              f"{'analytic':>8} {'worst joint':>16} {'no-limits mean/max':>19}")
    lines = [header, "-" * len(header)]
    print(header)
    for f in files:
        t0 = time.perf_counter()
        clip = load_motion(f)
        dt = time.perf_counter() - t0
        e = joint_errors(clip.poses, clip.joints, clip.body)
        _, _, free = retarget(clip.joints, clip.extras, body=clip.body, limits=wide)
        worst = JOINT_NAMES[int(np.argmax(e.mean(axis=0)))]
        r = clip.retarget_error
        line = (f"{f.parent.name + '/' + f.name:<52} {dataset(f):<13} {clip.n_frames:>6} {dt:>6.2f} {e.mean():>6.1f} "
                f"{np.percentile(e, 95):>6.1f} {e.max():>6.1f} {r.analytic_mean_mm:>8.1f} {worst:>16} "
                f"{free.mean_mm:>9.1f}/{free.max_mm:<9.1f}")
        print(line)
        lines.append(line)
        per_set.setdefault(dataset(f), []).append(e.reshape(-1))
        rows.append((f, e))
    lines.append("")
    lines.append("per dataset (all frames and joints of its takes):")
    for k, v in per_set.items():
        a = np.concatenate(v)
        s = f"  {k:<13} mean {a.mean():5.1f} mm   p95 {np.percentile(a, 95):5.1f} mm   max {a.max():6.1f} mm"
        print(s)
        lines.append(s)
    lines.append("")
    lines.append("errors in mm; time = read + retarget (analytic + 8 Gauss-Newton iterations) on this machine")
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text("\n".join(lines) + "\n")
    print(f"wrote {OUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
