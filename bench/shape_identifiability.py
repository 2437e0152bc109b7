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


#: Groups of the body's numbers swapped between the estimate and the true skeleton (--swap).
SWAP_GROUPS = {"torso length": ("lengths", (0,)), "head length": ("lengths", (9,)), "upper arms": ("lengths", (1, 3)),
               "forearms": ("lengths", (2, 4)), "thighs": ("lengths", (5, 7)), "shanks": ("lengths", (6, 8)),
               "shoulder joints": ("fields", ("r_shoulder", "l_shoulder")), "hip joints": ("fields", ("r_hip", "l_hip")),
               "neck": ("fields", ("neck",)), "radii": ("fields", ("radii", "torso_radius_y")),
               "hand and foot": ("fields", ("hand_length", "foot_height"))}


def _swap(dst, src, group):
    kind, idx = SWAP_GROUPS[group]
    if kind == "lengths":
        L = list(dst.lengths)
        for k in idx:
            L[k] = src.lengths[k]
        return replace(dst, lengths=tuple(L))
    return replace(dst, **{k: getattr(src, k) for k in idx})


def swap_take(motion, build, n_frames, work, threads=2):
    """Where the estimate's error is: refinement from the truth (all frames) with the true
    skeleton with one group of numbers taken from the estimate, and the estimate with that group
    taken from the true skeleton."""
    from hybridtrack.calibrate import CalibrateConfig, estimate_body, prior_reference
    from hybridtrack.mocap.retarget import estimate_body as skeleton_of

    prior = B.train_prior(motion)
    data = B.observations(motion, build, n_frames, work)
    gt, obs = data["joints"], data["observations"]
    model = B.Cylinders()
    oracle = skeleton_of(gt)
    reference = prior_reference(prior.body, CalibrateConfig())
    est = estimate_body(obs, model.track(prior, obs, reference, threads)[1], reference).body

    def err(body):
        return float(B.per_frame_errors(model.refine_from_truth(data["poses"], obs, body), gt).mean())

    rows = {"oracle": err(oracle), "estimate": err(est)}
    for g in SWAP_GROUPS:
        rows[g] = {"oracle_with_estimate_s": err(_swap(oracle, est, g)), "estimate_with_true": err(_swap(est, oracle, g))}
    B.log(f"  {motion}/{build} swap: " + ", ".join(f"{k} {v if isinstance(v, float) else v['estimate_with_true']:.1f}"
                                                    for k, v in rows.items()))
    return rows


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
    if best == at or (d[at] - d.min()) < 0.005 * d[at]:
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
    if results.get("swaps"):
        takes = list(results["swaps"])
        lines += ["## Where the estimate's error is (refinement from the truth, all frames, mm)", "",
                  "The estimate (this branch's default `estimate_body` on the self-initialised track) against the true "
                  "skeleton, one group of numbers exchanged at a time: the true skeleton with the estimate's group, "
                  "and the estimate with the true group.", "",
                  "| group | " + " | ".join(f"{t}: true with the estimate's / estimate with the true" for t in takes) + " |",
                  "|---|" + "---|" * len(takes)]
        sw = results["swaps"]
        lines.append("| (none) | " + " | ".join(f"{sw[t]['oracle']:.1f} / {sw[t]['estimate']:.1f}" for t in takes) + " |")
        for g in SWAP_GROUPS:
            lines.append(f"| {g} | " + " | ".join(f"{sw[t][g]['oracle_with_estimate_s']:.1f} / {sw[t][g]['estimate_with_true']:.1f}"
                                                  for t in takes) + " |")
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
    ap.add_argument("--swap", default="", help="takes (motion/build, comma-separated) for the table of swapped groups")
    ap.add_argument("--merge", action="store_true", help="keep the takes already in <tag>.json")
    args = ap.parse_args(argv)
    work, out = Path(args.work), Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    results = {"frames": args.frames, "model": args.model, "takes": {}, "swaps": {}}
    if args.merge and (out / f"{args.tag}.json").exists():
        results = {**results, **json.loads((out / f"{args.tag}.json").read_text())}
        results.setdefault("swaps", {})
    t0 = time.perf_counter()
    for spec in filter(None, args.swap.split(",")):
        motion, build = spec.split("/")
        results["swaps"][spec] = swap_take(motion, build, 40, work)
        (out / f"{args.tag}.json").write_text(json.dumps(results, indent=1))
    for spec in filter(None, args.takes.split(",")):
        motion, build = spec.split("/")
        results["takes"][spec] = scan_take(motion, build, 40, work, args.frames, args.model)
        (out / f"{args.tag}.json").write_text(json.dumps(results, indent=1))
    write_report(results, out / f"{args.tag}.md")
    B.log(f"wrote {out / (args.tag + '.md')} ({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
