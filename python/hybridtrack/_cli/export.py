"""``hybridtrack export OUT --to trc|c3d|csv|bvh [--out FILE]``: a run's joints for other tools."""

from __future__ import annotations

from pathlib import Path

from .common import positive_float
from .smoothing_args import add_filter_arguments, filter_from_args


def add_parser(sub):
    from ..export import FORMATS

    p = sub.add_parser(
        "export", help="write a run's joints as TRC (OpenSim, Pose2Sim), C3D, CSV or BVH",
        description="Read OUT/track.npz (or the frames.jsonl of an interrupted run) and write it as TRC "
                    "(15 markers named as the joints, Y up, mm: what OpenSim and Pose2Sim read), C3D (labelled "
                    "points, mm, z up), CSV (a header row, mm, z up) or BVH (the body model's angles, m, Y up).")
    p.add_argument("run", metavar="OUT", help="the --out folder of 'hybridtrack track'")
    p.add_argument("--to", required=True, choices=tuple(FORMATS), help="the format to write")
    p.add_argument("--out", metavar="FILE", default=None, help="the file to write (default: OUT/track.<format>)")
    p.add_argument("--units", choices=("mm", "m"), default="mm", help="TRC units (default: mm; OpenSim reads both)")
    p.add_argument("--fps", type=positive_float, default=None,
                   help="the frame rate, for a run that does not record it (default: the run's)")
    add_filter_arguments(p)
    return p


def run(args) -> int:
    from ..export import export_run

    path = export_run(args.run, args.to, args.out, fps=args.fps, units=args.units, post_filter=filter_from_args(args))
    print(f"wrote {Path(path).resolve()}")
    return 0
