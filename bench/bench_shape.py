"""A body that fits people (issue 11): every build x walking / jogging / boxing, the prior trained
on another actor.

    nice -n 10 python bench/bench_shape.py [--quick] [--frames 40] [--builds all] [--models cylinders]
                                           [--bodies default,skeleton,oracle,estimated,estimated_d]
                                           [--cameras 7] [--work bench/work/shape] [--models cylinders,rounded]
                                           [--population "CMU 09,CMU 35,..."]

For each motion a test take of one actor is resized to every build of ``hybridtrack synth
--shape`` (the ground truth is the resized mocap skeleton's joints) and rendered by the synth
renderer (7 cameras, 640 x 480, the wide studio rig of bench/table2.py); the hull is computed
from the renderer's true silhouettes (the issue ruled out the silhouettes: the true masks give
the same floor) and cached. The motion prior is trained on a *different actor's* take. Then, for
every body model and body:

* **refinement from the true pose**: each frame refined on its own from the ground-truth pose
  (retargeted to the build's skeleton), with the tracker's refinement settings;
* **the tracker**: hybrid, 40 particles, self-initialised (no ground truth at the start).

Reported: mean joint error (MPJPE, mm), the worst frame's mean error, frames whose mean error
exceeds 100 mm. Judged by joint error, never by D. Bodies: ``default`` (BodyDimensions()),
``skeleton`` (the prior's, i.e. the training actor's: what ``track`` uses unless told),
``oracle`` (the test skeleton's own lengths, from the ground truth: not available to a user,
the floor of the model's shape alone), ``population`` (hybridtrack.population's skeleton at the
training actor's stature, not estimated), ``estimated`` (hybridtrack.calibrate.estimate_body on a
self-initialised track with the prior's body: shape from the person, no ground truth; its
dimensions against the true skeleton's are in the JSON), ``estimated_d`` (the same with every
dimension from D and accepted on D alone: the estimator before the contact girth),
``estimated_model`` / ``estimated_pop`` / ``estimated_pop_sd`` (the estimator with the priors
centred on the model's skeleton / on the population skeleton / on it with the population's
spreads: ``CalibrateConfig.prior_skeleton`` and ``prior_sd``). Per joint
refinement errors and the estimate's skeleton offsets against the truth are reported too.
``--cameras 4``: the same studio with four cameras (a looser hull). Results:
bench/results/shape*.json and .md (``--tag``).

Held out: the test actors (CMU 07, HDM05 bd, CMU 135) never train the prior (CMU 35, HDM05 dg,
Bandai Namco set 1) nor the population skeleton (CMU 09, 35, HDM05 dg, tr:
hybridtrack.population); nothing in the model or the builds was tuned on these frames.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATA = (ROOT / ".." / "shared" / "data" / "mocap").resolve()
sys.path.insert(0, str(ROOT / "python"))

# motion -> test (file, skeleton, raw 120 Hz frames), train (files of another actor).
MOTIONS = {
    "walking": {"test": ("walking/07_05.amc", "walking/07.asf", (200, 520)),
                "train": [("walking/35_01.amc", "walking/35.asf", (0, 358))]},
    "jogging": {"test": ("jogging/HDM_bd_jogLeftCircle4StepsRstart_002_120.amc", "jogging/HDM_bd.asf", (0, 247)),
                "train": [("jogging/HDM_dg_jogLeftCircle4StepsRstart_008_120.amc", "jogging/HDM_dg.asf", (0, 203)),
                          ("jogging/HDM_dg_jogLeftCircle4StepsRstart_009_120.amc", "jogging/HDM_dg.asf", (0, 200))]},
    "boxing": {"test": ("boxing/135_06.amc", "boxing/135.asf", (440, 1040)),
               "train": [("boxing/dataset-1_punch_normal_001.bvh", None, (0, 224))]},
}
FPS = 60.0
STUDIO = {"radius": (5000.0, 6500.0), "fill": 0.4}


def log(*a):
    print(*a, flush=True)


def load(spec):
    from hybridtrack.mocap import load_motion

    path, skel, (a, b) = spec
    clip = load_motion(DATA / path, skeleton=None if skel is None else DATA / skel)
    return clip.slice(a, min(b, clip.n_frames)).resample(FPS)


def observations(motion, build_name, n_frames, work, force=False, cameras=7):
    """The build's ground truth and hull observations of ``n_frames`` seen by ``cameras`` of the
    studio rig (cached)."""
    from hybridtrack.cameras import Rig
    from hybridtrack.hull import visual_hull
    from hybridtrack.synth import BUILDS, Renderer, SynthConfig, body_scale, build_clip, center_clip
    from hybridtrack.tracker import _default_hull

    cache = work / (f"{motion}_{build_name}_{n_frames}" + ("" if cameras == 7 else f"_{cameras}cams") + ".npz")
    if cache.exists() and not force:
        z = np.load(cache, allow_pickle=False)
        obs = [(z[f"points_{t}"], z[f"normals_{t}"]) for t in range(int(z["n"]))]
        return {"joints": z["joints"], "poses": z["poses"], "observations": obs, "stature": float(z["stature"])}
    t0 = time.perf_counter()
    clip = load(MOTIONS[motion]["test"]).slice(0, n_frames)
    clip, _ = center_clip(clip)
    build = BUILDS[build_name]
    clip = build_clip(clip, build)
    rig = Rig.default(cameras, (640, 480), **STUDIO)
    renderer = Renderer(rig, SynthConfig(noise="none", seed=0), scale=body_scale(clip.joints), build=build)
    hull_config = _default_hull()
    obs = []
    for t in range(clip.n_frames):
        frame = renderer.render_frame(clip.joints[t], {k: v[t] for k, v in clip.extras.items()}, t)
        hull = visual_hull(frame.masks, rig, hull_config)
        obs.append((hull.points, hull.normals))
    from hybridtrack.synth import stature

    arrays = {"joints": clip.joints, "poses": clip.poses, "n": len(obs), "stature": stature(clip.joints)}
    for t, (p, n) in enumerate(obs):
        arrays[f"points_{t}"], arrays[f"normals_{t}"] = p, n
    work.mkdir(parents=True, exist_ok=True)
    np.savez(cache, **arrays)
    log(f"  rendered {motion}/{build_name}: {clip.n_frames} frames, {np.mean([len(p) for p, _ in obs]):.0f} hull "
        f"points per frame, {time.perf_counter() - t0:.0f} s")
    return {"joints": clip.joints, "poses": clip.poses, "observations": obs, "stature": stature(clip.joints)}


def take_masks(motion, build_name, n_frames, work, cameras=7):
    """The renderer's true masks of the take (what the hull was carved from), one
    hybridtrack.mask_refine.FrameMasks per frame (cached, bit-packed, beside the hull cache)."""
    from hybridtrack.cameras import Rig
    from hybridtrack.mask_refine import FrameMasks
    from hybridtrack.synth import BUILDS, Renderer, SynthConfig, body_scale, build_clip, center_clip

    rig = Rig.default(cameras, (640, 480), **STUDIO)
    cache = work / (f"{motion}_{build_name}_{n_frames}" + ("" if cameras == 7 else f"_{cameras}cams") + "_masks.npz")
    names = [c.name for c in rig]
    if cache.exists():
        z = np.load(cache, allow_pickle=False)
        packed, shape = z["masks"], tuple(z["shape"])
    else:
        clip = load(MOTIONS[motion]["test"]).slice(0, n_frames)
        clip, _ = center_clip(clip)
        build = BUILDS[build_name]
        clip = build_clip(clip, build)
        renderer = Renderer(rig, SynthConfig(noise="none", seed=0), scale=body_scale(clip.joints), build=build)
        frames = []
        for t in range(clip.n_frames):
            fr = renderer.render_frame(clip.joints[t], {k: v[t] for k, v in clip.extras.items()}, t)
            frames.append(np.stack([np.asarray(fr.masks[n]) > 0 for n in names]))
        m = np.stack(frames)
        shape = m.shape
        packed = np.packbits(m.reshape(-1))
        work.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(cache, masks=packed, shape=np.array(shape))
    m = np.unpackbits(packed)[: int(np.prod(shape))].reshape(shape).astype(np.uint8)
    return [FrameMasks(rig, {n: m[t, i] for i, n in enumerate(names)}) for t in range(shape[0])]


def train_prior(motion):
    from hybridtrack.prior import VQPCAPrior

    clips = [load(s) for s in MOTIONS[motion]["train"]]
    X = np.concatenate([c.poses for c in clips])
    prior = VQPCAPrior(n_regions=20, n_dims=3, random_state=0).fit(X, [c.n_frames for c in clips])
    prior.body = clips[0].body
    return prior


def per_frame_errors(joints, gt):
    return np.linalg.norm(joints - gt, axis=-1).mean(axis=-1)


def summary(err):
    return {"mpjpe_mm": float(err.mean()), "worst_frame_mm": float(err.max()), "frames_over_100mm": int((err > 100).sum())}


def dims(body) -> dict:
    """A body's main dimensions (mm): stature (sole to crown, standing), legs, arms, torso and
    head lengths, shoulder width, the mean limb radius."""
    from hybridtrack.body import standing_height

    L = body.lengths
    return {"stature": round(standing_height(body) + L[0] + L[9] + body.foot_height, 1),
            "legs": round(0.5 * (L[5] + L[6] + L[7] + L[8]), 1), "arms": round(0.5 * (L[1] + L[2] + L[3] + L[4]), 1),
            "torso": round(L[0], 1), "head": round(L[9], 1),
            "shoulder_width": round(body.r_shoulder[0] - body.l_shoulder[0], 1),
            "limb_radius": round(float(np.mean(body.radii[1:9])), 1),
            "thigh": round(0.5 * (L[5] + L[7]), 1), "shank": round(0.5 * (L[6] + L[8]), 1),
            "upper_arm": round(0.5 * (L[1] + L[3]), 1), "forearm": round(0.5 * (L[2] + L[4]), 1),
            "shoulder_forward": round(0.5 * (body.r_shoulder[1] + body.l_shoulder[1]), 1),
            "shoulder_height": round(0.5 * (body.r_shoulder[2] + body.l_shoulder[2]), 1),
            "hip_width": round(body.r_hip[0] - body.l_hip[0], 1),
            "hip_forward": round(0.5 * (body.r_hip[1] + body.l_hip[1]), 1),
            "hip_height": round(0.5 * (body.r_hip[2] + body.l_hip[2]), 1)}


class Cylinders:
    """The paper's 10-cylinder model (hybridtrack.body / refine / tracker)."""

    name = "cylinders"

    def bodies(self, prior, gt_joints):
        from hybridtrack.body import BodyDimensions
        from hybridtrack.mocap.retarget import estimate_body

        from hybridtrack.population import population_body, stature

        return {"default": BodyDimensions(), "skeleton": prior.body, "oracle": estimate_body(gt_joints),
                "population": population_body(stature(prior.body))}

    _tracks: dict = {}

    def start_poses(self, prior, obs, reference, threads):
        """The self-initialised track with the reference body the estimate starts from (one per
        take and reference, shared by the estimate's variants)."""
        key = (id(obs), self.name, reference.to_array().tobytes())
        if key not in Cylinders._tracks:
            Cylinders._tracks.clear()
            Cylinders._tracks[key] = self.track(prior, obs, reference, threads)[1]
        return Cylinders._tracks[key]

    def estimate(self, prior, obs, threads, config=None):
        """The body from the person: a self-initialised track with the prior's body, then
        hybridtrack.calibrate.estimate_body on its poses (no ground truth)."""
        from hybridtrack.calibrate import estimate_body, prior_reference

        reference = prior_reference(prior.body, config)
        poses = self.start_poses(prior, obs, reference, threads)
        return estimate_body(obs, poses, reference, threads=threads, config=config)

    def refine_from_truth(self, poses, obs, body):
        from hybridtrack.body import forward_kinematics
        from hybridtrack.refine import refine
        from hybridtrack.tracker import TrackerConfig

        cfg = TrackerConfig()
        out = np.array([refine(x, p, n, body=body, config=cfg.refine, likelihood=cfg.likelihood).poses
                        for x, (p, n) in zip(poses, obs)])
        return forward_kinematics(out, body).joints

    def track(self, prior, obs, body, threads):
        from hybridtrack.api import make_tracker
        from hybridtrack.frames import Observation
        from hybridtrack.pipeline import track

        tracker = make_tracker(prior, method="hybrid", threads=threads, seed=0, body=body)
        result, _ = track([(t, Observation(p, n)) for t, (p, n) in enumerate(obs)], tracker)
        return result.joints, result.poses


class Rounded(Cylinders):
    """The rounded model (hybridtrack.body BODY_MODELS "rounded": round-cone limbs, a tapered
    slab torso, feet, a round head) with the same dimensions, joints and DoF."""

    name = "rounded"

    def bodies(self, prior, gt_joints):
        return {k: v.with_model("rounded") for k, v in super().bodies(prior, gt_joints).items()}

    def estimate(self, prior, obs, threads, config=None):
        from hybridtrack.calibrate import estimate_body, prior_reference

        reference = prior_reference(prior.body.with_model("rounded"), config)
        poses = self.start_poses(prior, obs, reference, threads)
        return estimate_body(obs, poses, reference, threads=threads, config=config)


MODELS = {"cylinders": Cylinders, "rounded": Rounded}


def _estimates():
    from hybridtrack.calibrate import CalibrateConfig

    # "estimated": the estimator's defaults; "estimated_d": every dimension from D, the girth too,
    # accepted on D alone (the estimator before the contact girth and the hull-extent acceptance).
    # "estimated_model" / "estimated_pop": the estimator with the model's skeleton (one training
    # actor's) or the population skeleton (hybridtrack.population) as the priors' reference;
    # "estimated_pop_sd": the population's reference and its spreads.
    return {"estimated": CalibrateConfig(), "estimated_d": CalibrateConfig(contact_quantile=None, accept_on="d"),
            "estimated_model": CalibrateConfig(prior_skeleton="model"),
            "estimated_pop": CalibrateConfig(prior_skeleton="population"),
            "estimated_pop_sd": CalibrateConfig(prior_skeleton="population", prior_sd="population")}


ESTIMATES = _estimates()


def main(argv=None):
    from hybridtrack.synth import BUILDS

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=40, help="frames per take at 60 Hz (default 40)")
    ap.add_argument("--quick", action="store_true", help="15 frames, builds default/heavy/child, walking only")
    ap.add_argument("--builds", default="all")
    ap.add_argument("--motions", default="walking,jogging,boxing")
    ap.add_argument("--models", default=",".join(MODELS))
    ap.add_argument("--bodies", default="default,skeleton,oracle,estimated")
    ap.add_argument("--no-track", action="store_true", help="refinement from the truth only")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--cameras", type=int, default=7, help="cameras of the studio rig (default 7; 4: a sparse rig's loose hull)")
    ap.add_argument("--work", default=str(ROOT / "bench" / "work" / "shape"))
    ap.add_argument("--out", default=str(ROOT / "bench" / "results"))
    ap.add_argument("--tag", default="shape", help="results file stem (default shape)")
    ap.add_argument("--merge", default="", help="results JSON files (comma-separated) whose rows join this one's")
    ap.add_argument("--report-only", action="store_true", help="run nothing: merge and write the report")
    ap.add_argument("--population", default="", metavar="ACTORS",
                    help="the population skeleton from these actors of hybridtrack.population.ACTORS (comma-separated, "
                         "computed from the data now) instead of the shipped table, e.g. "
                         "'CMU 09,CMU 35,HDM05 dg,HDM05 tr,Bandai Namco'")
    args = ap.parse_args(argv)
    if not DATA.exists():
        sys.exit(f"the mocap data is not at {DATA}")
    if args.population:
        import hybridtrack._population_table as table
        from hybridtrack.population import ACTORS, population_statistics

        names = [a.strip() for a in args.population.split(",")]
        unknown = [a for a in names if a not in ACTORS]
        if unknown:
            sys.exit(f"--population: unknown actors {unknown}; known: {', '.join(ACTORS)}")
        stats = population_statistics(DATA, actors={a: ACTORS[a] for a in names}, exclude=())
        table.MEAN, table.SD, table.STATURE_MM = stats.mean, stats.sd, stats.stature_mm
        log(f"population skeleton from {', '.join(stats.actors)}")
    builds = list(BUILDS) if args.builds == "all" else args.builds.split(",")
    motions = args.motions.split(",")
    n_frames = args.frames
    if args.quick:
        builds, motions, n_frames = ["default", "heavy", "child"], ["walking"], 15
    work, out = Path(args.work), Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    results = {"frames": n_frames, "cameras": args.cameras, "builds": builds, "motions": motions, "rows": [], "machine": {"cores": os.cpu_count()},
               "splits": {m: {"test": MOTIONS[m]["test"][0], "train": [s[0] for s in MOTIONS[m]["train"]]} for m in motions}}
    json_path = out / f"{args.tag}.json"
    if json_path.exists():
        # Rows of earlier runs (other models or bodies) are kept; the same row is replaced.
        old = json.loads(json_path.read_text())
        if old.get("frames") == n_frames and old.get("cameras", 7) == args.cameras:
            results["rows"] = old["rows"]
            results["splits"] = {**old.get("splits", {}), **results["splits"]}
    for extra in filter(None, args.merge.split(",")):
        other = json.loads(Path(extra).read_text())
        keys = {tuple(r[k] for k in ("motion", "build", "model", "body")) for r in other["rows"]}
        results["rows"] = [r for r in results["rows"] if tuple(r[k] for k in ("motion", "build", "model", "body")) not in keys]
        results["rows"] += other["rows"]
        results["splits"] = {**other.get("splits", {}), **results["splits"]}
    if args.report_only:
        motions = []
        json_path.write_text(json.dumps(results, indent=1))
    for motion in motions:
        log(f"== {motion}")
        prior = train_prior(motion)
        for build in builds:
            data = observations(motion, build, n_frames, work, cameras=args.cameras)
            gt = data["joints"]
            for model_name in args.models.split(","):
                model = MODELS[model_name]()
                bodies = model.bodies(prior, gt)
                for body_name in args.bodies.split(","):
                    row = {"motion": motion, "build": build, "model": model_name, "body": body_name,
                           "stature_mm": data["stature"]}
                    if body_name in ESTIMATES:
                        cpu = time.process_time()
                        est = model.estimate(prior, data["observations"], args.threads, ESTIMATES[body_name])
                        row["estimate_cpu_s"] = time.process_time() - cpu  # the start track too, if not shared
                        body = est.body
                        row["estimate"] = est.to_dict()
                        row["dims"] = {"estimated": dims(body), "true": dims(bodies["oracle"]), "prior": dims(prior.body),
                                       "reference": dims(est.reference)}
                        log(f"  {build:16s} {est.message} ({est.seconds:.1f} s)")
                    else:
                        body = bodies[body_name]
                    t0 = time.perf_counter()
                    refined = model.refine_from_truth(data["poses"], data["observations"], body)
                    row["refine"] = summary(per_frame_errors(refined, gt))
                    row["refine"]["per_joint_mm"] = [round(float(v), 1) for v in np.linalg.norm(refined - gt, axis=-1).mean(axis=0)]
                    row["refine_seconds"] = time.perf_counter() - t0
                    if not args.no_track:
                        t0 = time.perf_counter()
                        row["track"] = summary(per_frame_errors(model.track(prior, data["observations"], body, args.threads)[0], gt))
                        row["track_seconds"] = time.perf_counter() - t0
                    key = tuple(row[k] for k in ("motion", "build", "model", "body"))
                    results["rows"] = [r for r in results["rows"] if tuple(r[k] for k in ("motion", "build", "model", "body")) != key]
                    results["rows"].append(row)
                    tr = row.get("track", {})
                    log(f"  {build:16s} {model_name:9s} {body_name:8s} refine {row['refine']['mpjpe_mm']:6.1f} mm "
                        f"(worst {row['refine']['worst_frame_mm']:5.1f})  track {tr.get('mpjpe_mm', float('nan')):6.1f} mm "
                        f"(worst {tr.get('worst_frame_mm', float('nan')):5.1f}, >100: {tr.get('frames_over_100mm', '-')})")
                    json_path.write_text(json.dumps(results, indent=1))
    write_report(results, out / f"{args.tag}.md")
    log(f"wrote {json_path} and {out / (args.tag + '.md')}")


def write_report(results, path):
    lines = [f"# Body shape bench (issue 11): `python bench/bench_shape.py`, {results['frames']} frames per take at 60 Hz", "",
             f"Sequences: the test actor's take resized to each build and rendered by the synth renderer ({results.get('cameras', 7)} x 640 x 480, "
             "hull from the true silhouettes); the prior trained on another actor. MPJPE in mm; worst = the worst "
             "frame's mean joint error; >100 = frames whose mean error exceeds 100 mm.", ""]
    for m, s in results["splits"].items():
        lines.append(f"- **{m}**: test {s['test']} (held out), prior trained on {', '.join(s['train'])}")
    lines += ["", "| motion | build | model | body | refine from truth | worst | tracker | worst | >100 |",
              "|---|---|---|---|---|---|---|---|---|"]
    order = {k: i for i, k in enumerate(["walking", "jogging", "boxing"])}
    rows = sorted(results["rows"], key=lambda r: (order.get(r["motion"], 9), r["build"] != "default", r["build"], r["model"], r["body"]))
    for r in rows:
        t = r.get("track")
        tr = (f"{t['mpjpe_mm']:.1f} | {t['worst_frame_mm']:.1f} | {t['frames_over_100mm']}" if t else "- | - | -")
        lines.append(f"| {r['motion']} | {r['build']} | {r['model']} | {r['body']} | {r['refine']['mpjpe_mm']:.1f} | "
                     f"{r['refine']['worst_frame_mm']:.1f} | {tr} |")
    # Per motion, per model and body, over the builds.
    lines += ["", "## Per motion: mean over the builds (min-max)", "",
              "| motion | model | body | builds | refine from truth | tracker | worst frame | frames > 100 mm |",
              "|---|---|---|---|---|---|---|---|"]
    per = {}
    for r in rows:
        per.setdefault((order.get(r["motion"], 9), r["motion"], r["model"], r["body"]), []).append(r)
    for (_, motion, model, body), rs in sorted(per.items()):
        ref = np.array([r["refine"]["mpjpe_mm"] for r in rs])
        tr = [r["track"] for r in rs if "track" in r]
        trm = np.array([t["mpjpe_mm"] for t in tr]) if tr else np.array([np.nan])
        lines.append(f"| {motion} | {model} | {body} | {len(rs)} | {ref.mean():.1f} ({ref.min():.1f}-{ref.max():.1f}) | "
                     f"{np.nanmean(trm):.1f} ({np.nanmin(trm):.1f}-{np.nanmax(trm):.1f}) | "
                     f"{max((t['worst_frame_mm'] for t in tr), default=float('nan')):.0f} | "
                     f"{sum(t['frames_over_100mm'] for t in tr)} |")
    # Over every build and motion, per model and body.
    lines += ["", "## Summary over builds and motions", "",
              "| model | body | takes | refine MPJPE mean (max) | tracker MPJPE mean (max) | worst frame | frames > 100 mm |",
              "|---|---|---|---|---|---|---|"]
    groups = {}
    for r in rows:
        groups.setdefault((r["model"], r["body"]), []).append(r)
    for (model, body), rs in sorted(groups.items()):
        ref = np.array([r["refine"]["mpjpe_mm"] for r in rs])
        tr = [r["track"] for r in rs if "track" in r]
        trm = np.array([t["mpjpe_mm"] for t in tr]) if tr else np.array([np.nan])
        worst = max((t["worst_frame_mm"] for t in tr), default=float("nan"))
        over = sum(t["frames_over_100mm"] for t in tr)
        lines.append(f"| {model} | {body} | {len(rs)} | {ref.mean():.1f} ({ref.max():.1f}) | {np.nanmean(trm):.1f} "
                     f"({np.nanmax(trm):.1f}) | {worst:.1f} | {over} |")
    # Which joints carry the error: refinement from the truth, per joint, mean over the builds.
    from hybridtrack.body import JOINT_NAMES

    pj = {}
    for r in rows:
        if "per_joint_mm" in r["refine"]:
            pj.setdefault((order.get(r["motion"], 9), r["motion"], r["model"], r["body"]), []).append(r["refine"]["per_joint_mm"])
    if pj:
        lines += ["", "## Refinement from the truth, per joint (mm, mean over the builds)", "",
                  "| motion | model | body | builds | " + " | ".join(JOINT_NAMES) + " |",
                  "|---|---|---|---|" + "---|" * len(JOINT_NAMES)]
        for (_, motion, model, body), v in sorted(pj.items()):
            m = np.mean(v, axis=0)
            lines.append(f"| {motion} | {model} | {body} | {len(v)} | " + " | ".join(f"{x:.0f}" for x in m) + " |")
    est = [r for r in rows if "dims" in r]
    if est:
        keys = ["thigh", "shank", "upper_arm", "forearm", "torso", "head", "shoulder_forward", "shoulder_height",
                "hip_width", "hip_forward", "hip_height"]
        lines += ["", "## The estimate's skeleton against the true one: estimated - true (mm)", "",
                  "| motion | build | body | " + " | ".join(keys) + " |", "|---|---|---|" + "---|" * len(keys)]
        for r in est:
            d = r["dims"]
            if "thigh" not in d["true"]:
                continue
            lines.append(f"| {r['motion']} | {r['build']} | {r['body']} | "
                         + " | ".join(f"{d['estimated'][k] - d['true'][k]:+.0f}" for k in keys) + " |")
        lines.append(f"| | | prior (training skeleton), walking default | "
                     + " | ".join(f"{est[0]['dims']['prior'][k] - est[0]['dims']['true'][k]:+.0f}" if "thigh" in est[0]["dims"]["true"] else "-" for k in keys) + " |")
        lines += ["", "## Estimated dimensions against the true skeleton's (mm)", "",
                  "| motion | build | accepted | stature est / true / prior | legs est / true / prior | "
                  "torso est / true / prior | shoulder width est / true / prior | limb radius est / prior | s |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for r in est:
            d = r["dims"]

            def trio(k):
                return f"{d['estimated'][k]:.0f} / {d['true'][k]:.0f} / {d['prior'][k]:.0f}"

            lines.append(f"| {r['motion']} | {r['build']} {'' if r['body'] == 'estimated' else '(' + r['body'] + ')'} | {'yes' if r['estimate']['accepted'] else 'no'} | "
                         f"{trio('stature')} | {trio('legs')} | {trio('torso')} | {trio('shoulder_width')} | "
                         f"{d['estimated']['limb_radius']:.0f} / {d['prior']['limb_radius']:.0f} | {r['estimate']['seconds']:.1f} |")
        lines += ["", "(true = the test skeleton's own lengths, `mocap.retarget.estimate_body` of the ground truth; "
                  "its radii are not the renderer's, so limb radii are given against the prior only.)"]
    path.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
