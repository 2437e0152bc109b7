"""Many takes: serial ``hybridtrack track`` one after another against ``hybridtrack batch`` on a
local Ray with 1 and 2 workers. Takes per hour, and the overhead Ray adds, in one run.

    nice -n 10 python bench/bench_batch.py [--quick] [--out bench/results/batch.txt]

Six generated walks (no outside data), each a take of its own (7 cameras x 320 x 240, 40
frames; ``--quick``: 4 cameras x 160 x 120, 12 frames), hybrid with 40 particles, one thread per
take everywhere, so the workers are the only parallelism:

* ``serial track``: six ``hybridtrack track`` processes one after another (what a lab runs today);
* ``serial in-process``: six :func:`hybridtrack.api.track_sequence` calls in one process (the
  tracking alone, no process start or imports);
* ``batch, N workers``: ``hybridtrack batch --cpus N --threads-per-take 1``, the whole command.

Ray's overhead is the 1-worker batch's wall clock less its takes' own wall clocks (from the same
run, so the machine's load drifts less between the two), split into starting (and stopping) the
local Ray, measured on its own, and the rest per take (tasks, outputs handed to the driver and
written). Every batch's outputs are checked equal to the serial
ones (joints and poses, bit for bit). There is no accuracy claim here, so nothing is held out.
"""

from __future__ import annotations

import argparse
import csv
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from _report import report  # bench/_report.py: this script's folder is first on sys.path

ROOT = Path(__file__).resolve().parents[1]
N_TAKES = 6


def _env() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "python")] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    return env


def _run(cmd) -> float:
    t0 = time.perf_counter()
    done = subprocess.run(cmd, env=_env(), capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed with status {done.returncode}:\n{done.stderr[-3000:]}")
    return time.perf_counter() - t0


def _ray_start_stop_seconds(cpus: int) -> float:
    code = ("import logging, time, ray; t = time.perf_counter(); "
            f"ray.init(address='local', num_cpus={cpus}, include_dashboard=False, log_to_driver=False, "
            "logging_level=logging.WARNING); ray.shutdown(); print(time.perf_counter() - t)")
    return float(subprocess.run([sys.executable, "-c", code], check=True, env=_env(), capture_output=True,
                                text=True).stdout.strip().splitlines()[-1])


def _take_seconds(folder: Path) -> float:
    import json

    return float(json.loads((folder / "summary.json").read_text())["timing"]["wall_seconds"])


def _same(a: Path, b: Path) -> bool:
    with np.load(a / "track.npz") as za, np.load(b / "track.npz") as zb:
        return all(np.array_equal(za[k], zb[k]) for k in ("joints", "pose", "distance", "frames"))


def main(argv=None):
    from hybridtrack.api import track_sequence
    from hybridtrack.body import BodyDimensions
    from hybridtrack.cameras import Rig
    from hybridtrack.mocap import procedural
    from hybridtrack.prior import VQPCAPrior
    from hybridtrack.synth import SynthConfig, render_sequence

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="tiny takes (4 cameras x 160 x 120, 12 frames)")
    ap.add_argument("--repeat", type=int, default=1, help="runs of each, interleaved; the best is kept")
    ap.add_argument("--work", default=str(ROOT / "bench" / "work" / "batch"))
    ap.add_argument("--out", default=str(ROOT / "bench" / "results" / "batch.txt"))
    args = ap.parse_args(argv)
    cams, size, frames = (4, (160, 120), 12) if args.quick else (7, (320, 240), 40)
    work = Path(args.work) / ("quick" if args.quick else "full")
    body = BodyDimensions()
    model = work / "model.npz"
    if not model.exists():
        work.mkdir(parents=True, exist_ok=True)
        prior = VQPCAPrior(n_regions=20, n_dims=3, random_state=0).fit(procedural.generate("walk", 200, 60.0, seed=1, body=body).poses)
        prior.body = body
        prior.save(model)
    takes = []
    for k in range(N_TAKES):
        seq = work / "takes" / f"take{k}"
        if not (seq / "ground_truth.npz").exists():
            clip = procedural.generate("walk", frames, fps=60.0, seed=10 + k, body=body)
            render_sequence(clip, seq, rig=Rig.default(cams, size), config=SynthConfig(seed=k), overwrite=True)
        takes.append(seq)
    load = os.getloadavg()[0]
    lines = [f"{N_TAKES} takes of a generated walk, {cams} cameras x {size[0]} x {size[1]}, {frames} frames each, hybrid "
             f"(40 particles), 1 thread per take; {os.cpu_count()} cores, load average {load:.2f} at start "
             "(the machine is shared: compare the rows of one run, not runs)"]

    hybridtrack = [sys.executable, "-m", "hybridtrack.cli"]
    serial_dir, inproc = work / "serial", work / "inprocess"

    def serial_track() -> tuple[float, float]:
        wall = sum(_run(hybridtrack + ["track", str(s), "--model", str(model), "--out", str(serial_dir / s.name),
                                       "--threads", "1", "--quiet"]) for s in takes)
        return wall, sum(_take_seconds(serial_dir / s.name) for s in takes)

    def serial_inprocess() -> tuple[float, float]:
        t0 = time.perf_counter()
        for s in takes:
            track_sequence(s, model, inproc / s.name, threads=1)
        return time.perf_counter() - t0, sum(_take_seconds(inproc / s.name) for s in takes)

    def batch(workers: int):
        def go() -> tuple[float, float]:
            out = work / f"batch_{workers}"
            wall = _run(hybridtrack + ["batch", *map(str, takes), "--model", str(model), "--out", str(out), "--cpus",
                                       str(workers), "--threads-per-take", "1", "--quiet"])
            with open(out / "batch.csv") as f:
                table = list(csv.DictReader(f))
            if not (all(r["status"] == "done" for r in table) and all(_same(out / s.name, serial_dir / s.name) for s in takes)):
                raise SystemExit(f"batch with {workers} workers: outputs differ from serial track (see {out})")
            return wall, sum(float(r["seconds"]) for r in table)
        return go

    runs = {"serial track (6 processes)": serial_track, "serial in-process": serial_inprocess,
            "batch, 1 worker": batch(1), "batch, 2 workers": batch(2)}
    best: dict[str, tuple[float, float]] = {}
    for _ in range(args.repeat):  # interleaved, the best of each: the machine's load drifts
        for name, fn in runs.items():
            wall, inside = fn()
            if name not in best or wall < best[name][0]:
                best[name] = (wall, inside)
    ray_start = min(_ray_start_stop_seconds(1) for _ in range(args.repeat))

    lines.append("")
    lines.append(f"{'run':<28} {'wall s':>7} {'takes/hour':>11} {'vs serial track':>16} {'tracking s':>11} "
                 f"{'overhead s':>11}")
    serial_wall = best["serial track (6 processes)"][0]
    for name, (wall, inside) in best.items():
        lines.append(f"{name:<28} {wall:>7.1f} {3600 * N_TAKES / wall:>11.0f} {serial_wall / wall:>15.2f}x "
                     f"{inside:>11.1f} {wall - inside:>11.1f}")
    w1, s1 = best["batch, 1 worker"]
    ws, ss = best["serial track (6 processes)"]
    lines += [
        "",
        "tracking s: the takes' own wall clocks summed (summary.json); overhead s: wall less that (with 2 workers",
        "the takes overlap, so it can be negative). Every batch's outputs equal serial track's (joints, poses, D).",
        f"serial track: {(ws - ss) / N_TAKES:.2f} s per take outside tracking (a process start and the imports)",
        f"batch, 1 worker: {w1 - s1:.1f} s outside tracking = starting and stopping the local Ray {ray_start:.1f} s "
        f"(measured alone) + {(w1 - s1 - ray_start) / N_TAKES:.2f} s per take (driver imports, tasks, outputs "
        "handed back and written)",
        f"2 workers against 1: {w1 / best['batch, 2 workers'][0]:.2f}x",
        f"load average {os.getloadavg()[0]:.2f} at the end on {os.cpu_count()} cores"
        + (": the machine was busy with other work, so the wall clocks (and takes/hour) say as much about it as "
           "about this bench; Ray's workers run at a lower priority (a higher nice) than the serial runs" if load > (os.cpu_count() or 1) else ""),
    ]
    report(lines, args.out)


if __name__ == "__main__":
    main()
