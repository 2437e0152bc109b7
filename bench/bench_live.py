"""Live tracking with 7 simulated cameras at 640 x 480 and 30 frames/s, at 1 and 2 threads, with
and without the adaptive budget (``--budget auto``), all from one run of this script:

* frames/s in and out, and out against the *offline* throughput of the same frames: after each
  live run its tracked instants (the same images, frame numbers and cameras) are replayed
  through the same front end and a fresh tracker as fast as they go, the next instant's front
  end overlapping the tracking as live does, without sources, grouping or outputs (the ratio
  live / offline is what the live loop costs: 1 = nothing);
* latency (last image to pose out) median and p95, and its parts (queue: waiting to be picked;
  front end: decoding, silhouettes, hull; handoff: waiting for the tracker; tracking; output:
  frames.jsonl, the HTTP line, the smoother); the instant's assembly (its first to last image);
* drop rate; peak RSS and the RSS slope after the first quarter (the run keeps every tracked
  instant's result for the final track.npz, ~1.7 kB each: at 25 instants/s ~2 MB/min);
* the accuracy: live joints against the offline replay without budget (0 mm when the budget is
  off: the same poses) and both against the ground truth, mean joint error in mm;
* a run where one camera stalls for 2 s and another dies (``--no-faults`` skips it), and with
  ``--minutes M`` one long run (2 threads, budget auto) for memory (its first 600 instants
  replayed offline).

    python bench/bench_live.py [--seconds 30] [--quick] [--minutes 10] [--out bench/results/live.txt]
    python bench/bench_live.py --threads '' --no-faults --minutes 10 --out /tmp/live_long.txt   # the long run alone

Each simulated camera is a :class:`hybridtrack.live.PlaybackSource` on its own thread playing a
rendered walk (30 frames, decoded once, played back and forth) at 30 frames/s with 2 ms of
timestamp jitter; a frame is handed over (not copied) only when its instant is tracked. The
background is learnt live from the first 2 s of the empty scene, as the command does. The motion
prior is trained on another walk (procedural seed 1; the played walk is seed 2, held out from the
prior). The budget's levels were chosen on the played walk (``--levels`` measures them there and
on a held-out walk, seed 5: ``bench/results/live_levels.txt``); its thresholds were set a priori.
Targets (issue 17): latency p95 <= 67 ms + one frame's work, drops <= 5 %, memory flat.
"""

from __future__ import annotations

import argparse
import os
import queue
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
FPS = 30.0
ECHO = None
PARTS = ("queue", "front_end", "handoff", "tracking", "output")


def rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def sample_memory(stop: threading.Event, out: list) -> None:
    t0 = time.monotonic()
    while not stop.wait(1.0):
        out.append((time.monotonic() - t0, rss_mb()))


def replay_offline(instants, front_end, tracker, levels=None, scaled=None) -> tuple[list, float, float]:
    """Track ``instants`` (``(frame, images)``) as fast as they go, the next one's front end
    overlapping the tracking (a thread and a one-slot queue, as live): ``(results, wall s, cpu s)``.
    ``levels``: the budget level of each instant, set as live set it (``None``: level 0)."""
    from hybridtrack.live import Budget, BudgetConfig, BudgetController

    q: queue.Queue = queue.Queue(maxsize=1)
    budget = Budget(tracker, front_end, BudgetController(1 / FPS, BudgetConfig()), scaled) if levels is not None else None

    def produce():
        for i, (frame, images) in enumerate(instants):
            if budget is not None:
                budget.apply(levels[i], tracker=False)
            q.put((i, frame, front_end.observe(images)[0]))
        q.put(None)

    t, c = time.monotonic(), time.process_time()
    th = threading.Thread(target=produce, daemon=True)
    th.start()
    out = []
    while (item := q.get()) is not None:
        if budget is not None:
            budget.apply(levels[item[0]], front_end=False)
        out.append(tracker.step(item[2], item[1]))
    th.join()
    return out, time.monotonic() - t, time.process_time() - c


def run_once(seq, prior, frames, truth, threads: int, seconds: float, budget: bool, faults: bool = False,
             replay_limit: int | None = None) -> dict:
    from hybridtrack.api import make_tracker
    from hybridtrack.live import BudgetConfig, LiveConfig, LiveRun, PlaybackSource
    from hybridtrack.live.run import LiveFrontEnd

    tracker = make_tracker(prior, "hybrid", threads=threads, seed=0)
    sources = []
    for c, name in enumerate(seq.camera_names):
        kw = {}
        if faults and c == 2:
            kw["stall"] = (int(FPS * (8 + seconds / 4)), 2.0)
        if faults and c == 4:
            kw["die_at"] = int(FPS * (8 + seconds / 2))
        sources.append(PlaybackSource(name, frames[c].__getitem__, len(frames[c]), FPS, jitter=0.002, seed=c,
                                      lead_in=seq.background(name), lead_in_seconds=2.5, loop=True, **kw))
    memory: list = []
    stop = threading.Event()
    sampler = threading.Thread(target=sample_memory, args=(stop, memory), daemon=True)
    sampler.start()
    config = LiveConfig(fps=FPS, background_seconds=2.0, budget=BudgetConfig() if budget else None)
    run = LiveRun(sources, seq.rig, tracker, config, echo=ECHO)
    summary = run.run(duration=seconds)
    stop.set()
    sampler.join()
    live = summary["live"]
    results = run.results[1:]  # after the first (initialisation) frame
    lat = np.array([r.timings["latency"] + r.timings["output"] for r in results])
    parts = {k: np.array([r.timings[k] for r in results]) for k in PARTS + ("assembly",)}
    work = parts["front_end"] + parts["tracking"]
    t, m = np.array(memory).T if memory else (np.zeros(1), np.zeros(1))
    late = t >= t[-1] / 4
    slope = float(np.polyfit(t[late], m[late], 1)[0] * 60) if late.sum() >= 3 else float("nan")

    # The same instants offline: their take frames, cameras and frame numbers.
    by_name = {n: i for i, n in enumerate(seq.camera_names)}
    instants, takes = [], []
    for r, used, idx in zip(run.results, run.cameras_used, run.tracked_indices):
        ks = {n: sources[by_name[n]].take_frame(j) for n, j in idx.items() if n in used}
        instants.append((r.frame, {n: frames[by_name[n]][k] for n, k in ks.items()}))
        takes.append(int(np.bincount(list(ks.values())).argmax()) if ks else -1)
    instants = instants[:replay_limit]
    pool = ThreadPoolExecutor(max_workers=max(1, threads), thread_name_prefix="bench-replay")

    def replay(levels=None):
        fe = LiveFrontEnd(run.rig, run.background, tracker.config.hull, pool)
        return replay_offline(instants, fe, make_tracker(prior, "hybrid", threads=threads, seed=0), levels, run._scaled)

    # Offline without budget: the poses the budget's are compared with.
    offline, wall, cpu_off = replay()
    if budget:
        # Throughput: offline at the levels live used, instant by instant.
        _, wall, cpu_off = replay([r.timings.get("budget_level", 0) for r in run.results[:len(instants)]])
    pool.shutdown()
    n_off = len(offline)
    live_j = np.array([r.joints for r in run.results[:n_off]])
    off_j = np.array([r.joints for r in offline])
    takes = np.array(takes[:n_off])
    ok = takes >= 0
    gt = truth[takes[ok]]

    def err(a, b):
        e = np.linalg.norm(a - b, axis=-1).mean(axis=-1)
        return float(np.nanmean(e[1:])) if len(e) > 1 else float("nan")

    n = len(run.results)
    return {
        "threads": threads, "budget": budget, "live": live, "n": n,
        "work_ms": 1e3 * float(np.median(work)), "lat_med": 1e3 * float(np.median(lat)),
        "lat_p95": 1e3 * float(np.percentile(lat, 95)),
        "parts": {k: (1e3 * float(np.median(v)), 1e3 * float(np.percentile(v, 95))) for k, v in parts.items()},
        "over_med": 1e3 * float(np.median(lat - work)), "over_p95": 1e3 * float(np.percentile(lat - work, 95)),
        "n_off": n_off, "offline_fps": (n_off - 1) / max(wall - offline[0].seconds, 1e-9) if n_off > 1 else float("nan"),
        "live_fps": live["fps_out"], "cpu_live_per_frame": live["cpu_ms_per_instant"],
        "cpu_off_per_frame": 1e3 * cpu_off / max(n_off, 1),
        "err_live_offline": err(live_j, off_j), "err_live_gt": err(live_j[ok], gt), "err_off_gt": err(off_j[ok], gt),
        "rss_start": float(m[late][0]) if late.any() else float("nan"), "rss_end": float(m[-1]),
        "rss_slope": slope, "n_cams": [len(c) for c in run.cameras_used],
    }


def levels_table(seq, prior, threads: int = 2) -> list[str]:
    """Each default budget level held fixed over the take played forward and back (59 frames, no
    drops): CPU per frame of the front end and of tracking, and the mean joint error against the
    ground truth (mm, after the first frame)."""
    from hybridtrack.api import make_tracker
    from hybridtrack.live import Budget, BudgetConfig, BudgetController, scaled_backgrounds
    from hybridtrack.live.run import LiveFrontEnd, fit_background

    truth = np.load(seq.folder / "ground_truth.npz")["joints"]
    order = list(range(seq.n_frames)) + list(range(seq.n_frames - 2, -1, -1))
    images = [{n: seq.read_camera(i, n)[0] for n in seq.camera_names} for i in range(seq.n_frames)]
    pool = ThreadPoolExecutor(max_workers=threads)
    config = BudgetConfig()
    sil = make_tracker(prior, "hybrid", threads=threads, seed=0).config.silhouettes
    empty = {n: seq.background(n) for n in seq.camera_names}
    base = fit_background(empty, sil, pool)
    scaled = scaled_backgrounds(config.levels, lambda c: fit_background(empty, c, pool), sil)
    out = []
    for k, level in enumerate(config.levels):
        tracker = make_tracker(prior, "hybrid", threads=threads, seed=0)
        fe = LiveFrontEnd(seq.rig, base, tracker.config.hull, pool)
        budget = Budget(tracker, fe, BudgetController(1 / FPS, config), scaled)
        budget.apply(k)
        cpu_fe = cpu_tr = 0.0
        errs = []
        for f, i in enumerate(order):
            c0 = time.process_time()
            obs = fe.observe(images[i])[0]
            c1 = time.process_time()
            r = tracker.step(obs, f)
            c2 = time.process_time()
            if f:
                cpu_fe, cpu_tr = cpu_fe + c1 - c0, cpu_tr + c2 - c1
                errs.append(float(np.linalg.norm(r.joints - truth[i], axis=-1).mean()))
        n = len(order) - 1
        out.append(f"    level {k} {level}: front end {1e3 * cpu_fe / n:.0f} ms, tracking {1e3 * cpu_tr / n:.0f} ms CPU "
                   f"per frame; joint error mean {np.mean(errs):.1f} mm, max {np.max(errs):.1f} mm")
        print(out[-1], flush=True)
    pool.shutdown()
    return out


def main(argv=None):
    from hybridtrack.body import BodyDimensions
    from hybridtrack.cameras import Rig
    from hybridtrack.mocap import procedural
    from hybridtrack.prior import VQPCAPrior
    from hybridtrack.sequence import Sequence
    from hybridtrack.synth import SynthConfig, center_clip, render_sequence

    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seconds", type=float, default=30.0, help="seconds of tracking per run (after the background)")
    ap.add_argument("--quick", action="store_true", help="10 s per run, no fault run")
    ap.add_argument("--threads", default="1,2", help="thread counts of the short runs ('' for none: --minutes alone)")
    ap.add_argument("--budgets", default="off,auto", help="which budgets to run: off, auto or both")
    ap.add_argument("--no-faults", action="store_true", help="skip the run with a stalled and a dead camera")
    ap.add_argument("--minutes", type=float, default=0.0, help="then one long run (2 threads, budget auto) for memory")
    ap.add_argument("--levels", metavar="FILE", help="only the budget levels' cost and accuracy, on the bench's "
                    "walk and a held-out one, written to FILE (bench/results/live_levels.txt)")
    ap.add_argument("--work", default=str(ROOT / "bench" / "work" / "live"))
    ap.add_argument("--out", default=str(ROOT / "bench" / "results" / "live.txt"))
    args = ap.parse_args(argv)
    seconds = 10.0 if args.quick else args.seconds
    body = BodyDimensions()
    seq_dir = Path(args.work) / "seq"
    if not (seq_dir / "ground_truth.npz").exists():
        clip, _ = center_clip(procedural.generate("walk", 30, fps=FPS, seed=2, body=body))
        render_sequence(clip, seq_dir, rig=Rig.default(7, (640, 480)), config=SynthConfig(seed=0), overwrite=True)
    prior = VQPCAPrior(n_regions=20, n_dims=3, random_state=0).fit(procedural.generate("walk", 200, FPS, seed=1, body=body).poses)
    prior.body = body
    seq = Sequence.open(seq_dir)
    if args.levels:
        held = Path(args.work) / "heldout"
        if not (held / "ground_truth.npz").exists():
            clip, _ = center_clip(procedural.generate("walk", 30, fps=FPS, seed=5, body=body))
            render_sequence(clip, held, rig=Rig.default(7, (640, 480)), config=SynthConfig(seed=7), overwrite=True)
        lines = [f"budget levels held fixed, 7 cameras x 640 x 480, hybrid (40 particles), 2 threads; load average "
                 f"{os.getloadavg()[0]:.2f} (CPU times are inflated by the load)",
                 "  the bench's walk (procedural seed 2, render seed 0; the levels were chosen on it):"]
        lines += levels_table(seq, prior)
        lines.append("  held out: another walk (procedural seed 5, render seed 7), not used to choose the levels:")
        lines += levels_table(Sequence.open(held), prior)
        Path(args.levels).write_text("\n".join(lines) + "\n")
        print(f"written to {args.levels}")
        return
    frames = [[seq.read_camera(i, n)[0] for i in range(seq.n_frames)] for n in seq.camera_names]
    truth = np.load(seq_dir / "ground_truth.npz")["joints"]
    lines = [f"live, hybrid (40 particles), 7 simulated cameras x 640 x 480 at {FPS:.0f} frames/s, {seconds:.0f} s "
             f"per run after 2 s of background; {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at start"]

    def report(r, label):
        lv = r["live"]
        target = 67.0 + r["work_ms"]
        p = r["parts"]
        lines.append(
            f"  {label}: in {lv['fps_in']:.1f}/s, out {lv['fps_out']:.1f}/s (offline replay of the same "
            f"{r['n_off']} instants {r['offline_fps']:.1f}/s: live/offline {r['live_fps'] / r['offline_fps']:.2f}; CPU per "
            f"tracked instant live {r['cpu_live_per_frame']:.0f} ms, offline {r['cpu_off_per_frame']:.0f} ms); "
            f"dropped {lv['dropped']} of {lv['instants_formed']} ({100 * lv['drop_rate']:.1f} %, target <= 5 %: "
            f"{'met' if lv['drop_rate'] <= 0.05 else 'missed'})")
        lines.append(
            f"      latency median {r['lat_med']:.0f} ms, p95 {r['lat_p95']:.0f} ms (target <= 67 + one frame's work "
            f"{r['work_ms']:.0f} = {target:.0f} ms: {'met' if r['lat_p95'] <= target else 'missed'}); parts median/p95 ms: "
            + ", ".join(f"{k} {p[k][0]:.0f}/{p[k][1]:.0f}" for k in PARTS)
            + f"; instant assembly {p['assembly'][0]:.0f}/{p['assembly'][1]:.0f}; latency minus the frame's own work "
              f"median {r['over_med']:.0f}, p95 {r['over_p95']:.0f} ms (<= 67: {'met' if r['over_p95'] <= 67 else 'missed'})")
        extra = ""
        if "budget" in lv:
            extra = f"; budget: instants per level {lv['budget']['frames_at_level']}, {lv['budget']['changes']} changes"
        lines.append(
            f"      accuracy (mean joint error): live vs offline replay {r['err_live_offline']:.1f} mm; vs ground truth "
            f"live {r['err_live_gt']:.1f} mm, offline replay {r['err_off_gt']:.1f} mm{extra}")
        lines.append(
            f"      memory: peak RSS {lv['peak_rss_mb']:.0f} MB; RSS {r['rss_start']:.0f} -> {r['rss_end']:.0f} MB "
            f"after the first quarter, slope {r['rss_slope']:+.1f} MB/min; max instants held {lv['max_open_instants']}")
        for line in lines[-4:]:
            print(line, flush=True)

    budgets = [b.strip() == "auto" for b in args.budgets.split(",")]
    for threads in [int(t) for t in args.threads.split(",") if t.strip()]:
        for budget in budgets:
            r = run_once(seq, prior, frames, truth, threads, seconds, budget)
            report(r, f"{threads} thread(s), budget {'auto' if budget else 'off'}")
    if not (args.no_faults or args.quick):
        r = run_once(seq, prior, frames, truth, 2, seconds, True, faults=True)
        report(r, "2 threads, budget auto, C3 stalls 2 s, C5 dies")
        cams = r["live"]["cameras"]
        lines.append("      frames per camera: " + ", ".join(f"{n} {c['frames']}" + (" (died)" if c["error"] else "")
                                                        for n, c in cams.items())
                     + "; instants tracked with 7/6/5/4/3 cameras: "
                     + "/".join(str(r["n_cams"].count(k)) for k in (7, 6, 5, 4, 3)))
        print(lines[-1])
    if args.minutes > 0:
        r = run_once(seq, prior, frames, truth, 2, 60 * args.minutes, True, replay_limit=600)
        report(r, f"long run, {args.minutes:g} min, 2 threads, budget auto")
    lines.append(f"  load average {os.getloadavg()[0]:.2f} at the end")
    Path(args.out).write_text("\n".join(lines) + "\n")
    print(f"written to {args.out}")


if __name__ == "__main__":
    main()
