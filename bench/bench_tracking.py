"""The tracking stage alone (the filter and its refinement, no decoding, silhouettes or hull):
CPU time per frame, the first frame's global search, 1 thread against 2, and this tree against
another one (``--compare``, e.g. the base checkout), all from one interleaved run.

    python bench/bench_tracking.py [--frames 120] [--compare /work/wt/base/python] [--quick]

The observations (hull points and normals) of the end-to-end bench's generated walk (same seeds,
7 x 640 x 480, bench/bench_end_to_end.py) are computed once by this tree's front end and cached
in ``--work``; every tree then tracks the very same points, in a child process of its own
(``PYTHONPATH`` set to that tree), so that its compiled core is the one timed. The runs
alternate (this tree, the other, this, the other...) so a change in the machine's load hits both
alike; figures are CPU seconds of the child (``time.process_time``, both threads counted) and
the wall clock, the best of the repeats. Accuracy: the RMSE of the filter's own joints (not
smoothed) against the ground truth over all frames. Nothing here is tuned on this walk: the
refinement's stopping rules were set on the Rust tests' scenes (rust/src/refine/tests.rs).
Written to bench/results/tracking.txt.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from _report import report  # bench/_report.py: this script's folder is first on sys.path

ROOT = Path(__file__).resolve().parents[1]


def make_observations(work: Path, frames: int) -> Path:
    """Hull points of the generated walk, cached in ``work/obs_<frames>.npz``."""
    path = work / f"obs_{frames}.npz"
    if path.exists():
        return path
    from hybridtrack.body import BodyDimensions
    from hybridtrack.cameras import Rig
    from hybridtrack.mocap import procedural
    from hybridtrack.pipeline import FrontEnd
    from hybridtrack.sequence import Sequence
    from hybridtrack.synth import SynthConfig, center_clip, render_sequence
    from hybridtrack.tracker import TrackerConfig

    body = BodyDimensions()
    seq_dir = work / f"seq_{frames}"
    if not (seq_dir / "ground_truth.npz").exists():
        clip, _ = center_clip(procedural.generate("walk", frames, fps=60.0, seed=2, body=body))
        render_sequence(clip, seq_dir, rig=Rig.default(7, (640, 480)), config=SynthConfig(seed=0), overwrite=True)
    seq = Sequence.open(seq_dir)
    cfg = TrackerConfig()
    fe = FrontEnd(seq, cfg.silhouettes, cfg.hull)
    pts, nrm = [], []
    for i in range(seq.n_frames):
        obs, _ = fe.observe(seq.read_frame(i))
        pts.append(obs.points)
        nrm.append(obs.normals)
    gt = np.load(seq_dir / "ground_truth.npz")
    counts = np.array([len(p) for p in pts])
    np.savez(path, points=np.concatenate(pts), normals=np.concatenate(nrm), counts=counts, joints=gt["joints"])
    return path


def child(obs_path: str, method: str, threads: int, frames: int) -> dict:
    """Track the cached observations with this interpreter's hybridtrack; timings and joints."""
    import hybridtrack
    from hybridtrack.body import BodyDimensions, joint_positions
    from hybridtrack.frames import Observation
    from hybridtrack.mocap import procedural
    from hybridtrack.prior import VQPCAPrior
    from hybridtrack.tracker import FilterConfig, Tracker, TrackerConfig

    # The refinement's own share: CPU time, particles and iterations of every call into the core.
    import importlib

    refine_module = importlib.import_module("hybridtrack.refine")
    calls: list[tuple[int, float, float, int]] = []
    core_refine = refine_module._core.refine_poses

    def timed_refine(x, *args):
        c0, w0 = time.process_time(), time.perf_counter()
        out = core_refine(x, *args)
        calls.append((len(x), time.process_time() - c0, time.perf_counter() - w0, int(out[2].sum())))
        return out

    refine_module._core = _CoreWithRefine(refine_module._core, timed_refine)
    data = dict(np.load(obs_path))
    edges = np.r_[0, np.cumsum(data["counts"])]
    n = min(frames, len(data["counts"]))
    obs = [Observation(data["points"][a:b], data["normals"][a:b]) for a, b in zip(edges[:n], edges[1:n + 1])]
    body = BodyDimensions()
    prior = VQPCAPrior(n_regions=20, n_dims=3, random_state=0).fit(procedural.generate("walk", 200, 60.0, seed=1, body=body).poses)
    prior.body = body
    tracker = Tracker(TrackerConfig(filter=FilterConfig(method=method), threads=threads, seed=0), prior)
    tracker.step(obs[0], 0)  # warm up the pools and caches, then start again
    tracker.reset()
    calls.clear()
    cpu, wall, poses = [], [], []
    first_calls = 0
    for i, o in enumerate(obs):
        c0, w0 = time.process_time(), time.perf_counter()
        r = tracker.step(o, i)
        cpu.append(time.process_time() - c0)
        wall.append(time.perf_counter() - w0)
        poses.append(r.pose)
        if i == 0:
            first_calls = len(calls)
    steady = np.array(calls[first_calls:], dtype=np.float64).reshape(-1, 4)
    joints = joint_positions(np.asarray(poses), body)
    err = np.linalg.norm(joints - data["joints"][:n], axis=-1)
    return {"tree": str(Path(hybridtrack.__file__).parents[1]), "cpu": cpu, "wall": wall,
            "rmse": float(np.sqrt(np.mean(err ** 2))), "mean_error": float(err.mean()),
            "refine_particles": float(steady[:, 0].sum()), "refine_cpu": float(steady[:, 1].sum()),
            "refine_wall": float(steady[:, 2].sum()), "refine_iterations": float(steady[:, 3].sum()),
            "poses": np.asarray(poses).tolist()}


class _CoreWithRefine:
    """The compiled core with ``refine_poses`` timed (everything else passed through)."""

    def __init__(self, core, refine_poses):
        self._core, self.refine_poses = core, refine_poses

    def __getattr__(self, name):
        return getattr(self._core, name)


def run_child(pythonpath: str, obs_path: Path, method: str, threads: int, frames: int) -> dict:
    env = dict(os.environ, PYTHONPATH=pythonpath)
    cmd = [sys.executable, __file__, "--child", str(obs_path), "--method", method, "--threads", str(threads),
           "--frames", str(frames)]
    out = subprocess.run(cmd, env=env, check=True, capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def summary(runs: list[dict]) -> dict:
    """Best-of-repeats per-frame figures (steady state: frames after the first)."""
    cpu = min(float(np.mean(r["cpu"][1:])) for r in runs)
    wall = min(float(np.mean(r["wall"][1:])) for r in runs)
    first_cpu = min(r["cpu"][0] for r in runs)
    first_wall = min(r["wall"][0] for r in runs)
    r = min(runs, key=lambda r: r["refine_cpu"])
    return {"cpu": cpu, "wall": wall, "first_cpu": first_cpu, "first_wall": first_wall, "rmse": runs[0]["rmse"],
            "poses": np.asarray(runs[0]["poses"]), "refine_ms_per_particle": 1e3 * r["refine_cpu"] / r["refine_particles"],
            "refine_wall_ms_per_particle": 1e3 * r["refine_wall"] / r["refine_particles"],
            "iterations": r["refine_iterations"] / r["refine_particles"],
            "refine_ms_per_frame": 1e3 * r["refine_cpu"] / (len(r["cpu"]) - 1),
            "particles_per_frame": r["refine_particles"] / (len(r["cpu"]) - 1)}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=120)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--methods", default="hybrid,icp")
    ap.add_argument("--compare", default=None, help="PYTHONPATH of another tree to time beside this one")
    ap.add_argument("--work", default=str(ROOT / "bench" / "work" / "tracking"))
    ap.add_argument("--out", default=str(ROOT / "bench" / "results" / "tracking.txt"))
    ap.add_argument("--quick", action="store_true", help="40 frames, one repeat, hybrid only")
    ap.add_argument("--child", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--method", default="hybrid", help=argparse.SUPPRESS)
    ap.add_argument("--threads", type=int, default=1, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        print(json.dumps(child(args.child, args.method, args.threads, args.frames)))
        return
    if args.quick:
        args.frames, args.repeats, args.methods = 40, 1, "hybrid"
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    # The end-to-end bench renders 120 frames; fewer are the first frames of the same walk only
    # when rendered as such, so the cache is per length.
    obs_path = make_observations(work, 120)
    here = str(ROOT / "python")
    trees = {"this tree": here}
    if args.compare:
        trees["compare"] = args.compare
    lines = [f"tracking stage alone, cached hull points of the end-to-end bench's walk (7 x 640 x 480, "
             f"{args.frames} frames); {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at start; "
             f"best of {args.repeats} interleaved repeats; CPU = the process's CPU time (all threads)"]
    for method in args.methods.split(","):
        runs: dict[tuple[str, int], list[dict]] = {}
        for _ in range(args.repeats):
            for threads in (1, 2):
                for name, path in trees.items():
                    runs.setdefault((name, threads), []).append(run_child(path, obs_path, method, threads, args.frames))
        res = {k: summary(v) for k, v in runs.items()}
        for (name, threads), s in res.items():
            lines.append(f"  {method:6s} {name:9s} {threads} thread(s): {s['cpu'] * 1e3:6.1f} CPU ms, {s['wall'] * 1e3:6.1f} "
                         f"wall ms per frame (steady); first frame {s['first_cpu']:.3f} CPU s, {s['first_wall']:.3f} wall s; "
                         f"RMSE {s['rmse']:.2f} mm")
            lines.append(f"  {'':6s} {'':9s}   refinement: {s['refine_ms_per_frame']:.1f} CPU ms per frame, "
                         f"{s['particles_per_frame']:.1f} particles per frame, {s['refine_ms_per_particle']:.3f} CPU ms "
                         f"({s['refine_wall_ms_per_particle']:.3f} wall ms) per particle, {s['iterations']:.2f} iterations per particle")
        for name in trees:
            a, b = res[(name, 1)], res[(name, 2)]
            same = np.array_equal(a["poses"], b["poses"])
            lines.append(f"  {method:6s} {name:9s} 1 vs 2 threads: wall {a['wall'] / b['wall']:.2f}x; poses bit-identical: {same}")
        if args.compare:
            for threads in (1, 2):
                a, b = res[("this tree", threads)], res[("compare", threads)]
                lines.append(f"  {method:6s} {threads} thread(s): refinement CPU per particle this tree / compare = "
                             f"{a['refine_ms_per_particle'] / b['refine_ms_per_particle']:.2f}x")
                lines.append(f"  {method:6s} {threads} thread(s): this tree / compare = {a['cpu'] / b['cpu']:.2f}x CPU, "
                             f"{a['wall'] / b['wall']:.2f}x wall, first frame {a['first_wall'] / b['first_wall']:.2f}x wall; "
                             f"RMSE {a['rmse']:.2f} against {b['rmse']:.2f} mm")
    lines.append(f"load average at end {os.getloadavg()[0]:.2f}")
    report(lines, args.out)


if __name__ == "__main__":
    main()
