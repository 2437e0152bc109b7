"""``hybridtrack check-calibration SEQ``: the rig checked against the person's silhouettes
(epipolar tangency, :mod:`hybridtrack.calibration_check`): which camera, if any, disagrees with
the others, and the principal-point shift that would bring it in line."""

from __future__ import annotations

from .common import non_negative_int, parse_frames


def add_parser(sub):
    p = sub.add_parser("check-calibration", help="check the rig's calibration against the person's silhouettes",
                       description="Segment every N-th frame of SEQ (the background from SEQ/background/ or estimated "
                                   "from the take), and for every pair of cameras compare the epipolar lines tangent "
                                   "to the person's outline in one view with the outline in the other: a camera whose "
                                   "calibration is off disagrees with all the others. Per camera: its median error "
                                   "(px), and the principal-point shift fitted on the first half of the frames with "
                                   "the error it leaves on the second half. Nothing is changed.")
    p.add_argument("sequence", metavar="SEQ", help="sequence folder")
    p.add_argument("--frames", type=parse_frames, default=None, metavar="A:B", help="frames to use (default: all)")
    p.add_argument("--every", type=int, default=2, metavar="N", help="use every N-th frame (default 2)")
    p.add_argument("--out", default=None, metavar="REPORT.json", help="also write the per-camera figures as JSON")
    p.add_argument("--threads", type=non_negative_int, default=0, help="worker threads (0 = one per core)")
    return p


def run(args) -> int:
    import json

    from ..calibration_check import check_sequence

    checks, worst = check_sequence(args.sequence, frames=args.frames, every=args.every, threads=args.threads)
    print("camera   median px (fit frames)   shift du dv px   held out px: as calibrated -> shifted")
    for c in checks:
        print(f"{c.name:<8} {c.median_px:>10.1f}   {c.shift_px[0]:>+8.1f} {c.shift_px[1]:>+6.1f}   "
              f"{c.held_out_px:>10.1f} -> {c.held_out_shifted_px:.1f}")
    if worst is None:
        print("the rig agrees with the silhouettes: no camera stands out")
    else:
        print(f"camera {worst.name!r} disagrees with the others: {worst.held_out_px:.1f} px on the held-out frames, "
              f"{worst.held_out_shifted_px:.1f} with its principal point moved by ({worst.shift_px[0]:+.1f}, "
              f"{worst.shift_px[1]:+.1f}) px: check its calibration")
    if args.out:
        with open(args.out, "w") as fh:
            json.dump({"checks": [c.to_dict() for c in checks], "worst": None if worst is None else worst.name}, fh, indent=1)
    return 0
