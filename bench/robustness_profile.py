"""Where hybrid's CPU time goes, against icp's, on bench/robustness.py's cells: every
refinement call timed (CPU seconds of the process) and charged to the stage that made it.

    python bench/robustness_profile.py [--motions walking,...] [--conditions 60Hz,...] [--seed 0]
                                       [--threads 2] [--work bench/work/robustness] [--out FILE.md]

Stages: the global search's coarse and full refinements (both methods), hybrid's limb search at
the start (coarse and full), particle 0's refinement each frame (icp's own refinement), the
sampled particles' refinement in the frames where the gate opened, and everything else (the
filter's Python, the regions, track()'s smoother and bookkeeping). Uses bench/robustness.py's
cached observations (``--work``).
"""

from __future__ import annotations

import argparse
import sys
import time
import traceback
from collections import defaultdict
from pathlib import Path


from _report import report  # bench/_report.py: this script's folder is first on sys.path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))

STAGES = ("global search, coarse", "global search, full", "limb search, coarse", "limb search, full",
          "particle 0 / icp's refinement", "sampled particles", "other refinements", "everything else")


def _stage(iterations) -> str:
    names = [f.name for f in traceback.extract_stack(limit=12)]
    if "limb_search" in names:
        return "limb search, coarse" if iterations == 5 else "limb search, full"
    if "global_search" in names:
        return "global search, coarse" if iterations == 5 else "global search, full"
    if "_refine_sampled" in names or ("propose" in names and iterations is None):
        return "sampled particles"
    if "propose" in names:
        return "particle 0 / icp's refinement"
    return "other refinements"


def main(argv=None):
    import robustness as R
    import hybridtrack.model as model_module

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--motions", default=",".join(R.MOTIONS))
    ap.add_argument("--conditions", default=",".join(R.CONDITIONS))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--work", default=str(ROOT / "bench" / "work" / "robustness"))
    ap.add_argument("--out", default="")
    args = ap.parse_args(argv)
    spent = {m: defaultdict(float) for m in ("hybrid", "icp")}
    calls = {m: defaultdict(int) for m in ("hybrid", "icp")}
    current = {"method": "icp"}
    plain = model_module.TrackingModel.refine

    def timed(self, poses, obs, iterations=None):
        c0 = time.process_time()
        out = plain(self, poses, obs, iterations)
        stage = _stage(iterations)
        spent[current["method"]][stage] += time.process_time() - c0
        calls[current["method"]][stage] += len(poses)
        return out

    model_module.TrackingModel.refine = timed
    total = {"hybrid": 0.0, "icp": 0.0}
    frames = 0
    work = Path(args.work)
    for motion in args.motions.split(","):
        train, test = R.clips(motion, work)
        prior = R.train_prior(train)
        obs = R.observations(motion, test, work, 60)
        for cond in args.conditions.split(","):
            frames += len(obs[cond])
            for m in ("icp", "hybrid"):
                current["method"] = m
                r = R.run(m, prior, test.body, obs[cond], test.joints, args.seed, args.threads)
                total[m] += r["cpu"] * len(obs[cond])
    for m in total:
        spent[m]["everything else"] = total[m] - sum(spent[m].values())
    lines = [f"From `python bench/robustness_profile.py {' '.join(argv if argv is not None else sys.argv[1:])}`: "
             f"{frames} frames; CPU seconds of the process (all threads), seed {args.seed}, {args.threads} threads.", "",
             "| stage | hybrid s | poses refined | icp s | poses refined | hybrid's extra s (share of it) |",
             "|---|---|---|---|---|---|"]
    extra = total["hybrid"] - total["icp"]
    for s in STAGES:
        h, i = spent["hybrid"].get(s, 0.0), spent["icp"].get(s, 0.0)
        lines.append(f"| {s} | {h:.2f} | {calls['hybrid'].get(s, '')} | {i:.2f} | {calls['icp'].get(s, '')} | "
                     f"{h - i:+.2f} ({100 * (h - i) / extra:.0f} %) |")
    lines.append(f"| total | {total['hybrid']:.2f} | | {total['icp']:.2f} | | {extra:+.2f} "
                 f"(hybrid/icp {total['hybrid'] / total['icp']:.2f}x) |")
    report(lines, args.out or None)


if __name__ == "__main__":
    main()
