"""End-to-end speed of the hybrid tracker at 7 x 640 x 480, all from one run: frames per second
overall and in the steady state, the CPU time per frame (core-ms, what a shared machine cannot
distort much), where it goes (reading, silhouettes, hull, tracking), 1 thread against 2, another
tree's build (the previous main) against this one, the latency from a frame's last image to its
pose, and peak memory over a long (looped) take.

    python bench/bench_end_to_end.py [--frames 120] [--compare /work/wt/base/python] [--repeats 2]
                                     [--long 3000] [--quick] [--out bench/results/end_to_end.txt]
    python bench/bench_end_to_end.py --stages-only 5 --compare /work/wt/base/python --out bench/results/front_end_stages.txt
    python bench/bench_end_to_end.py --timeline 3 --compare /work/wt/base/python --out bench/results/timeline.txt

Every timed run is a fresh subprocess with one tree's ``python/`` first on ``PYTHONPATH``; with
``--compare`` the two trees' runs alternate (this tree, the other, this tree, ...) so that both
see the same machine, and the figures quoted are the best run of each (frames/s) and the least
CPU time. Each run first times the stages one after another on one thread (CPU time), then
tracks the sequence (``hybridtrack.pipeline.track`` with the tree's own front end and
scheduler). The long take for memory runs after the timed runs. Uses a generated walk (no
outside data), centred in the default HumanEva-sized rig; nothing was tuned on it (the
front end's defaults were set on bench/bench_hull.py's and the tests' scenes).
"""

from __future__ import annotations

import argparse
import hashlib
import inspect
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from _report import report  # bench/_report.py: this script's folder is first on sys.path

ROOT = Path(__file__).resolve().parents[1]


def _sequence(work: Path, frames: int) -> Path:
    from hybridtrack.body import BodyDimensions
    from hybridtrack.cameras import Rig
    from hybridtrack.mocap import procedural
    from hybridtrack.synth import SynthConfig, center_clip, render_sequence

    seq_dir = work / "seq"
    if not (seq_dir / "ground_truth.npz").exists():
        clip, _ = center_clip(procedural.generate("walk", frames, fps=60.0, seed=2, body=BodyDimensions()))
        render_sequence(clip, seq_dir, rig=Rig.default(7, (640, 480)), config=SynthConfig(seed=0), overwrite=True)
    return seq_dir


class _Looped:
    """A sequence played ``n_frames`` long by looping its frames (for the memory check)."""

    def __init__(self, seq, n_frames: int):
        self._seq, self.n_frames = seq, n_frames
        self.rig, self.camera_names, self.fps, self.folder = seq.rig, seq.camera_names, seq.fps, seq.folder
        self.frame_names = tuple(f"{i:06d}" for i in range(n_frames))
        self.has_masks, self.ground_truth = False, None
        self.has_background = seq.has_background

    def background(self, name):
        return self._seq.background(name)

    def backgrounds(self):
        return self._seq.backgrounds()

    def read_camera(self, i, name):
        return self._seq.read_camera(i % self._seq.n_frames, name)

    def read_frame(self, i, on_error="raise"):
        return self._seq.read_frame(i % self._seq.n_frames, on_error)


def _cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def _stages(seq, fe, cfg, n: int) -> dict:
    """CPU ms per frame of reading, silhouettes and hull, one after another on one thread."""
    import cv2

    from hybridtrack.hull import visual_hull

    cv2.setNumThreads(1)
    t = {"read": 0.0, "silhouettes": 0.0, "hull": 0.0}
    for i in range(n):
        c0 = time.thread_time()
        frame = seq.read_frame(i)
        c1 = time.thread_time()
        masks = fe.background.segment(frame.images)
        c2 = time.thread_time()
        visual_hull(masks, seq.rig, cfg.hull)
        c3 = time.thread_time()
        t["read"] += c1 - c0
        t["silhouettes"] += c2 - c1
        t["hull"] += c3 - c2
    return {k: 1e3 * v / n for k, v in t.items()}


def _instrument(fe, tracker) -> list:
    """Record ``(thread, what, start, end, thread CPU)`` of every camera (read, segment, the hull's
    per-view part), hull, tracking step and condition-variable wait of the run (any tree's front end)."""
    import threading

    events: list = []

    def wrap(obj, name, what):
        f = getattr(obj, name)

        def timed(*a, **k):
            t0, c0 = time.perf_counter(), time.thread_time()
            try:
                return f(*a, **k)
            finally:
                events.append((threading.current_thread().name, what, t0, time.perf_counter(), time.thread_time() - c0))
        setattr(obj, name, timed)

    wrap(fe, "_camera", "cameras")
    wrap(fe, "_hull", "hull")
    wrap(tracker, "step", "tracking")
    wrap(threading.Condition, "wait", "wait")
    return events


def _timeline(events: list, skip: int = 5) -> dict:
    """Per thread, ms per frame of the steady state (from the end of tracking step ``skip`` to the
    last's): wall in each activity, its thread CPU, and the rest (the caller's writer and glue;
    a helper's time between jobs)."""
    steps = sorted(e[3] for e in events if e[1] == "tracking")
    a, b = steps[skip], steps[-1]
    n = len(steps) - 1 - skip
    out: dict = {"frames": n, "wall_ms_per_frame": 1e3 * (b - a) / n, "threads": {}}
    for name, what, s0, s1, c in events:
        lo, hi = max(s0, a), min(s1, b)
        if hi > lo:
            t = out["threads"].setdefault(name, {})
            t[what] = t.get(what, 0.0) + 1e3 * (hi - lo) / n
            t[what + " cpu"] = t.get(what + " cpu", 0.0) + 1e3 * c * (hi - lo) / max(s1 - s0, 1e-12) / n
    for t in out["threads"].values():
        t["rest"] = out["wall_ms_per_frame"] - sum(v for k, v in t.items() if not k.endswith(" cpu"))
    return out


def child(args) -> None:
    """One timed run in this process (whichever tree is on the path); prints one JSON line."""
    from hybridtrack.api import make_tracker
    from hybridtrack.body import BodyDimensions
    from hybridtrack.mocap import procedural
    from hybridtrack.pipeline import FrontEnd, track
    from hybridtrack.prior import VQPCAPrior
    from hybridtrack.sequence import Sequence

    body = BodyDimensions()
    prior = VQPCAPrior(n_regions=20, n_dims=3, random_state=0).fit(procedural.generate("walk", 200, 60.0, seed=1, body=body).poses)
    prior.body = body
    seq = Sequence.open(args.seq)
    stop = args.frames
    if args.stages_only:
        from hybridtrack.tracker import TrackerConfig

        cfg = TrackerConfig()
        fe = FrontEnd(seq, cfg.silhouettes, cfg.hull)
        print("RESULT " + json.dumps({"stages_serial_ms": _stages(seq, fe, cfg, min(30, stop))}))
        return
    if args.long:
        seq, stop = _Looped(seq, args.long), args.long
    tracker = make_tracker(prior, "hybrid", None, args.threads, 0)
    cfg = tracker.config
    extra = {"threads": args.threads} if "threads" in inspect.signature(FrontEnd).parameters else {}
    fe = FrontEnd(seq, cfg.silhouettes, cfg.hull, **extra)
    # Testing frames leaves the background model as it is: the timed run may use the same front end.
    out = {"stages_serial_ms": _stages(seq, fe, cfg, min(20, stop)) if not args.long else {}}
    events = _instrument(fe, tracker) if args.timeline else None
    c0, t0 = _cpu(), time.perf_counter()
    _, s = track(seq, tracker, Path(args.run_out), stop=stop, front_end=fe)
    wall, cpu = time.perf_counter() - t0, _cpu() - c0
    if events is not None:
        out["timeline"] = _timeline(events)
    t = s["timing"]
    n = s["frames_done"]
    out.update({"frames": n, "wall": wall, "first": t["first_frame_seconds"], "overall": t["frames_per_second"],
                "steady": (n - 1) / max(t["wall_seconds"] - t["first_frame_seconds"], 1e-9),
                "cpu_ms_per_frame": 1e3 * cpu / n, "front_end_ms": 1e3 * t["front_end_seconds_mean"],
                "tracking_ms": 1e3 * t["tracking_seconds_mean"], "stages_ms": t.get("stages_ms_mean", {}),
                "rmse": s.get("metrics", {}).get("rmse_mm"),
                "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0})
    rows = [json.loads(line) for line in (Path(args.run_out) / "frames.jsonl").read_text().splitlines()]
    lat = [r["timings"]["latency"] for r in rows[1:] if "latency" in r.get("timings", {})]
    if lat:
        out["latency_ms_mean"], out["latency_ms_max"] = 1e3 * float(np.mean(lat)), 1e3 * float(np.max(lat))
    raw = np.array([r["pose"] for r in rows], dtype=np.float64)   # the filter's own, frame by frame
    out["poses_sha"] = hashlib.sha256(np.ascontiguousarray(raw).tobytes()).hexdigest()[:16]
    print("RESULT " + json.dumps(out))


def _run(tree_python: str, seq: Path, out: Path, threads: int, frames: int, long: int = 0, stages_only: bool = False,
         timeline: bool = False) -> dict:
    env = dict(os.environ, PYTHONPATH=tree_python)
    cmd = [sys.executable, str(Path(__file__).resolve()), "--child", "--seq", str(seq), "--run-out", str(out),
           "--threads", str(threads), "--frames", str(frames), "--long", str(long)] + (["--stages-only", "1"] if stages_only else []) \
        + (["--timeline", "1"] if timeline else [])
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True)
    for line in proc.stdout.splitlines():
        if line.startswith("RESULT "):
            return json.loads(line[7:])
    raise RuntimeError(f"timed run failed ({' '.join(cmd)}):\n{proc.stderr[-3000:]}")


def _line(name: str, threads: int, r: dict) -> str:
    st = r["stages_ms"]
    split = ", ".join(f"{k} {st[k]:.1f}" for k in ("read", "silhouettes", "hull", "tracking") if k in st)
    lat = (f"; latency last image -> pose {r['latency_ms_mean']:.0f} ms mean, {r['latency_ms_max']:.0f} ms max "
           f"({r['latency_ms_max'] / (1e3 / max(r['steady'], 1e-9)):.1f} frame periods)") if "latency_ms_mean" in r else ""
    return (f"  {name:4s} {threads} thread(s): {r['overall']:.1f} frames/s overall, {r['steady']:.1f} steady "
            f"(first frame {r['first']:.2f} s); CPU {r['cpu_ms_per_frame']:.0f} core-ms per frame; wall per frame: "
            f"front end {r['front_end_ms']:.1f} ms, tracking {r['tracking_ms']:.1f} ms"
            f"{'; in the run (read, silhouettes, hull CPU; tracking wall) ms: ' + split if split else ''}"
            f"{lat}; RMSE {r['rmse']:.2f} mm; poses {r['poses_sha']}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=120)
    ap.add_argument("--compare", metavar="PYTHON_DIR", help="another tree's python/ folder (e.g. the previous main's) to time beside this one")
    ap.add_argument("--repeats", type=int, default=2, help="timed runs per (tree, threads), alternating")
    ap.add_argument("--long", type=int, default=3000, help="frames of the looped take for peak memory (0 = skip)")
    ap.add_argument("--quick", action="store_true", help="60 frames, one repeat, a 600-frame looped take")
    ap.add_argument("--work", default=str(ROOT / "bench" / "work" / "end_to_end"))
    ap.add_argument("--out", default=str(ROOT / "bench" / "results" / "end_to_end.txt"))
    ap.add_argument("--stages-only", type=int, default=0, metavar="N",
                    help="only the serial stage CPU times (30 frames), N alternating runs per tree: the figure a loaded machine distorts least")
    ap.add_argument("--timeline", type=int, default=0, metavar="N",
                    help="only per-thread timelines at 2 threads (busy, CPU, waiting, per frame), N alternating runs per tree")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--seq", help=argparse.SUPPRESS)
    ap.add_argument("--run-out", help=argparse.SUPPRESS)
    ap.add_argument("--threads", type=int, default=1, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        return child(args)
    if args.quick:
        args.frames, args.repeats, args.long = min(args.frames, 60), 1, min(args.long, 600)
    work = Path(args.work)
    seq_dir = _sequence(work, max(args.frames, 120))
    here = str(ROOT / "python")
    trees = {"now": here} | ({"base": str(Path(args.compare).resolve())} if args.compare else {})
    load0 = os.getloadavg()
    if args.stages_only:
        return _stages_only(trees, seq_dir, work, args, load0)
    if args.timeline:
        return _timelines(trees, seq_dir, work, args, load0)
    runs: dict[tuple[str, int], list[dict]] = {}
    for rep in range(args.repeats):
        for threads in (1, 2):
            for name, tree in trees.items():
                r = _run(tree, seq_dir, work / f"run_{name}_{threads}", threads, args.frames)
                runs.setdefault((name, threads), []).append(r)
                print(f"  [{rep}] {name} {threads} thread(s): {r['steady']:.1f} frames/s steady, "
                      f"{r['cpu_ms_per_frame']:.0f} core-ms per frame", flush=True)
    best = {k: max(v, key=lambda r: r["steady"]) for k, v in runs.items()}
    least_cpu = {k: min(r["cpu_ms_per_frame"] for r in v) for k, v in runs.items()}
    serial = {k: {s: min(r["stages_serial_ms"][s] for r in v) for s in ("read", "silhouettes", "hull")}
              for k, v in runs.items()}
    load1 = os.getloadavg()
    long = _run(here, seq_dir, work / "run_long", 2, args.frames, long=args.long) if args.long else None

    lines = [f"end to end, hybrid (40 particles), 7 cameras x 640 x 480, {args.frames} frames of a generated walk; "
             f"{os.cpu_count()} cores, load average {load0[0]:.1f} at start, {load1[0]:.1f} at the end of the timed runs; "
             f"{args.repeats} alternating run(s) per (tree, threads): frames/s the best run, CPU the least"]
    for name in trees:
        st = serial[(name, 1)]
        lines.append(f"  {name:4s} stages, one after another on one thread (CPU ms per frame, 20 frames): "
                     f"read 7 JPEGs {st['read']:.1f}, silhouettes {st['silhouettes']:.1f}, hull {st['hull']:.1f}, "
                     f"front end {sum(st.values()):.1f}")
    for name in trees:
        for threads in (1, 2):
            lines.append(_line(name, threads, best[(name, threads)]))
    now1, now2 = best[("now", 1)], best[("now", 2)]
    same = len({r["poses_sha"] for k, v in runs.items() if k[0] == "now" for r in v}) == 1
    lines.append(f"  now: 2 threads against 1: {now2['steady'] / now1['steady']:.2f}x steady state (target 1.7x); "
                 f"poses bit-identical for 1 and 2 threads and every repeat: {same}")
    if "base" in trees:
        b1, b2 = best[("base", 1)], best[("base", 2)]
        lines.append(f"  now against base: 2 threads {now2['steady'] / b2['steady']:.2f}x, 1 thread "
                     f"{now1['steady'] / b1['steady']:.2f}x frames/s (steady; target 2.1x); CPU per frame "
                     f"{least_cpu[('now', 1)] / least_cpu[('base', 1)]:.2f}x (1 thread), "
                     f"{least_cpu[('now', 2)] / least_cpu[('base', 2)]:.2f}x (2 threads); front end alone (serial CPU) "
                     f"{sum(serial[('now', 1)].values()) / sum(serial[('base', 1)].values()):.2f}x; RMSE "
                     f"{now2['rmse']:.2f} against {b2['rmse']:.2f} mm (target within +0.5)")
        lines.append(f"  base: 2 threads against 1: {b2['steady'] / b1['steady']:.2f}x")
    verdict = "met" if now2["steady"] >= 30 else f"missed by {30 / now2['steady']:.2f}x at this load"
    lines.append(f"  target 30 frames/s (now, 2 threads, steady): {verdict}")
    if long:
        lines.append(f"  memory: a {long['frames']}-frame looped take (now, 2 threads, after the timed runs): peak RSS "
                     f"{long['peak_rss_mb']:.0f} MB against {now2['peak_rss_mb']:.0f} MB for {now2['frames']} frames "
                     f"({long['steady']:.1f} frames/s there)")
    report(lines, args.out)


def _stages_only(trees: dict, seq_dir: Path, work: Path, args, load0) -> None:
    """The serial stages' CPU ms per frame, the trees alternating ``args.stages_only`` times; the
    least of each tree's runs and the ratio to the other tree."""
    got: dict[str, list[dict]] = {name: [] for name in trees}
    for rep in range(args.stages_only):
        for name, tree in trees.items():
            r = _run(tree, seq_dir, work / f"run_{name}_stages", 1, args.frames, stages_only=True)["stages_serial_ms"]
            got[name].append(r)
            print(f"  [{rep}] {name}: " + ", ".join(f"{k} {v:.2f}" for k, v in r.items()), flush=True)
    least = {name: {k: min(r[k] for r in rs) for k in ("read", "silhouettes", "hull")} for name, rs in got.items()}
    load1 = os.getloadavg()
    lines = [f"front-end stages one after another on one thread, CPU ms per frame (30 frames of the generated walk, 7 x 640 x 480), "
             f"{args.stages_only} alternating runs per tree, the least; load average {load0[0]:.1f} at start, {load1[0]:.1f} at the end"]
    for name, st in least.items():
        lines.append(f"  {name:4s} read 7 JPEGs {st['read']:.2f}, silhouettes {st['silhouettes']:.2f}, hull {st['hull']:.2f}, "
                     f"front end {sum(st.values()):.2f}")
    if "base" in least:
        n, b = least["now"], least["base"]
        lines.append("  now against base: " + ", ".join(f"{k} {n[k] / b[k]:.3f}x" for k in n)
                     + f", front end {sum(n.values()) / sum(b.values()):.3f}x")
    report(lines, args.out)


def _timelines(trees: dict, seq_dir: Path, work: Path, args, load0) -> None:
    """Where each thread's time goes at 2 threads, the trees alternating ``args.timeline`` times:
    ms per frame of the steady state (the caller's writer included), the fastest run of each."""
    got: dict[str, list[dict]] = {name: [] for name in trees}
    for rep in range(args.timeline):
        for name, tree in trees.items():
            r = _run(tree, seq_dir, work / f"run_{name}_timeline", 2, args.frames, timeline=True)
            got[name].append(r)
            print(f"  [{rep}] {name}: {r['steady']:.1f} frames/s steady", flush=True)
    load1 = os.getloadavg()
    lines = [f"per-thread timelines at 2 threads, ms per frame of the steady state ({args.frames} frames of the generated walk, "
             f"7 x 640 x 480, hybrid 40 particles), {args.timeline} alternating runs per tree, the fastest; load average "
             f"{load0[0]:.1f} at start, {load1[0]:.1f} at the end; wall in each activity (its thread CPU); rest = the "
             "caller's writer and glue, a helper's time between jobs"]
    for name, rs in got.items():
        r = max(rs, key=lambda r: r["steady"])
        tl = r["timeline"]
        lines.append(f"  {name:4s} {r['steady']:.1f} frames/s steady, wall {tl['wall_ms_per_frame']:.2f} ms per frame")
        for thread, t in sorted(tl["threads"].items()):
            parts = ", ".join(f"{k} {t[k]:.2f}" + (f" ({t[k + ' cpu']:.2f})" if k + " cpu" in t and k != "wait" else "")
                              for k in ("cameras", "hull", "tracking", "wait", "rest") if k in t)
            lines.append(f"    {thread}: {parts}")
    report(lines, args.out)


if __name__ == "__main__":
    main()
