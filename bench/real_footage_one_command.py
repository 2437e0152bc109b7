"""The single command on Pose2Sim's demo: ``hybridtrack track DEMO --model prior_walking.npz --out OUT``.

    python bench/real_footage_one_command.py [--seeds 0,1] [--frames A:B] [--passes auto] [--tag T]
                                             [--cache DIR] [--reuse]

Runs ``hybridtrack track`` with every default (``--passes auto``: 3 passes, the background
estimated from the take; ``--calibration-fix auto``; ``--threads 2``) on the demo as
``bench/real_footage.py`` fetched it (``CACHE/demo``, the walking prior ``CACHE/work/prior_walking.npz``,
which that bench trains), once per seed, into ``CACHE/one_command/s<seed>``; ``--reuse`` reads a
finished run's summary.json instead of running it. Writes ``bench/results/real_footage_one_command<T>.md``
and ``.json``: per seed and pass the mean IoU of the projected model against the pass's masks, the
frames with every camera >= 0.7, re-initialisations, and the written pass's per-camera mean IoU.
No ground truth; nothing held out (one take, the footage settings tuned on it)."""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path


ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "python"))

from hybridtrack.passes import all_cameras_at_least, mean_iou  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", default="0,1")
    ap.add_argument("--frames", default=None, help="A:B (default: all 100)")
    ap.add_argument("--passes", default="auto")
    ap.add_argument("--tag", default="")
    ap.add_argument("--cache", type=Path, default=ROOT / "bench" / "work" / "real_footage")
    ap.add_argument("--out", type=Path, default=None, help="the runs' folder (default CACHE/one_command)")
    ap.add_argument("--reuse", action="store_true", help="read OUT/s<seed>/summary.json where it is complete")
    ap.add_argument("--results", type=Path, default=ROOT / "bench" / "results")
    args = ap.parse_args(argv)
    out = args.out or args.cache / "one_command"
    rows = {}
    for seed in [int(s) for s in args.seeds.split(",")]:
        run = out / f"s{seed}"
        summary_path = run / "summary.json"
        wall = None
        if not (args.reuse and summary_path.is_file() and json.loads(summary_path.read_text()).get("complete")):
            cmd = [sys.executable, "-c", "import sys; from hybridtrack.cli import main; sys.exit(main())", "track",
                   str(args.cache / "demo"), "--model", str(args.cache / "work" / "prior_walking.npz"), "--out", str(run),
                   "--threads", "2", "--seed", str(seed), "--passes", args.passes, "--quiet", "--overwrite"]
            if args.frames:
                cmd += ["--frames", args.frames]
            t0 = time.perf_counter()
            subprocess.run(cmd, check=True, env={**os.environ, "PYTHONPATH": str(ROOT / "python")})
            wall = time.perf_counter() - t0
        s = json.loads(summary_path.read_text())
        per_frame = s["model_iou"]["per_frame"]
        rows[seed] = {"per_camera": {k: v["mean"] for k, v in s["model_iou"]["summary"].items()},
                      "mean_iou": mean_iou(per_frame),
                      "all_cameras_at_least_0.7": all_cameras_at_least(per_frame),
                      "reinitialisations": s.get("reinitialisations"), "passes": s.get("passes"),
                      "calibration_fix": {k: s["calibration_fix"].get(k) for k in ("applied", "camera", "shift_px", "message")},
                      "frames": s.get("frames_done"), "wall_seconds": wall}
    args.results.mkdir(parents=True, exist_ok=True)
    cams = sorted(next(iter(rows.values()))["per_camera"])
    lines = ["# The single command on Pose2Sim's demo", "",
             f"`python bench/real_footage_one_command.py {' '.join(sys.argv[1:] if argv is None else argv)}`: "
             "`hybridtrack track DEMO --model prior_walking.npz --out OUT --threads 2 --seed S` with every default "
             f"(`--passes {args.passes}`, `--calibration-fix auto`, `--body estimate`), full resolution. The IoU: the projected "
             "model against the written pass's masks, 480 px high. No ground truth; nothing held out.", "",
             "| seed | pass | mean IoU | frames with every camera >= 0.7 | re-initialisations |", "|---|---|---|---|---|"]
    for seed, r in rows.items():
        for p in (r["passes"] or {}).get("per_pass", []):
            lines.append(f"| {seed} | {p['pass']}{' (written)' if p.get('written') else ''} | {p['mean_iou']:.3f} | "
                         f"{100 * p['all_cameras_at_least_0.7']:.0f} % | {p['reinitialisations']} |")
    lines += ["", "| seed | " + " | ".join(cams) + " | mean | frames with every camera >= 0.7 | calibration fix | wall |",
              "|---|" + "---|" * (len(cams) + 4)]
    for seed, r in rows.items():
        fix = r["calibration_fix"]
        fx = f"{fix['camera']} ({fix['shift_px'][0]:+.1f}, {fix['shift_px'][1]:+.1f})" if fix.get("applied") else "none"
        lines.append(f"| {seed} | " + " | ".join(f"{r['per_camera'][c]:.3f}" for c in cams)
                     + f" | {r['mean_iou']:.3f} | {100 * r['all_cameras_at_least_0.7']:.0f} % | {fx} | "
                     + (f"{r['wall_seconds'] / 60:.1f} min" if r["wall_seconds"] else "") + " |")
    md = args.results / f"real_footage_one_command{args.tag}.md"
    md.write_text("\n".join(lines) + "\n")
    (args.results / f"real_footage_one_command{args.tag}.json").write_text(json.dumps(rows, indent=1))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
