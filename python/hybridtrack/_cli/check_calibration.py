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
                                   "the error it leaves on the second half. Nothing is changed, unless --write: then a "
                                   "calibration with only the camera that clearly stands out corrected (the rule of "
                                   "'track --calibration-fix auto') is written, for SEQ or for 'track'.")
    p.add_argument("sequence", metavar="SEQ", help="sequence folder")
    p.add_argument("--frames", type=parse_frames, default=None, metavar="A:B", help="frames to use (default: all)")
    p.add_argument("--every", type=int, default=2, metavar="N", help="use every N-th frame (default 2)")
    p.add_argument("--out", default=None, metavar="REPORT.json", help="also write the per-camera figures as JSON")
    p.add_argument("--write", default=None, metavar="DIR|FILE.toml",
                   help="write the rig with the camera that stands out corrected (if none does, as it is): "
                        "DIR/intri.yml + extri.yml (EasyMocap; copied into SEQ it is read before a Calib.toml or "
                        ".qca.txt), or a Pose2Sim FILE.toml; an existing file is refused unless --overwrite")
    p.add_argument("--overwrite", action="store_true", help="let --write replace existing calibration files")
    p.add_argument("--threads", type=non_negative_int, default=0, help="worker threads (0 = one per core)")
    return p


def run(args) -> int:
    import json

    from pathlib import Path

    from ..calibration_check import check_sequence, shift_principal_point, stands_out
    from ..errors import InputDataError
    from ..sequence import Sequence

    targets = None
    if args.write:
        w = Path(args.write)
        targets = [w] if w.suffix.lower() == ".toml" else [w / "intri.yml", w / "extri.yml"]
        existing = [str(t) for t in targets if t.exists()]
        if existing and not args.overwrite:
            raise InputDataError(f"--write {args.write}: would replace {', '.join(existing)} (use --overwrite to replace)")
    seq = Sequence.open(args.sequence)
    checks, _ = check_sequence(seq, frames=args.frames, every=args.every, threads=args.threads)
    worst, why = stands_out(checks, sizes={c.name: c.size for c in seq.rig if c.size is not None})
    print("camera   median px (fit frames)   shift du dv px   held out px: as calibrated -> shifted")
    for c in checks:
        print(f"{c.name:<8} {c.median_px:>10.1f}   {c.shift_px[0]:>+8.1f} {c.shift_px[1]:>+6.1f}   "
              f"{c.held_out_px:>10.1f} -> {c.held_out_shifted_px:.1f}")
    if worst is None:
        print(f"the rig agrees with the silhouettes: {why}")
    else:
        print(f"camera {worst.name!r} disagrees with the others: {worst.held_out_px:.1f} px on the held-out frames, "
              f"{worst.held_out_shifted_px:.1f} with its principal point moved by ({worst.shift_px[0]:+.1f}, "
              f"{worst.shift_px[1]:+.1f}) px: check its calibration ({why})")
    if args.write:
        rig = seq.rig if worst is None else shift_principal_point(seq.rig, worst.name, worst.shift_px)
        if targets[0].suffix.lower() == ".toml":
            rig.save_toml(targets[0])
        else:
            rig.save(targets[0].parent)
        done = ("as calibrated (no camera stands out)" if worst is None else
                f"with {worst.name}'s principal point moved by ({worst.shift_px[0]:+.2f}, {worst.shift_px[1]:+.2f}) px, "
                "the other cameras as calibrated")
        print(f"wrote {', '.join(str(t) for t in targets)}: the rig {done}")
    if args.out:
        with open(args.out, "w") as fh:
            json.dump({"checks": [c.to_dict() for c in checks], "worst": None if worst is None else worst.name,
                       "reason": why, "written": None if not args.write else [str(t) for t in targets],
                       "shift_px": None if worst is None else list(worst.shift_px)}, fh, indent=1)
    return 0
