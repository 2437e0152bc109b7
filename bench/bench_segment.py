"""The silhouette stage alone: CPU ms per camera and per frame (7 cameras x 640 x 480) of this
tree's ``BackgroundModel.segment`` against another tree's (the previous main), in one run, and
whether the two trees' masks are the same bytes.

    python bench/bench_segment.py [--compare /work/wt/base/python] [--frames 40] [--repeats 3]
                                  [--quick] [--out bench/results/segment.txt]

Every timed run is a fresh subprocess with one tree's ``python/`` first on ``PYTHONPATH``; the
trees alternate (this tree, the other, this tree, ...) so that both see the same machine, and
the figure quoted for each is its least CPU time (``time.thread_time`` around each camera's
``segment_one``; one thread, OpenCV's threads off). Each camera's image is read just before it
is segmented, as the pipeline's front end does (``FrontEnd._camera``). A run hashes every mask
it makes: equal hashes mean bit-identical silhouettes. This tree's run also splits its time over
the fused chain's stages (the core's halve-and-test, OpenCV's contour clean-up, the core's
upsampled boundary refinement) and checks the fused chain against its step-by-step reference
(``BackgroundModel._segment_chain``) on every view.

Data: the end-to-end bench's generated walk (bench/bench_end_to_end.py's ``_sequence``: a
procedural walk, seed 2, rendered by hybridtrack.synth into the default 7-camera rig). No
setting was tuned on it (the background model is fitted on its empty-scene frames, as in use);
the claims are speed and byte equality only, not accuracy.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import time
from pathlib import Path

from _report import report  # bench/_report.py: this script's folder is first on sys.path

ROOT = Path(__file__).resolve().parents[1]


def child(args) -> None:
    """One timed run in this process (whichever tree is on the path); prints one JSON line."""
    import cv2
    import numpy as np

    from hybridtrack.sequence import Sequence
    from hybridtrack.silhouettes import BackgroundModel, SilhouetteConfig

    cv2.setNumThreads(1)
    seq = Sequence.open(args.seq)
    model = BackgroundModel.from_sequence(seq, SilhouetteConfig())
    names = seq.camera_names
    per_camera = []
    digest = hashlib.sha256()
    for i in range(args.frames):
        for n in names:
            img, _ = seq.read_camera(i, n)
            t0 = time.thread_time()
            mask = model.segment_one(n, img)
            per_camera.append(time.thread_time() - t0)
            digest.update(np.ascontiguousarray(mask).tobytes())
    out = {"ms_per_camera": 1e3 * float(np.mean(per_camera)), "ms_per_frame": 1e3 * float(np.sum(per_camera)) / args.frames,
           "cameras": len(names), "masks_sha": digest.hexdigest()[:16]}
    if args.stages and hasattr(model, "_segment_chain"):
        out.update(_stages(seq, model, args.frames))
    print(json.dumps(out))


def _stages(seq, model, frames: int) -> dict:
    """This tree's fused chain stage by stage (CPU ms per camera), and its reference check."""
    import numpy as np

    from hybridtrack.silhouettes import clean_mask

    c = model.config
    t = {"halve_and_test": 0.0, "clean": 0.0, "refine_upsampled": 0.0}
    same = views = 0
    for i in range(frames):
        for n in seq.camera_names:
            img, _ = seq.read_camera(i, n)
            sub = model.subtractors_[n]
            t0 = time.thread_time()
            fg = sub.foreground(img, halve=True)
            t1 = time.thread_time()
            m = clean_mask(fg, c, 0.5)
            t2 = time.thread_time()
            out = model._refine(m, img, *model.full_res_[n], upsample=True)
            t3 = time.thread_time()
            t["halve_and_test"] += t1 - t0
            t["clean"] += t2 - t1
            t["refine_upsampled"] += t3 - t2
            same += int(np.array_equal(out, model._segment_chain(n, img)))
            views += 1
    return {"stages_ms_per_camera": {k: 1e3 * v / views for k, v in t.items()}, "fused_equals_chain": [same, views]}


def _run(tree_python: str, seq: Path, frames: int, stages: bool) -> dict:
    env = dict(os.environ, PYTHONPATH=tree_python, OMP_NUM_THREADS="1")
    cmd = [sys.executable, str(Path(__file__).resolve()), "--child", "--seq", str(seq), "--frames", str(frames)]
    if stages:
        cmd.append("--stages")
    res = subprocess.run(cmd, env=env, capture_output=True, text=True, check=False)
    if res.returncode != 0:
        raise SystemExit(f"bench child failed ({tree_python}):\n{res.stderr[-3000:]}")
    return json.loads(res.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--compare", default="/work/wt/base/python", help="the other tree's python/ folder ('' = none)")
    ap.add_argument("--frames", type=int, default=40)
    ap.add_argument("--repeats", type=int, default=3, help="alternating runs per tree")
    ap.add_argument("--quick", action="store_true", help="12 frames, 2 repeats")
    ap.add_argument("--work", default=str(ROOT / "bench" / "work" / "segment"))
    ap.add_argument("--out", default=str(ROOT / "bench" / "results" / "segment.txt"))
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--stages", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--seq", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        child(args)
        return
    if args.quick:
        args.frames, args.repeats = 12, 2
        args.out = None if args.out == ap.get_default("out") else args.out
    sys.path.insert(0, str(ROOT / "python"))
    from bench_end_to_end import _sequence

    seq_dir = _sequence(Path(args.work), max(args.frames, 40))
    trees = {"now": str(ROOT / "python")}
    if args.compare:
        trees["base"] = args.compare
    load0 = os.getloadavg()
    runs: dict[str, list[dict]] = {k: [] for k in trees}
    for r in range(args.repeats):
        for name, tree in trees.items():
            runs[name].append(_run(tree, seq_dir, args.frames, stages=(name == "now" and r == 0)))
    load1 = os.getloadavg()
    best = {k: min(v, key=lambda r: r["ms_per_frame"]) for k, v in runs.items()}
    cams = best["now"]["cameras"]
    lines = [f"silhouettes (BackgroundModel.segment, default SilhouetteConfig: MOG2 at half resolution, boundary refined at full), "
             f"{cams} cameras x 640 x 480, {args.frames} frames of the end-to-end bench's generated walk; {os.cpu_count()} cores, "
             f"load average {load0[0]:.1f} at start, {load1[0]:.1f} at the end; {args.repeats} alternating run(s) per tree, "
             f"CPU (thread time) the least run"]
    for name in trees:
        b = best[name]
        all_ms = ", ".join(f"{r['ms_per_frame']:.1f}" for r in runs[name])
        lines.append(f"  {name:4s} {b['ms_per_camera']:.3f} CPU ms per camera, {b['ms_per_frame']:.1f} per frame "
                     f"(runs: {all_ms}); masks {b['masks_sha']}")
    st = runs["now"][0].get("stages_ms_per_camera")
    if st:
        same, views = runs["now"][0]["fused_equals_chain"]
        lines.append("  now  stages (CPU ms per camera, run 1): " + ", ".join(f"{k} {v:.3f}" for k, v in st.items())
                     + f"; fused chain = step-by-step chain (OpenCV resizes between the stages) on {same} of {views} views")
    if "base" in trees:
        ratio = best["now"]["ms_per_frame"] / best["base"]["ms_per_frame"]
        same = len({r["masks_sha"] for v in runs.values() for r in v}) == 1
        lines.append(f"  now against base: {ratio:.2f}x CPU per frame ({best['now']['ms_per_frame']:.1f} against "
                     f"{best['base']['ms_per_frame']:.1f} ms); masks bit-identical in every run of both trees: {same}")
    lines.append(f"  target <= 10 CPU ms per frame (now): {'met' if best['now']['ms_per_frame'] <= 10 else 'missed'} at this load")
    report(lines, args.out)


if __name__ == "__main__":
    main()
