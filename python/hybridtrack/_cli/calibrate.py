"""``hybridtrack calibrate SEQ --model MODEL --out body.json``: the person's body dimensions from
the hull (shape from the person, issue 11), for ``track --body``."""

from __future__ import annotations

from .common import non_negative_int, parse_frames


def add_parser(sub):
    p = sub.add_parser("calibrate", help="estimate the person's body dimensions from a sequence",
                       description="Track the first seconds of SEQ with the reference body (a population skeleton "
                                   "at the model's stature, or the model's own: --prior-skeleton), estimate the "
                                   "person's dimensions from the hull jointly with those poses (anthropometric priors "
                                   "around the reference) and write them to OUT for 'hybridtrack track --body OUT'. "
                                   "When the hull is poor or the estimate does not fit better, the reference body is "
                                   "written, with a message.")
    p.add_argument("sequence", metavar="SEQ", help="sequence folder")
    p.add_argument("--model", required=True, metavar="MODEL", help="motion prior from 'hybridtrack train' (its skeleton is the prior)")
    p.add_argument("--out", required=True, metavar="BODY.json", help="body file to write")
    p.add_argument("--frames", type=parse_frames, default=None, metavar="A:B",
                   help="frames to use (default: the first 120, two seconds at 60 Hz)")
    p.add_argument("--threads", type=non_negative_int, default=0, help="worker threads (0 = one per core)")
    p.add_argument("--seed", type=int, default=0, help="seed of the tracker (default 0)")
    p.add_argument("--prior-skeleton", choices=("population", "model"), default="population",
                   help="what the estimate starts from and its priors centre on: 'population' (default: the mean "
                        "skeleton of several mocap actors, at the model's stature) or 'model' (the model's own "
                        "skeleton, one training actor's); recorded in the body file")
    p.add_argument("--bias-correction", choices=("arms", "none"), default="arms",
                   help="'arms' (default): shorten the estimate's arms by the cylinder model's bias, learned on other "
                        "people (bench/bias_correction.py); 'none': the fitted body as it is")
    p.add_argument("--body-model", choices=("cylinders", "rounded"), default=None,
                   help="the body's surface: the paper's 'cylinders' (default) or 'rounded' (written to the body file)")
    return p


def run(args) -> int:
    from ..calibrate import CalibrateConfig, calibrate_sequence, save_body

    est = calibrate_sequence(args.sequence, args.model, frames=args.frames, threads=args.threads, seed=args.seed,
                             body_model=args.body_model, config=CalibrateConfig(prior_skeleton=args.prior_skeleton,
                                                    bias_correction=None if args.bias_correction == "none" else "arms"))
    save_body(est, args.out)
    print(f"{est.message} ({est.seconds:.1f} s); wrote {args.out}")
    return 0
