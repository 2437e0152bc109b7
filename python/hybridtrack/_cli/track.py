"""``hybridtrack track SEQ --model MODEL --out OUT``: track a sequence folder."""

from __future__ import annotations

from pathlib import Path

from .common import non_negative_int, parse_frames, positive_float, positive_int
from .smoothing_args import add_filter_arguments, add_lag_argument, filter_from_args


def _formats(text: str) -> tuple[str, ...]:
    import argparse

    from ..export import FORMATS

    names = tuple(f.strip().lower() for f in text.split(",") if f.strip())
    bad = [f for f in names if f not in FORMATS]
    if bad or not names:
        raise argparse.ArgumentTypeError(f"expected formats among {', '.join(FORMATS)} separated by commas, got {text!r}")
    return names


def add_parser(sub):
    from ..proposals import PROPOSALS
    from ..tracker import DEFAULT_PARTICLES

    p = sub.add_parser("track", help="track the person in a sequence folder",
                       description="Track the person in SEQ (calibration + images or videos) and write OUT/track.npz, "
                                   "track.bvh, frames.jsonl (frame by frame) and summary.json. The progress line shows "
                                   "frames/s (frames over the wall clock since the first frame began), the time left, "
                                   "and the fit D of the frame (Eq. 30: mean truncated squared distance of the hull "
                                   "points to the model, mm^2; lower is better).")
    p.add_argument("sequence", metavar="SEQ", help="sequence folder (intri.yml, extri.yml, images/ or videos/, background/)")
    p.add_argument("--model", required=True, metavar="MODEL", help="motion prior from 'hybridtrack train'")
    p.add_argument("--out", required=True, metavar="OUT", help="output folder")
    p.add_argument("--method", choices=tuple(PROPOSALS), default="hybrid",
                   help="hybrid: the paper's filter (prior subspaces + refinement); icp: refinement only; "
                        "pf, apf: full-space particle filters, plain and annealed (default: hybrid)")
    defaults = ", ".join(f"{n} {c}" for n, c in DEFAULT_PARTICLES.items())
    p.add_argument("--particles", type=positive_int, default=None, help=f"particles (default: {defaults})")
    p.add_argument("--threads", type=non_negative_int, default=0,
                   help="worker threads (default: 0 = one per core; results are the same for any number)")
    p.add_argument("--seed", type=int, default=0,
                   help="seed of the filter's random numbers: the same seed gives the same track (default: 0)")
    p.add_argument("--frames", type=parse_frames, default=(0, None), metavar="A:B",
                   help="track frames A up to, not including, B; 'A:' to the end (default: all)")
    p.add_argument("--body", metavar="FILE|estimate|model", default="estimate",
                   help="'estimate' (default): estimate the person's body from the first 2 s first (the model's "
                        "body if the hull is poor or the estimate fits no better) and write OUT/body.json; "
                        "'model': the model's body, the training skeleton's; or a body JSON that fixes a known "
                        "body (e.g. from 'hybridtrack calibrate')")
    p.add_argument("--body-model", choices=("cylinders", "rounded"), default=None,
                   help="the body's surface: the paper's 'cylinders' (default, unless the body file says "
                        "'rounded') or 'rounded' (tapered round-ended limbs, a rounded torso, feet)")
    p.add_argument("--init-from-ground-truth", action="store_true",
                   help="start from SEQ/ground_truth.npz's first pose (experiments only)")
    p.add_argument("--overlays", type=positive_int, metavar="EVERY", help="write an overlay PNG every EVERY frames")
    p.add_argument("--plots", action="store_true", help="write joint-angle plots against the ground truth")
    p.add_argument("--export", type=_formats, default=(), metavar="FMT[,FMT]",
                   help="also write OUT/track.<fmt> for each of trc, c3d, csv, bvh (see 'hybridtrack export')")
    again = p.add_mutually_exclusive_group()
    again.add_argument("--resume", action="store_true",
                       help="continue the interrupted run in OUT after its last finished frame (same settings; "
                            "the results equal an uninterrupted run's)")
    again.add_argument("--overwrite", action="store_true",
                       help="replace the run in OUT (its track files, overlays and plots are removed first)")
    p.add_argument("--background", choices=("auto", "plate", "estimate"), default="auto",
                   help="the empty scene: SEQ/background/ ('plate'), estimated from the take ('estimate'), or "
                        "the first if it exists, else the second ('auto', the default)")
    p.add_argument("--occluders", default="auto", metavar="auto|none|DIR",
                   help="static objects hiding the person in some views: 'auto' (default) reads SEQ/occluders/"
                        "<camera>.png, or estimates them from the take when it has none (6 cameras or more; the "
                        "message says what was found); 'none': the plain visual hull; DIR: a folder of "
                        "<camera>.png masks (non-zero where that camera cannot see the person)")
    p.add_argument("--refine-masks", choices=("off", "on", "auto"), default=None,
                   help="refine each frame's estimate to the masks in image space (the projected model's IoU) and "
                        "track on from it: 'auto' where the background was estimated from the take (real footage), "
                        "'on', 'off' (default: hybridtrack.mask_refine.MaskRefineConfig's)")
    p.add_argument("--fps", type=positive_float, default=None,
                   help="the take's frame rate (default: the sequence's, from its ground_truth.npz or videos; "
                        "images alone: the prior's). A prior learnt at another rate (hybridtrack train --fps) is "
                        "used at this one: its transitions and spreads over one frame's worth of its steps "
                        "(hybridtrack.rate)")
    p.add_argument("--mask-choice", choices=("off", "on", "auto"), default=None,
                   help="hybrid: in the frames where it samples, choose the estimate among the particles by the "
                        "masks (IoU) and refine it to them every frame: 'auto' with 3 cameras or fewer (the "
                        "default: hybridtrack.mask_refine.MaskChoiceConfig's), 'on', 'off'")
    p.add_argument("--calibration-fix", choices=("auto", "off"), default="auto",
                   help="'auto' (default): check the rig against the person's silhouettes on 24 frames (epipolar "
                        "tangency, as 'hybridtrack check-calibration') and, only when one camera clearly disagrees "
                        "with the others (its held-out error over 3 px, 1.8x every other camera's, and 3x lower with "
                        "its principal point moved), track with that camera's principal point shifted; a message "
                        "says which camera, by how much and why, and summary.json records it. A rig that agrees is "
                        "used as it is. 'off': the calibration file as it is")
    p.add_argument("--passes", choices=("auto", "1", "2", "3"), default="auto",
                   help="'auto' (default): 3 passes where the background is estimated from the take (no "
                        "background/ folder), 1 with a plate. Each later pass estimates the background again with the "
                        "previous track's model left out of the vote, the body from the hull and refitted to the "
                        "masks, and tracks again; with more than one, the real-footage settings (silhouette clean-up "
                        "scaled with the frames' height, lost distance 3000 mm^2, 300 contour points). Only the last "
                        "pass is written; summary.json records each pass's mean IoU")
    p.add_argument("--videos", action="store_true", help="write OUT/overlay_<camera>.mp4: the model and the mask outline")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--profile", action="store_true",
                   help="print where the time went per frame: reading, silhouettes, hull (CPU ms), front end and "
                        "tracking (wall ms), and the latency from a frame's last image to its pose")
    add_lag_argument(p, default=5)
    add_filter_arguments(p)
    return p


def run(args) -> int:
    from ..api import track_sequence
    from ..mask_refine import MaskChoiceConfig, MaskRefineConfig
    from ..smoothing import SmootherConfig
    from ..tracker import FilterConfig, TrackerConfig

    start, stop = args.frames
    post_filter = filter_from_args(args)
    summary = track_sequence(
        args.sequence, args.model, args.out, method=args.method, particles=args.particles, threads=args.threads,
        seed=args.seed, start=start, stop=stop, body=args.body, init_from_ground_truth=args.init_from_ground_truth,
        overlays=args.overlays, plots=args.plots, progress=not args.quiet, resume=args.resume,
        overwrite=args.overwrite, export=args.export, background=args.background, videos=args.videos, echo=print,
        config=TrackerConfig(filter=FilterConfig(fps=args.fps), smoother=SmootherConfig(lag=args.lag),
                             refine_masks=MaskRefineConfig(**({} if args.refine_masks is None else {"mode": args.refine_masks})),
                             mask_choice=MaskChoiceConfig(**({} if args.mask_choice is None else {"mode": args.mask_choice}))),
        post_filter=post_filter,
        body_model=args.body_model, occluders=args.occluders, calibration_fix=args.calibration_fix,
        passes=args.passes,
    )
    if "body_estimate" in summary:
        passes = summary.get("passes", {}).get("passes", 1)
        print(("pass 1's body: " if passes > 1 else "") + summary["body_estimate"]["message"])
    t = summary.get("timing", {})
    resumed = f" (resumed at frame {summary['resumed_at_frame']})" if "resumed_at_frame" in summary else ""
    print(f"tracked {summary['frames_done']} frames with {args.method}{resumed}: "
          f"{t.get('frames_per_second', float('nan')):.1f} frames/s ({t.get('seconds_per_frame', float('nan')):.3f} s/frame, "
          f"wall clock)")
    iou = summary.get("model_iou", {}).get("summary", {})
    if iou:
        print("model-to-mask IoU per camera: " + ", ".join(f"{n} {v['mean']:.2f}" for n, v in iou.items() if v["mean"] is not None))
    if "metrics" in summary:
        m = summary["metrics"]
        print(f"mean joint error {m['mpjpe_mm']:.1f} mm, RMSE {m['rmse_mm']:.1f} mm, frames over 100 mm: {m['frames_over_100mm']}")
    sm = summary.get("smoothing", {})
    print(f"smoothing: lag {'off' if sm.get('lag') is None else sm.get('lag')} frames, "
          f"filter {sm.get('filter', {}).get('filter', 'none')}")
    if args.profile:
        print(profile_text(summary))
    print(f"outputs in {Path(args.out).resolve()}")
    return 0


def profile_text(summary: dict) -> str:
    """The per-stage split of a run (``summary["timing"]["stages_ms_mean"]``), as ``--profile``
    prints it."""
    t = summary.get("timing", {})
    st = t.get("stages_ms_mean", {})
    names = {"read": "read images (CPU, summed over cameras)", "silhouettes": "silhouettes (CPU, summed over cameras)",
             "hull": "visual hull (CPU)", "front_end": "front end (wall)", "tracking": "tracking (wall)",
             "mask_refine": "  of it: refinement to the masks (wall)", "latency": "last image -> pose (wall)"}
    threads = summary.get("threads")
    lines = [f"profile, mean per frame over {t.get('frames_this_session', 0)} frames"
             f"{'' if threads is None else f', threads {threads}'} (first frame {t.get('first_frame_seconds', float('nan')):.2f} s, "
             f"{t.get('frames_per_second', float('nan')):.1f} frames/s wall):"]
    lines += [f"  {names[k]:<40s} {st[k]:8.1f} ms" for k in names if k in st]
    if not st:
        lines.append("  no per-stage timings in this run")
    return "\n".join(lines)
