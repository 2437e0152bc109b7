"""``hybridtrack demo [--out DIR]``: the whole pipeline on generated data, no files needed."""

from __future__ import annotations

from .common import positive_int


def add_parser(sub):
    p = sub.add_parser("demo", help="generate a walking sequence, train, track with every method, compare",
                       description="With no input files: generate a procedural walking motion, render it with 7 "
                                   "cameras, train the motion prior on another walk, track with hybrid, icp and pf, "
                                   "and print a comparison like the paper's Table II.")
    p.add_argument("--out", default="demo_out", metavar="DIR")
    p.add_argument("--frames", type=positive_int, default=60, help="frames of the test sequence (default 60)")
    p.add_argument("--motion", choices=("walk", "jog", "box"), default="walk")
    p.add_argument("--threads", type=int, default=0)
    p.add_argument("--seed", type=int, default=0)
    return p


def run(args) -> int:
    from ..api import run_demo

    run_demo(args.out, n_frames=args.frames, motion=args.motion, threads=args.threads, seed=args.seed, echo=print)
    return 0
