"""Live tracking with 7 simulated cameras at 640 x 480 and 30 frames/s: frames/s in and out,
latency (last image to pose) median and p95, drop rate, memory, at 1 and 2 threads; then a run
where one camera stalls for 2 s and another dies, to show that the others go on.

    python bench/bench_live.py [--seconds 60] [--quick] [--out bench/results/live.txt]

Each simulated camera is a :class:`hybridtrack.live.PlaybackSource` on its own thread playing a
rendered walk (30 frames, decoded once, played back and forth) at 30 frames/s with 2 ms of
timestamp jitter; the background is learnt live from the first 2 s of the empty scene, as the
command does. Memory: the resident set sampled every second; "flat" is judged on its slope after
the first quarter of the run (the 30 x 7 preloaded frames, ~190 MB, are in it from the start).
Targets (issue 17): latency p95 <= 67 ms + one frame's work, drops <= 5 %, memory flat.
"""

from __future__ import annotations

import argparse
import os
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
FPS = 30.0
ECHO = None


def rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def sample_memory(stop: threading.Event, out: list) -> None:
    t0 = time.monotonic()
    while not stop.wait(1.0):
        out.append((time.monotonic() - t0, rss_mb()))


def run_once(seq, prior, threads: int, seconds: float, faults: bool = False) -> dict:
    from hybridtrack.api import make_tracker
    from hybridtrack.live import LiveConfig, LiveRun, PlaybackSource

    tracker = make_tracker(prior, "hybrid", threads=threads, seed=0)
    frames = [[seq.read_camera(i, n)[0] for i in range(seq.n_frames)] for n in seq.camera_names]
    sources = []
    for c, name in enumerate(seq.camera_names):
        kw = {}
        if faults and c == 2:
            kw["stall"] = (int(FPS * (8 + seconds / 4)), 2.0)
        if faults and c == 4:
            kw["die_at"] = int(FPS * (8 + seconds / 2))
        sources.append(PlaybackSource(name, frames[c].__getitem__, len(frames[c]), FPS, jitter=0.002, seed=c,
                                      lead_in=seq.background(name), lead_in_seconds=2.5, loop=True, **kw))
    del frames
    memory: list = []
    stop = threading.Event()
    sampler = threading.Thread(target=sample_memory, args=(stop, memory), daemon=True)
    sampler.start()
    run = LiveRun(sources, seq.rig, tracker, LiveConfig(fps=FPS, background_seconds=2.0), echo=ECHO)
    summary = run.run(duration=seconds)
    stop.set()
    sampler.join()
    live = summary["live"]
    results = run.results[1:]  # after the first (initialisation) frame
    work = np.array([r.seconds for r in results])
    front = np.array([r.timings["front_end"] for r in results])
    lat = np.array([r.timings["latency"] for r in results])
    t, m = np.array(memory).T if memory else (np.zeros(1), np.zeros(1))
    late = t >= t[-1] / 4
    slope = float(np.polyfit(t[late], m[late], 1)[0] * 60) if late.sum() >= 3 else float("nan")
    return {
        "threads": threads, "live": live, "work_ms": 1e3 * float(np.median(work)),
        "front_ms": 1e3 * float(np.median(front)), "track_ms": 1e3 * float(np.median(work - front)),
        "lat_med": 1e3 * float(np.median(lat)), "lat_p95": 1e3 * float(np.percentile(lat, 95)),
        # What the live machinery adds to a frame's own work: the wait for its pick and for the tracker.
        "over_med": 1e3 * float(np.median(lat - work)), "over_p95": 1e3 * float(np.percentile(lat - work, 95)),
        "rss_start": float(m[late][0]) if late.any() else float("nan"), "rss_end": float(m[-1]),
        "rss_slope": slope, "n_cams": [len(c) for c in run.cameras_used],
    }


def main(argv=None):
    from hybridtrack.body import BodyDimensions
    from hybridtrack.cameras import Rig
    from hybridtrack.mocap import procedural
    from hybridtrack.prior import VQPCAPrior
    from hybridtrack.sequence import Sequence
    from hybridtrack.synth import SynthConfig, center_clip, render_sequence

    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seconds", type=float, default=60.0, help="seconds of tracking per run (after the background)")
    ap.add_argument("--quick", action="store_true", help="20 s per run")
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--no-faults", action="store_true", help="skip the run with a stalled and a dead camera")
    ap.add_argument("--work", default=str(ROOT / "bench" / "work" / "live"))
    ap.add_argument("--out", default=str(ROOT / "bench" / "results" / "live.txt"))
    args = ap.parse_args(argv)
    seconds = 20.0 if args.quick else args.seconds
    body = BodyDimensions()
    seq_dir = Path(args.work) / "seq"
    if not (seq_dir / "ground_truth.npz").exists():
        clip, _ = center_clip(procedural.generate("walk", 30, fps=FPS, seed=2, body=body))
        render_sequence(clip, seq_dir, rig=Rig.default(7, (640, 480)), config=SynthConfig(seed=0), overwrite=True)
    prior = VQPCAPrior(n_regions=20, n_dims=3, random_state=0).fit(procedural.generate("walk", 200, FPS, seed=1, body=body).poses)
    prior.body = body
    seq = Sequence.open(seq_dir)
    lines = [f"live, hybrid (40 particles), 7 simulated cameras x 640 x 480 at {FPS:.0f} frames/s, {seconds:.0f} s "
             f"per run after 2 s of background; {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at start"]

    def report(r, label):
        lv = r["live"]
        target = 67.0 + r["work_ms"]
        lines.append(
            f"  {label}: in {lv['fps_in']:.1f}/s, out {lv['fps_out']:.1f}/s; latency median {r['lat_med']:.0f} ms, "
            f"p95 {r['lat_p95']:.0f} ms (target <= 67 + one frame's work {r['work_ms']:.0f} = {target:.0f} ms: "
            f"{'met' if r['lat_p95'] <= target else 'missed'}); dropped {lv['dropped']} of {lv['instants_formed']} "
            f"({100 * lv['drop_rate']:.1f} %, target <= 5 %: {'met' if lv['drop_rate'] <= 0.05 else 'missed'}); "
            f"per frame: front end {r['front_ms']:.0f} ms, tracking {r['track_ms']:.0f} ms (median); latency minus the "
            f"frame's own work: median {r['over_med']:.0f} ms, p95 {r['over_p95']:.0f} ms "
            f"(<= 67 ms: {'met' if r['over_p95'] <= 67 else 'missed'})")
        lines.append(
            f"      memory: peak RSS {lv['peak_rss_mb']:.0f} MB; RSS {r['rss_start']:.0f} -> {r['rss_end']:.0f} MB "
            f"after the first quarter, slope {r['rss_slope']:+.1f} MB/min; max instants held {lv['max_open_instants']}")
        print(lines[-2])
        print(lines[-1])

    for threads in [int(t) for t in args.threads.split(",")]:
        report(run_once(seq, prior, threads, seconds), f"{threads} thread(s)")
    if not args.no_faults:
        r = run_once(seq, prior, 2, seconds, faults=True)
        report(r, "2 threads, C3 stalls 2 s, C5 dies")
        cams = r["live"]["cameras"]
        lines.append("      frames per camera: " + ", ".join(f"{n} {c['frames']}" + (" (died)" if c["error"] else "")
                                                        for n, c in cams.items())
                     + f"; instants tracked with 7/6/5 cameras: "
                       f"{r['n_cams'].count(7)}/{r['n_cams'].count(6)}/{r['n_cams'].count(5)}")
        print(lines[-1])
    lines.append("  the per-frame work is the speed issue's (another branch); with it faster, out/s rises and drops fall")
    Path(args.out).write_text("\n".join(lines) + "\n")
    print(f"written to {args.out}")


if __name__ == "__main__":
    main()
