"""Pose2Sim's demo calibration checked from the person's silhouettes alone
(``hybridtrack.calibration_check``: epipolar tangency of the whole outline, no feature matched).

    python bench/calibration_silhouettes.py [--quick] [--cache bench/work/check_qca] [--out bench/results/calibration_silhouettes]

The demo is fetched as ``bench/check_qca.py`` does; the rig is the qca mapped to the videos'
frames (``load_qca(..., frame_sizes=)``, as ``Sequence.open`` reads it); the masks are the
library's background subtraction with the background estimated from the take (no calibration
involved), at half resolution, every 2nd frame (``--quick``: every 5th). Per camera, the others
as calibrated, the principal-point shift that minimises the median tangency of its pairs is
fitted on frames 0-49 and judged on frames 50-99 (held out). The printed ``--principal-point``
argument is what ``bench/real_footage.py`` takes to track with the correction.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from check_qca import CAMERAS, ROOT, _first_frame, _Take, calibration_free_masks, fetch  # noqa: E402


def main(argv=None) -> int:
    from hybridtrack.calibration_check import check_calibration, outline_contours, worst_camera
    from hybridtrack.cameras import load_qca

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="every 5th frame")
    ap.add_argument("--cache", type=Path, default=ROOT / "bench" / "work" / "check_qca")
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "results" / "calibration_silhouettes")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    demo = fetch(args.cache)
    qca = demo / "calibration" / "Calib.qca.txt"
    sizes = {n: tuple(_first_frame(demo / "videos" / f"{n}.mp4").shape[1::-1]) for n in CAMERAS}
    rig = load_qca(qca, frame_sizes=sizes)
    take = _Take(demo, rig, 100, scale=0.5)
    frames = list(range(0, take.n_frames, 5 if args.quick else 2))
    contours = outline_contours(calibration_free_masks(take, frames), take.scale)
    fit = [f for f in frames if f < 50]
    held = [f for f in frames if f >= 50]
    checks = check_calibration(rig, contours, fit, held)
    worst = worst_camera(checks)
    seconds = time.perf_counter() - t0
    lines = ["# The demo's calibration checked from the silhouettes (`python bench/calibration_silhouettes.py"
             + (" --quick" if args.quick else "") + "`)", "",
             f"Frames {frames[0]}-{frames[-1]} every {frames[1] - frames[0]} ({len(frames)}), the outline of each mask's "
             "largest blob (the library's subtraction, the background estimated from the take); fit on frames 0-49, "
             f"held out 50-99; {seconds:.0f} s.", "",
             "| camera | median tangency px, fit frames | shift du dv px (fitted) | fit frames, shifted | held out | held out, shifted |",
             "|---|---|---|---|---|---|"]
    for c in checks:
        lines.append(f"| {c.name} | {c.median_px:.1f} | {c.shift_px[0]:+.1f} {c.shift_px[1]:+.1f} | "
                     f"{c.median_fit_shifted_px:.1f} | {c.held_out_px:.1f} | {c.held_out_shifted_px:.1f} |")
    verdict = ("the rig agrees with its silhouettes (no camera's held-out error over 8 px that a shift halves)" if worst is None else
               f"**{worst.name} disagrees**: {worst.held_out_px:.1f} px on the held-out frames, {worst.held_out_shifted_px:.1f} "
               f"with its principal point moved by ({worst.shift_px[0]:+.1f}, {worst.shift_px[1]:+.1f}) px: "
               f"`bench/real_footage.py --principal-point {worst.name}:{worst.shift_px[0]:.1f},{worst.shift_px[1]:.1f}`")
    lines += ["", "Verdict: " + verdict + "."]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.with_suffix(".md").write_text("\n".join(lines) + "\n")
    args.out.with_suffix(".json").write_text(json.dumps({"frames": frames, "checks": [c.to_dict() for c in checks],
                                                         "worst": None if worst is None else worst.name,
                                                         "seconds": seconds}, indent=1))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
