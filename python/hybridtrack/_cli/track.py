"""``hybridtrack track SEQ --model MODEL --out OUT``: track a sequence folder."""

from __future__ import annotations

from pathlib import Path

from .common import non_negative_int, parse_frames, positive_int


def add_parser(sub):
    from ..proposals import PROPOSALS

    p = sub.add_parser("track", help="track the person in a sequence folder",
                       description="Track the person in SEQ (calibration + images or videos) and write OUT/track.npz, "
                                   "track.bvh and summary.json.")
    p.add_argument("sequence", metavar="SEQ", help="sequence folder (intri.yml, extri.yml, images/ or videos/, background/)")
    p.add_argument("--model", required=True, metavar="MODEL", help="motion prior from 'hybridtrack train'")
    p.add_argument("--out", required=True, metavar="OUT", help="output folder")
    p.add_argument("--method", choices=tuple(PROPOSALS), default="hybrid")
    p.add_argument("--particles", type=positive_int, default=None, help="particles (default 40 hybrid, 1000 pf, 200 apf)")
    p.add_argument("--threads", type=non_negative_int, default=0, help="worker threads (0 = one per core)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--frames", type=parse_frames, default=(0, None), metavar="A:B")
    p.add_argument("--body", metavar="FILE", help="body dimensions JSON overriding the model's")
    p.add_argument("--init-from-ground-truth", action="store_true",
                   help="start from SEQ/ground_truth.npz's first pose (experiments only)")
    p.add_argument("--overlays", type=positive_int, metavar="EVERY", help="write an overlay PNG every EVERY frames")
    p.add_argument("--plots", action="store_true", help="write joint-angle plots against the ground truth")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    return p


def run(args) -> int:
    from ..api import track_sequence

    start, stop = args.frames
    summary = track_sequence(
        args.sequence, args.model, args.out, method=args.method, particles=args.particles, threads=args.threads,
        seed=args.seed, start=start, stop=stop, body=args.body, init_from_ground_truth=args.init_from_ground_truth,
        overlays=args.overlays, plots=args.plots, progress=not args.quiet,
    )
    t = summary.get("timing", {})
    print(f"tracked {summary['frames_done']} frames with {args.method}: "
          f"{t.get('seconds_per_frame_mean', float('nan')):.3f} s/frame ({t.get('frames_per_second', float('nan')):.1f} fps)")
    if "metrics" in summary:
        m = summary["metrics"]
        print(f"mean joint error {m['mpjpe_mm']:.1f} mm, RMSE {m['rmse_mm']:.1f} mm, frames over 100 mm: {m['frames_over_100mm']}")
    print(f"outputs in {Path(args.out).resolve()}")
    return 0
