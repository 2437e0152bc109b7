"""``hybridtrack evaluate OUT [GROUND_TRUTH.npz]``: metrics of a track against ground truth."""

from __future__ import annotations

import json
from pathlib import Path


def add_parser(sub):
    p = sub.add_parser("evaluate", help="compare a track with ground truth",
                       description="Mean per-joint position error (HumanEva style), joint-position RMSE, joint-angle "
                                   "RMSE, a per-joint table, the worst frame and the frames over 100 mm.")
    p.add_argument("out", metavar="OUT", help="the --out folder of 'hybridtrack track'")
    p.add_argument("ground_truth", nargs="?", metavar="GROUND_TRUTH.npz",
                   help="default: the sequence's ground_truth.npz named in OUT/summary.json")
    p.add_argument("--json", action="store_true", help="print the metrics as JSON")
    return p


def run(args) -> int:
    from ..errors import InputDataError
    from ..evaluate import evaluate_track, load_ground_truth, load_track

    track = load_track(args.out)
    gt_path = args.ground_truth
    if gt_path is None:
        summary = Path(args.out) / "summary.json"
        seq = json.loads(summary.read_text()).get("sequence") if summary.exists() else None
        if not seq:
            raise InputDataError(f"{args.out}: no ground truth given and no sequence named in summary.json")
        gt_path = Path(seq) / "ground_truth.npz"
    metrics = evaluate_track(track, load_ground_truth(gt_path))
    print(json.dumps(metrics.to_dict(), indent=2) if args.json else metrics.table())
    return 0
