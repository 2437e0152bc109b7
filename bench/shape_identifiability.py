"""Which of the body's dimensions does the evidence see? (issue 11, fourth pass)

    nice -n 10 python bench/shape_identifiability.py [--takes walking/default,jogging/default]
                                                    [--frames 8] [--tag shape5_identifiability]

For a take of bench/bench_shape.py (its hull cache and renders), the test actor's **true**
skeleton (``mocap.retarget.estimate_body`` of the ground truth: the bench's oracle body) is
moved along one dimension at a time, and at every trial body the poses of K frames are refined
*from the true poses* by D (the tracker's refinement, as the estimate refines them). Recorded per
trial: D (Eq 30, mm^2 per point, the hull's every 3rd point), the mean IoU of the model's
silhouette against the renderer's true masks at those refined poses (``_core.MaskScorer``) and
at the true poses, and the joints' mean error. A dimension the evidence identifies has its D
minimum (IoU maximum) at the truth (0) and a clear rise either side; a flat curve means the
estimate can only keep that dimension at its prior; a minimum elsewhere means the evidence is
biased by the model's surface (cylinders against the renderer's tapered, rounded person) and an
estimate that follows it moves the joints away.

No ground truth enters the library: this is a diagnostic of the estimate's evidence, for the
README's "Fourth pass". Results: bench/results/<tag>.md and .json.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "python"))
sys.path.insert(0, str(ROOT / "bench"))

import bench_shape as B  # noqa: E402


def _shift_joint(body, upper: int, amount: float):
    """The joint between part ``upper`` and the next moved ``amount`` mm up the limb (the
    limb's length kept): the knee's or elbow's place."""
    L = list(body.lengths)
    L[upper] -= amount
    L[upper + 1] += amount
    return replace(body, lengths=tuple(L))


def _tilt(body, amount: float):
    """The left shoulder joint ``amount / 2`` mm up and the right one down."""
    r, lft = np.array(body.r_shoulder), np.array(body.l_shoulder)
    r[2] -= 0.5 * amount
    lft[2] += 0.5 * amount
    return replace(body, r_shoulder=tuple(r), l_shoulder=tuple(lft))


def perturbations():
    """name -> (grid of amounts, the truth's amount, function (body, amount) -> body, unit)."""
    from hybridtrack.calibrate import body_from_factors

    def factor(k):
        return lambda b, v: body_from_factors(b, {k: float(v)})

    mm = lambda a, b, s: np.arange(a, b + 1e-9, s)  # noqa: E731
    ratio = lambda a, s: np.round(np.exp(np.arange(-a, a + 1e-9, s)), 4)  # noqa: E731
    return {
        "legs (length)": (ratio(0.1, 0.05), 1.0, factor("legs"), "x"),
        "torso (length)": (ratio(0.1, 0.05), 1.0, factor("torso"), "x"),
        "arms (length)": (ratio(0.1, 0.05), 1.0, factor("arms"), "x"),
        "head (length)": (ratio(0.1, 0.05), 1.0, factor("head"), "x"),
        "shoulder width": (ratio(0.2, 0.1), 1.0, factor("shoulders"), "x"),
        "shoulder height": (ratio(0.1, 0.05), 1.0, factor("shoulder_height"), "x"),
        "hip width": (ratio(0.2, 0.1), 1.0, factor("hips"), "x"),
        "girth": (ratio(0.3, 0.15), 1.0, factor("girth"), "x"),
        "right knee up the leg": (mm(-40, 40, 20), 0.0, lambda b, v: _shift_joint(b, 5, v), "mm"),
        "left knee up the leg": (mm(-40, 40, 20), 0.0, lambda b, v: _shift_joint(b, 7, v), "mm"),
        "right elbow up the arm": (mm(-30, 30, 15), 0.0, lambda b, v: _shift_joint(b, 1, v), "mm"),
        "shoulder tilt (left up)": (mm(-30, 30, 15), 0.0, _tilt, "mm"),
        "shoulders forward": (mm(-40, 40, 20), 0.0, factor("shoulder_forward"), "mm"),
        "hips forward": (mm(-40, 40, 20), 0.0, factor("hip_forward"), "mm"),
        "hips down": (mm(-40, 40, 20), 0.0, factor("hip_height"), "mm"),
        "hand length": (ratio(0.3, 0.15), 1.0, lambda b, v: replace(b, hand_length=b.hand_length * float(v)), "x"),
    }


def scan_take(motion, build, n_frames, work, k_frames, model="cylinders"):
    from hybridtrack.body import forward_kinematics
    from hybridtrack.geometry import LikelihoodConfig, distance_term
    from hybridtrack.mocap.retarget import estimate_body
    from hybridtrack.refine import refine
    from hybridtrack.tracker import TrackerConfig

    data = B.observations(motion, build, n_frames, work)
    masks = B.take_masks(motion, build, n_frames, work)
    gt = data["joints"]
    oracle = estimate_body(gt).with_model(model)
    frames = np.unique(np.linspace(0, len(gt) - 1, k_frames).round().astype(int))
    obs = [tuple(np.ascontiguousarray(a[::3]) for a in data["observations"][t]) for t in frames]
    X0, G = data["poses"][frames], gt[frames]
    cfg = TrackerConfig()
    lik = LikelihoodConfig()

    def evaluate(body):
        X = np.array([refine(x, p, n, body=body, config=cfg.refine, likelihood=cfg.likelihood).poses
                      for x, (p, n) in zip(X0, obs)])
        d = float(np.mean([float(distance_term(x, p, n, body=body, config=lik)) for x, (p, n) in zip(X, obs)]))
        iou = float(np.mean([masks[t].score(x[None], body)[0] for t, x in zip(frames, X)]))
        iou_true = float(np.mean([masks[t].score(x[None], body)[0] for t, x in zip(frames, X0)]))
        err = float(np.linalg.norm(forward_kinematics(X, body).joints - G, axis=-1).mean())
        return {"d": d, "iou": iou, "iou_true_pose": iou_true, "mpjpe_mm": err}

    out = {}
    for name, (grid, truth, move, unit) in perturbations().items():
        rows = [dict(amount=float(v), **evaluate(move(oracle, v))) for v in grid]
        out[name] = {"unit": unit, "truth": truth, "rows": rows}
        d = [r["d"] for r in rows]
        B.log(f"  {motion}/{build} {name:24s} D-argmin {grid[int(np.argmin(d))]:+7.3f}  D " + " ".join(f"{v:4.0f}" for v in d))
    return {"frames": [int(t) for t in frames], "scans": out}


def verdict(scan):
    """'seen' (D's minimum at the truth, rising >= 5 % of D at the grid's ends), 'flat' (D within
    2 % over the grid), else 'biased' (the minimum elsewhere)."""
    rows, truth = scan["rows"], scan["truth"]
    d = np.array([r["d"] for r in rows])
    a = np.array([r["amount"] for r in rows])
    at = int(np.argmin(np.abs(a - truth)))
    if (d.max() - d.min()) < 0.02 * d[at]:
        return "flat"
    best = int(np.argmin(d))
    if abs(best - at) <= 0 or (d[at] - d.min()) < 0.005 * d[at]:
        return "seen"
    return "biased"


def write_report(results, path):
    lines = [f"# Which body dimensions the evidence sees (`python bench/shape_identifiability.py`, model {results.get('model', 'cylinders')})", "",
             "The test actor's true skeleton moved along one dimension at a time; poses refined from the true pose by D "
             "at each trial body (K frames evenly spaced over the take). D in mm^2 per point; IoU: the model's silhouette "
             "against the renderer's true masks, mean over the 7 views and K frames, at the refined poses (at the true "
             "poses in brackets); err: the joints' mean error (mm). The truth is amount 0 (mm) or 1 (x). Verdict on D: "
             "seen = minimum at the truth; flat = D within 2 % over the grid; biased = minimum elsewhere.", ""]
    for take, res in results["takes"].items():
        lines += [f"## {take} (frames {res['frames']})", "",
                  "| dimension | amounts | D | IoU at refined poses (at true poses) | joint error mm | D's minimum at | IoU's maximum at | verdict |",
                  "|---|---|---|---|---|---|---|---|"]
        for name, scan in res["scans"].items():
            rows = scan["rows"]
            amounts = " ".join(f"{r['amount']:g}" for r in rows)
            d = " ".join(f"{r['d']:.0f}" for r in rows)
            iou = " ".join(f"{r['iou']:.3f}" for r in rows)
            iou_t = " ".join(f"{r['iou_true_pose']:.3f}" for r in rows)
            err = " ".join(f"{r['mpjpe_mm']:.1f}" for r in rows)
            dmin = rows[int(np.argmin([r["d"] for r in rows]))]["amount"]
            imax = rows[int(np.argmax([r["iou"] for r in rows]))]["amount"]
            lines.append(f"| {name} | {amounts} {scan['unit']} | {d} | {iou} ({iou_t}) | {err} | {dmin:g} | {imax:g} | {verdict(scan)} |")
        lines.append("")
    path.write_text("\n".join(lines) + "\n")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--takes", default="walking/default,jogging/default", help="motion/build, comma-separated")
    ap.add_argument("--frames", type=int, default=8, help="K frames scanned (default 8)")
    ap.add_argument("--work", default=str(ROOT / "bench" / "work" / "shape"))
    ap.add_argument("--out", default=str(ROOT / "bench" / "results"))
    ap.add_argument("--tag", default="shape5_identifiability")
    ap.add_argument("--model", default="cylinders", help="the body model scanned (cylinders, rounded)")
    args = ap.parse_args(argv)
    work, out = Path(args.work), Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    results = {"frames": args.frames, "model": args.model, "takes": {}}
    t0 = time.perf_counter()
    for spec in args.takes.split(","):
        motion, build = spec.split("/")
        results["takes"][spec] = scan_take(motion, build, 40, work, args.frames, args.model)
        (out / f"{args.tag}.json").write_text(json.dumps(results, indent=1))
    write_report(results, out / f"{args.tag}.md")
    B.log(f"wrote {out / (args.tag + '.md')} ({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
