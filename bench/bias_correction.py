"""Does a systematic bias correction of the body estimate pay, held out? (issue 11, fifth pass)

    nice -n 10 python bench/bias_correction.py [--source bench/results/shape5.json]
                                              [--work /work/wt/shape5/bench/work/shape] [--tag shape6_bias]
                                              [--track]

The fourth pass found the cylinder model's estimate biased in a consistent direction (arms ~10 %
long, hips 20-40 mm high, torso / shoulder height up to 5 % off). If the bias comes from the
cylinders' surface not being a person's, it should be roughly the same for every person, so a
fixed correction learned on some bodies should help on others. Per take (bench/bench_shape.py's
11 builds x walking / jogging / boxing), the estimate (``calibrate.estimate_body``'s output, its
factors as bench/bench_shape.py recorded them in ``--source``, rebuilt on the same reference) is
compared with the true skeleton (``mocap.retarget.estimate_body`` of the ground truth) along
the dimensions of :data:`DIMS`: the log ratio estimate / true for lengths and widths, the
offset estimate - true over the true stature for the joints' front-back and vertical places.
A correction is the mean of those over the **training** takes; applied to a held-out take's
estimate it divides each ratio out (subtracts each offset times the estimate's stature).

Folds (every take is evaluated once per fold, never with itself in the training):

* ``builds``: two halves of the builds (A: default, heavy, child, tall, slim; B: the other six);
  learned on the other half (all three motions, so the evaluated actor's other builds are in
  the training: the actor is NOT held out);
* ``builds+actor``: learned on the other half's builds **and the other two motions** (other test
  actors: the evaluated actor's mocap never enters the correction);
* ``population`` (with ``--population-takes``): learned on renders of the population skeleton's
  own actors (CMU 09, 35, HDM05 dg, tr: :data:`POP_TAKES`, every build given), never a test actor;
* ``population+builds``: the same, only the other half's builds.

Variants: ``full`` (every dimension), ``consistent`` (only the dimensions whose bias has one sign
on every training take, the rest shrunk to zero), ``majority`` (one sign on >= 80 % of them),
``arms`` (only the upper arm's and forearm's lengths, the fourth pass's biased dimension).
Judged by joint error of refinement from the true pose (and, with ``--track FOLD:VARIANT,...``,
the hybrid tracker self-initialised with the corrected body), never by D.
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

HALF_A = ("default", "heavy", "child", "tall", "slim")

#: Takes of the population skeleton's actors (CMU 09, 35, HDM05 dg, tr: never a test actor of
#: bench/bench_shape.py), rendered like the bench's, to learn the correction on (--population-takes).
#: name -> (test spec, the bench motion whose prior tracks it). CMU 35's walk is the walking
#: prior's own training take (no other walk of a population actor is in the data); HDM05 dg's take
#: 010 is not among the jogging prior's (008, 009).
POP_TAKES = {
    "pop_cmu35_walk": (("walking/35_01.amc", "walking/35.asf", (0, 358)), "walking"),
    "pop_cmu09_jog": (("jogging/09_06.amc", "jogging/09.asf", (0, 141)), "jogging"),
    "pop_hdm_tr_jog": (("jogging/HDM_tr_jogLeftCircle4StepsRstart_014_120.amc", "jogging/HDM_tr.asf", (0, 250)), "jogging"),
    "pop_hdm_dg_jog": (("jogging/HDM_dg_jogLeftCircle4StepsRstart_010_120.amc", "jogging/HDM_dg.asf", (0, 233)), "jogging"),
}

#: dimension -> (kind, getter): "ratio" (log est/true) or "offset" (est - true, over stature).
DIMS = ("torso", "head", "upper_arm", "forearm", "thigh", "shank", "shoulder_width", "shoulder_height",
        "shoulder_forward", "hip_width", "hip_forward", "hip_height", "neck_height")
OFFSET_DIMS = frozenset({"shoulder_forward", "hip_forward", "hip_height"})


def measure(body) -> dict:
    L = body.lengths
    return {"torso": L[0], "head": L[9], "upper_arm": 0.5 * (L[1] + L[3]), "forearm": 0.5 * (L[2] + L[4]),
            "thigh": 0.5 * (L[5] + L[7]), "shank": 0.5 * (L[6] + L[8]),
            "shoulder_width": body.r_shoulder[0] - body.l_shoulder[0],
            "shoulder_height": 0.5 * (body.r_shoulder[2] + body.l_shoulder[2]),
            "shoulder_forward": 0.5 * (body.r_shoulder[1] + body.l_shoulder[1]),
            "hip_width": body.r_hip[0] - body.l_hip[0],
            "hip_forward": 0.5 * (body.r_hip[1] + body.l_hip[1]),
            "hip_height": 0.5 * (body.r_hip[2] + body.l_hip[2]), "neck_height": body.neck[2]}


def stature(body) -> float:
    return B.dims(body)["stature"]


def bias(est, true) -> dict:
    """The estimate's bias along DIMS: log(est / true), or (est - true) / true stature."""
    me, mt, s = measure(est), measure(true), stature(true)
    return {k: (me[k] - mt[k]) / s if k in OFFSET_DIMS else float(np.log(me[k] / mt[k])) for k in DIMS}


def correct(body, b: dict):
    """``body`` with the bias ``b`` taken out (both sides alike)."""
    r = {k: float(np.exp(-b.get(k, 0.0))) for k in DIMS if k not in OFFSET_DIMS}
    s = stature(body)
    o = {k: -b.get(k, 0.0) * s for k in OFFSET_DIMS}
    L = list(body.lengths)
    L[0] *= r["torso"]
    L[9] *= r["head"]
    for i in (1, 3):
        L[i] *= r["upper_arm"]
    for i in (2, 4):
        L[i] *= r["forearm"]
    for i in (5, 7):
        L[i] *= r["thigh"]
    for i in (6, 8):
        L[i] *= r["shank"]

    def sh(v):
        return (v[0] * r["shoulder_width"], v[1] + o["shoulder_forward"], v[2] * r["shoulder_height"])

    def hp(v):
        return (v[0] * r["hip_width"], v[1] + o["hip_forward"], v[2] + o["hip_height"])

    n = body.neck
    return replace(body, lengths=tuple(L), r_shoulder=sh(body.r_shoulder), l_shoulder=sh(body.l_shoulder),
                   r_hip=hp(body.r_hip), l_hip=hp(body.l_hip), neck=(n[0], n[1], n[2] * r["neck_height"]))


def learn(biases: list[dict], variant: str) -> dict:
    if not biases:
        return {k: 0.0 for k in DIMS}
    m = {k: float(np.mean([b[k] for b in biases])) for k in DIMS}
    if variant == "consistent":
        m = {k: (v if (all(b[k] > 0 for b in biases) or all(b[k] < 0 for b in biases)) else 0.0) for k, v in m.items()}
    elif variant == "majority":
        # One sign on at least 80 % of the training takes.
        m = {k: (v if max(np.mean([b[k] > 0 for b in biases]), np.mean([b[k] < 0 for b in biases])) >= 0.8 else 0.0)
             for k, v in m.items()}
    elif variant == "arms":
        # Only the arms' lengths: the fourth pass's scans found D biased towards long arms.
        m = {k: (v if k in ("upper_arm", "forearm") else 0.0) for k, v in m.items()}
    return m


VARIANTS = ("full", "consistent", "majority", "arms")


def table_source(c: dict, n: int) -> str:
    actors = "CMU 09 and 35, HDM05 dg and tr: " + ", ".join(spec[0].split("/")[1] for spec, _ in POP_TAKES.values())
    return ('"""The body estimate\'s bias correction (hybridtrack.calibrate.correct_bias): written by\n'
            "``python bench/bias_correction.py --population-takes all --write-table``; do not edit.\n\n"
            "The mean log ratio estimate / true of the upper arm's and forearm's lengths over "
            f"{n} renders (bench/bench_shape.py's builds) of the population skeleton's own actors\n"
            f"({actors}; never a bench test actor), cylinder model, 7 cameras.\n\"\"\"\n\n"
            f"N_TAKES = {n}\n"
            "#: body model -> dimension -> log(estimate / true), divided out of the estimate.\n"
            "BIAS = {\n"
            f'    "cylinders": {{"upper_arm": {c["upper_arm"]:.5f}, "forearm": {c["forearm"]:.5f}}},\n'
            "}\n")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--source", default=str(ROOT / "bench" / "results" / "shape5.json"))
    ap.add_argument("--work", default=str(ROOT / "bench" / "work" / "shape"))
    ap.add_argument("--out", default=str(ROOT / "bench" / "results"))
    ap.add_argument("--tag", default="shape6_bias")
    ap.add_argument("--track", default="", help="folds:variants to run the tracker for too, e.g. builds+actor:consistent")
    ap.add_argument("--motions", default="walking,jogging,boxing")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--population-takes", default="", help="builds (comma-separated, or all) of POP_TAKES to render, "
                    "estimate and learn on (fold 'population'); their cache goes to --own-work")
    ap.add_argument("--write-table", action="store_true", help="write python/hybridtrack/_bias_table.py (the 'arms' "
                    "correction learned on all --population-takes) and stop")
    ap.add_argument("--check", action="store_true", help="fail if the committed _bias_table.py is not what the "
                    "population takes give")
    ap.add_argument("--own-work", default=str(ROOT / "bench" / "work" / "shape6"))
    args = ap.parse_args(argv)
    from hybridtrack.calibrate import CalibrateConfig, body_from_factors, prior_reference
    from hybridtrack.mocap.retarget import estimate_body as skeleton_of

    src = json.loads(Path(args.source).read_text())
    rows = [r for r in src["rows"] if r["model"] == "cylinders" and r["body"] == "estimated"]
    work, out = Path(args.work), Path(args.out)
    motions = args.motions.split(",")
    model = B.Cylinders()
    takes = {}
    t0 = time.perf_counter()
    priors = {}
    for r in rows:
        m, b = r["motion"], r["build"]
        if m not in motions:
            continue
        if m not in priors:
            priors[m] = B.train_prior(m)
        prior = priors[m]
        reference = prior_reference(prior.body, CalibrateConfig())
        est = body_from_factors(reference, r["estimate"]["factors"]) if r["estimate"]["accepted"] else reference
        got, want = B.dims(est), r["dims"]["estimated"]
        off = max(abs(got[k] - want[k]) for k in want)
        data = B.observations(m, b, src["frames"], work)
        true = skeleton_of(data["joints"])
        takes[(m, b)] = {"est": est, "true": true, "bias": bias(est, true), "data": data, "prior": prior,
                         "rebuild_mm": off}
    pop = {}
    if args.population_takes:
        from hybridtrack.synth import BUILDS

        own = Path(args.own_work)
        own.mkdir(parents=True, exist_ok=True)
        cache_path = own / "estimates.json"
        cache = json.loads(cache_path.read_text()) if cache_path.exists() else {}
        pbuilds = list(BUILDS) if args.population_takes == "all" else args.population_takes.split(",")
        for b in pbuilds:
            for name, (spec, bench_motion) in POP_TAKES.items():
                B.MOTIONS[name] = {"test": spec, "train": B.MOTIONS[bench_motion]["train"]}
                if bench_motion not in priors:
                    priors[bench_motion] = B.train_prior(bench_motion)
                prior = priors[bench_motion]
                reference = prior_reference(prior.body, CalibrateConfig())
                data = B.observations(name, b, src["frames"], own)
                key = f"{name}/{b}"
                if key not in cache:
                    from hybridtrack.calibrate import estimate_body

                    poses = model.track(prior, data["observations"], reference, args.threads)[1]
                    # Without the shipped correction (it is what this learns).
                    e = estimate_body(data["observations"], poses, reference, threads=args.threads,
                                      config=CalibrateConfig(bias_correction=None))
                    cache[key] = {"accepted": e.accepted, "factors": e.factors}
                    cache_path.write_text(json.dumps(cache, indent=1))
                est = body_from_factors(reference, cache[key]["factors"]) if cache[key]["accepted"] else reference
                true = skeleton_of(data["joints"])
                pop[(name, b)] = {"bias": bias(est, true)}
                B.log(f"  population take {key}: " + ", ".join(f"{k} {v:+.3f}" for k, v in pop[(name, b)]["bias"].items())
                      + f" ({time.perf_counter() - t0:.0f} s)")
    if args.write_table or args.check:
        if not pop:
            sys.exit("--write-table / --check need --population-takes all")
        text = table_source(learn([t["bias"] for t in pop.values()], "arms"), len(pop))
        path = ROOT / "python" / "hybridtrack" / "_bias_table.py"
        if args.check:
            if path.read_text() != text:
                sys.exit(f"{path} is not what the population takes give:\n{text}")
            B.log(f"{path} is what the {len(pop)} population takes give")
            return
        path.write_text(text)
        B.log(f"wrote {path}")
        return
    B.log(f"{len(takes)} takes loaded ({time.perf_counter() - t0:.0f} s); rebuilt estimates within "
          f"{max(t['rebuild_mm'] for t in takes.values()):.2f} mm of the recorded dimensions")

    def training(m, b, fold):
        half = HALF_A if b in HALF_A else tuple(x for (_, x) in takes if x not in HALF_A)
        keys = [(mm, bb) for (mm, bb) in takes if bb not in half and (fold == "builds" or mm != m)]
        return keys

    errs = {}

    def refine_err(key, body):
        d = takes[key]["data"]
        e = B.per_frame_errors(model.refine_from_truth(d["poses"], d["observations"], body), d["joints"])
        return {"mpjpe_mm": float(e.mean()), "worst_frame_mm": float(e.max()), "frames_over_100mm": int((e > 100).sum())}

    def track_err(key, body):
        d = takes[key]["data"]
        joints, _ = model.track(takes[key]["prior"], d["observations"], body, args.threads)
        e = B.per_frame_errors(joints, d["joints"])
        return {"mpjpe_mm": float(e.mean()), "worst_frame_mm": float(e.max()), "frames_over_100mm": int((e > 100).sum())}

    track_runs = {tuple(s.split(":")) for s in filter(None, args.track.split(","))}
    results = {"source": args.source, "dims": list(DIMS), "offset_dims": sorted(OFFSET_DIMS), "half_a": list(HALF_A),
               "takes": {}, "corrections": {}}
    for key in takes:
        m, b = key
        res = {"bias": takes[key]["bias"], "estimate": {"refine": refine_err(key, takes[key]["est"])}}
        if any(True for _ in track_runs):
            res["estimate"]["track"] = track_err(key, takes[key]["est"])
        folds = [("builds", training(m, b, "builds")), ("builds+actor", training(m, b, "builds+actor"))]
        if pop:
            other = [k for k in pop if (k[1] in HALF_A) != (b in HALF_A)]
            folds += [("population", list(pop)), ("population+builds", other)]
        for fold, train in folds:
            src_b = pop if fold.startswith("population") else takes
            for variant in VARIANTS:
                c = learn([src_b[k]["bias"] for k in train], variant)
                body = correct(takes[key]["est"], c)
                name = f"{fold}:{variant}"
                res[name] = {"refine": refine_err(key, body), "n_train": len(train),
                             "correction": {k: round(v, 5) for k, v in c.items()}}
                if (fold, variant) in track_runs:
                    res[name]["track"] = track_err(key, body)
        results["takes"][f"{m}/{b}"] = res
        B.log(f"  {m}/{b}: estimate {res['estimate']['refine']['mpjpe_mm']:.1f} -> "
              + ", ".join(f"{n} {res[n]['refine']['mpjpe_mm']:.1f}" for n in res if ":" in n)
              + f"  ({time.perf_counter() - t0:.0f} s)")
        (out / f"{args.tag}.json").write_text(json.dumps(results, indent=1))
    # The corrections learned on everything (for the report's table only: not used for evaluation).
    for variant in VARIANTS:
        results["corrections"][f"all:{variant}"] = learn([t["bias"] for t in takes.values()], variant)
        if pop:
            results["corrections"][f"population:{variant}"] = learn([t["bias"] for t in pop.values()], variant)
    results["population_takes"] = {f"{k[0]}/{k[1]}": v["bias"] for k, v in pop.items()}
    (out / f"{args.tag}.json").write_text(json.dumps(results, indent=1))
    write_report(results, out / f"{args.tag}.md")
    B.log(f"wrote {out / (args.tag + '.md')} ({time.perf_counter() - t0:.0f} s)")


def write_report(results, path):
    T = results["takes"]
    lines = ["# A fixed bias correction of the body estimate, held out (`python bench/bias_correction.py`)", "",
             "Refinement from the true pose (40 frames, cylinders, 7 cameras), mm. `estimate`: "
             "`calibrate.estimate_body`'s body as bench/bench_shape.py estimated it; the other columns: that body "
             "with a correction learned on other takes only (fold `builds`: the other half of the builds, all "
             "motions; `builds+actor`: the other half of the builds and the other two motions, i.e. other actors). "
             f"Half A: {', '.join(results['half_a'])}; half B the rest.", ""]
    # The bias per dimension over all takes.
    lines += ["## The estimate's bias per dimension (all 33 takes: mean, sd, takes > 0)", "",
              "| dimension | unit | mean | sd | takes > 0 | walking mean | jogging mean | boxing mean |", "|---|---|---|---|---|---|---|---|"]
    for k in results["dims"]:
        v = np.array([t["bias"][k] for t in T.values()])
        per = {m: np.mean([t["bias"][k] for n, t in T.items() if n.startswith(m)] or [np.nan]) for m in ("walking", "jogging", "boxing")}
        unit = "offset / stature" if k in results["offset_dims"] else "log(est/true)"
        lines.append(f"| {k} | {unit} | {v.mean():+.4f} | {v.std():.4f} | {(v > 0).sum()}/{len(v)} | "
                     + " | ".join(f"{per[m]:+.4f}" for m in per) + " |")
    lines.append("")
    names = [n for n in next(iter(T.values())) if ":" in n]
    for metric in ("refine", "track"):
        have = [n for n in names if metric in next(iter(T.values()))[n]]
        if not have:
            continue
        lines += [f"## {metric}: mean joint error by motion (held out), takes better, mean change, worst-frame change", "",
                  "| variant | walking | jogging | boxing | all | better | mean change | worst frame: mean change | worst frame: max rise |",
                  "|---|---|---|---|---|---|---|---|---|"]
        base = {n: t["estimate"][metric] for n, t in T.items()}

        def row(label, get):
            per = {m: np.mean([get(t)["mpjpe_mm"] for n, t in T.items() if n.startswith(m)] or [np.nan])
                   for m in ("walking", "jogging", "boxing")}
            allv = np.array([get(t)["mpjpe_mm"] for t in T.values()])
            b = np.array([base[n]["mpjpe_mm"] for n in T])
            w = np.array([get(t)["worst_frame_mm"] for t in T.values()])
            wb = np.array([base[n]["worst_frame_mm"] for n in T])
            return (f"| {label} | " + " | ".join(f"{per[m]:.2f}" for m in per) + f" | {allv.mean():.2f} | "
                    f"{(allv < b).sum()}/{len(b)} | {np.mean(allv - b):+.2f} | {np.mean(w - wb):+.2f} | {np.max(w - wb):+.1f} |")

        lines.append(row("estimate (no correction)", lambda t: t["estimate"][metric]))
        for n in have:
            lines.append(row(n, lambda t, n=n: t[n][metric]))
        lines.append("")
        lines += [f"### {metric} per take", "", "| take | estimate | " + " | ".join(have) + " |", "|---|---|" + "---|" * len(have)]
        for n, t in T.items():
            lines.append(f"| {n} | {t['estimate'][metric]['mpjpe_mm']:.1f} | "
                         + " | ".join(f"{t[h][metric]['mpjpe_mm']:.1f}" for h in have) + " |")
        lines.append("")
    lines += ["## Corrections learned on all 33 takes (for reference; never used for evaluation)", "",
              "| dimension | " + " | ".join(results["corrections"]) + " |", "|---|" + "---|" * len(results["corrections"])]
    for k in results["dims"]:
        lines.append(f"| {k} | " + " | ".join(f"{c[k]:+.4f}" for c in results["corrections"].values()) + " |")
    path.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
