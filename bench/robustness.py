"""Robustness bench (issue 12): hybrid against refinement alone where refinement fails.

    python bench/robustness.py [--quick] [--seeds 3] [--pf-seeds 1] [--motions ...] [--conditions ...]
                               [--methods ...] [--work bench/work/robustness] [--out bench/results]

Real motion capture from ../shared/data/mocap (walking, jogging, the karate kata's punches and
its kicks: wrists and ankles at 6-7 m/s), rendered by ``hybridtrack.synth`` (its true masks;
a 7-camera studio, 640 x 480, 60 Hz), then seen under the conditions users meet:

* frame rate 60 / 30 / 15 Hz (every 2nd / 4th frame of the 60 Hz render: the same motion, larger
  steps between frames), and 15 Hz on 4 and on 3 cameras (every 4th frame of those conditions);
  every method is told the condition's rate (``FilterConfig.fps``, as ``track`` tells it the
  sequence's), and the prior its training rate (60 Hz: :mod:`hybridtrack.rate`);
* 7 / 4 / 3 cameras (a subset of the same rig, spread around it);
* damaged silhouettes: 10 % and 25 % of the masks with a hole or a blob (a disc of 4-8 % of the
  silhouette's height, cut out of it or stuck beside it), and one camera's mask missing in a
  third of the frames (runs of 5 frames);
* a static occluder: a bollard (a vertical cylinder 300 mm wide, 1.1 m tall) 0.7 m in front of
  the person towards two of the cameras, hiding the legs in those views. It is carved from the
  true masks by its projection (where it is nearer to the camera than the person), which is
  what background subtraction gives with a static object that is part of the background; the
  renderer is not changed. Three conditions see the same carved masks: ``occluder`` gives the
  hull the bollard's image masks (what ``SEQ/occluders/<camera>.png`` does; the
  occlusion-aware hull of :mod:`hybridtrack.occlusion`), ``occluder estimated`` masks estimated
  from the take itself as ``track`` does by default when the sequence has no ``occluders/``
  (:func:`hybridtrack.occlusion.estimate_occluders` on the frames
  :func:`hybridtrack.occlusion.occluders_for` picks), ``occluder unmasked`` nothing (``track
  --occluders none``: the plain visual hull, which carves the legs away).

Every method is self-initialised. The motion prior is trained on another actor than the test
(held out): walking trains on CMU subject 35 and tests on CMU subject 07; jogging trains on HDM05
actor dg and tests on actor bd; the kata (punches, kicks) trains on the Bandai Namco punching
take and tests on CMU subject 135. The tracker is given the test actor's body dimensions (what
``--body`` does), since the prior's skeleton is another person's.

Affordable on two shared cores: each (motion) is rendered once; every condition's observations
(hull points and normals) are computed once from the masks and cached under ``--work``; then
methods x seeds track the cached observations (``pipeline.track`` takes ``(frame, Observation)``).
Methods: ``hybrid``, ``icp``, ``pf``, ``apf`` and three ablations of hybrid: ``hybrid-uniform``
(the learned transitions a_ij replaced by uniform ones), ``hybrid-diffused`` (no subspace
sampling: the selected particles diffused in the full space, then refined) and
``hybrid-norate`` (the prior's 60 Hz transitions and spreads used per tracked frame whatever
the rate: ``FilterConfig.rate_adapt="off"``, what hybrid did before :mod:`hybridtrack.rate`). Per run: mean joint
error (MPJPE, mm) of the filter's own estimates (no smoothing), worst frame, frames over 100 mm,
lost-track re-initialisations, tracking seconds per frame (wall clock, the first, initialising
frame excluded), CPU seconds per frame (the process's threads, initialisation included: the
fairer figure on a shared machine), the same split into the first (initialising) step's CPU
seconds and the other steps' per frame (hybrid's start-up limb search against its frames), and
the frames where hybrid's gate opened (sampled). Seeds: mean +- sd; icp is
deterministic (one run); pf and apf run ``--pf-seeds`` seeds.

``--mask-choice JSON`` (:class:`hybridtrack.mask_refine.MaskChoiceConfig`'s settings, ``{}``: its
defaults) gives the hybrid methods every frame's masks too (the same masks the condition's hull
was built from: the clean renders are kept under ``--work``), for the choice among the sampled
particles by the masks (on with 3 views or fewer); ``--refine-masks`` sets the tracker's
refinement to the masks (``off`` by default here). ``--init JSON``: InitConfig settings for every
method (the start-up's search; README robustness item 25). ``--seed-start``: the first seed.

Results: bench/results/robustness.md and robustness.json.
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

# motion -> train [(file, skeleton or None, raw frame range or None)], test (file, skeleton, raw range).
# CMU and HDM05 are 120 Hz, Bandai Namco 30 Hz; everything is resampled to 60 Hz.
MOTIONS = {
    "walking": {"train": [("walking/35_01.amc", "walking/35.asf", None)],
                "test": ("walking/07_05.amc", "walking/07.asf", (200, 440))},
    "jogging": {"train": [("jogging/HDM_dg_jogLeftCircle4StepsRstart_%03d_120.amc" % k, "jogging/HDM_dg.asf", None)
                          for k in (8, 9, 10)],
                "test": ("jogging/HDM_bd_jogLeftCircle4StepsRstart_002_120.amc", "jogging/HDM_bd.asf", (0, 240))},
    "punches": {"train": [("boxing/dataset-1_punch_normal_001.bvh", None, None)],
                "test": ("boxing/135_06.amc", "boxing/135.asf", (1560, 1800))},
    "kicks": {"train": [("boxing/dataset-1_punch_normal_001.bvh", None, None)],
              "test": ("boxing/135_06.amc", "boxing/135.asf", (240, 480))},
}
CONDITIONS = ("60Hz", "30Hz", "15Hz", "4 cams", "3 cams", "damaged 10%", "damaged 25%", "camera missing", "occluder",
              "occluder estimated", "occluder unmasked", "15Hz 4 cams", "15Hz 3 cams")
# The occluder conditions: the same carved masks; "occluder" gives the hull the bollard's masks
# (SEQ/occluders/<cam>.png), "occluder estimated" the masks estimated from the take
# (occlusion.estimate_occluders), "occluder unmasked" nothing (the plain visual hull).
OCCLUDER_CONDITIONS = ("occluder", "occluder estimated", "occluder unmasked")
METHODS = ("hybrid", "icp", "pf", "apf", "hybrid-uniform", "hybrid-diffused", "hybrid-norate")
FPS = 60.0
N_CAMERAS = 7
SIZE = (640, 480)
STUDIO = {"radius": (5000.0, 6500.0), "fill": 0.4}  # as bench/table2.py: the jog circles 1.4 m out
SUBSETS = {"4 cams": 4, "3 cams": 3}
STRIDES = {"30Hz": 2, "15Hz": 4, "15Hz 4 cams": 4, "15Hz 3 cams": 4}
# The condition whose hulls a strided condition takes every STRIDES-th frame of.
STRIDE_BASE = {"15Hz 4 cams": "4 cams", "15Hz 3 cams": "3 cams"}
OCCLUDED_CAMERAS = (0, 3)
POLE = {"radius": 150.0, "height": 1100.0, "ahead": 700.0}


def log(*a):
    print(*a, flush=True)


# -- motion -------------------------------------------------------------------------------------
def _load(path, skeleton, frames):
    from hybridtrack.mocap import load_motion
    from hybridtrack.synth import resample_clip

    clip = load_motion(DATA / path, skeleton=None if skeleton is None else DATA / skeleton)
    if frames is not None:
        clip = clip.slice(*frames)
    return resample_clip(clip, FPS)


def _save_clip(path: Path, clip) -> None:
    np.savez(path, joints=clip.joints, poses=clip.poses, fps=clip.fps, name=clip.name,
             body=json.dumps(clip.body.to_dict()), **{f"extra_{k}": v for k, v in clip.extras.items()})


def _read_clip(path: Path):
    from hybridtrack.body import BodyDimensions
    from hybridtrack.mocap import MocapClip

    with np.load(path, allow_pickle=False) as f:
        extras = {k[6:]: f[k] for k in f.files if k.startswith("extra_")}
        return MocapClip(name=str(f["name"]), fps=float(f["fps"]), joints=f["joints"], extras=extras,
                         poses=f["poses"], body=BodyDimensions.from_dict(json.loads(str(f["body"]))))


def clips(motion: str, work: Path):
    """``(train clips, test clip)`` of ``motion``, cached as .npz under ``work`` (retargeting
    the kata takes ~15 s)."""
    from hybridtrack.synth import center_clip

    spec = MOTIONS[motion]
    out = []
    for k, item in enumerate(spec["train"] + [spec["test"]]):
        path = work / f"clip_{motion}_{k}.npz"
        if not path.exists():
            _save_clip(path, _load(*item))
        out.append(_read_clip(path))
    test, _ = center_clip(out[-1])
    return out[:-1], test


def train_prior(train, regions=20, dims=3):
    from hybridtrack.prior import VQPCAPrior

    X = np.concatenate([c.poses for c in train])
    prior = VQPCAPrior(n_regions=regions, n_dims=dims, random_state=0).fit(X, lengths=[c.n_frames for c in train],
                                                                            fps=FPS)
    prior.body = train[0].body
    return prior


def uniform_transitions(prior):
    """A copy of ``prior`` whose transitions a_ij are uniform (the ablation)."""
    import copy

    p = copy.copy(prior)
    M = len(prior.centers_)
    p.transmat_ = np.full((M, M), 1.0 / M)
    return p


# -- damage and occlusion -------------------------------------------------------------------------
def _disc(shape, cx, cy, r):
    h, w = shape
    yy, xx = np.ogrid[:h, :w]
    return (xx - cx) ** 2 + (yy - cy) ** 2 <= r * r


def damage(mask: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A hole cut out of the silhouette or a blob stuck beside it: a disc of 4-8 % of the
    silhouette's height."""
    ys, xs = np.nonzero(mask)
    if len(ys) == 0:
        return mask
    height = ys.max() - ys.min() + 1
    r = rng.uniform(0.04, 0.08) * height
    out = mask.copy()
    if rng.random() < 0.5:
        k = int(rng.integers(len(ys)))
        out &= ~_disc(mask.shape, xs[k], ys[k], r)
    else:
        # A blob whose centre is just outside the silhouette's edge, beside a random pixel of it.
        k = int(rng.integers(len(ys)))
        ang = rng.uniform(0, 2 * np.pi)
        cx, cy = xs[k] + 1.2 * r * np.cos(ang), ys[k] + 1.2 * r * np.sin(ang)
        out |= _disc(mask.shape, cx, cy, r)
    return out


def pole_points(centre_xy) -> np.ndarray:
    """Surface samples ``(K, 3)`` of the bollard standing at ``centre_xy``."""
    ang = np.linspace(0, 2 * np.pi, 48, endpoint=False)
    z = np.linspace(0.0, POLE["height"], 12)
    A, Z = np.meshgrid(ang, z)
    return np.stack([centre_xy[0] + POLE["radius"] * np.cos(A.ravel()), centre_xy[1] + POLE["radius"] * np.sin(A.ravel()),
                     Z.ravel()], axis=1)


def occluder_masks(rig, test, n_frames: int) -> dict:
    """Per occluded camera name: the bollard's image mask (h, w) and its depth, placed 0.7 m in
    front of the person's mean position over the clip's frames towards that camera (fixed for
    the whole clip: the person passes behind it)."""
    import cv2

    mid = test.joints[:n_frames, 0, :2].mean(axis=0)
    out = {}
    for k in OCCLUDED_CAMERAS:
        cam = rig[k]
        d = cam.center[:2] - mid
        d /= np.linalg.norm(d)
        centre = mid + POLE["ahead"] * d
        px = cam.project(pole_points(centre))
        m = np.zeros((cam.size[1], cam.size[0]), np.uint8)
        cv2.fillConvexPoly(m, cv2.convexHull(np.round(px).astype(np.int32)), 1)
        out[cam.name] = (m.astype(bool), float(np.linalg.norm(cam.center - np.r_[centre, POLE["height"] / 2])))
    return out


# -- observations ---------------------------------------------------------------------------------
def _pack(observations) -> dict:
    n = np.array([len(o.points) for o in observations], dtype=np.int64)
    return {"counts": n, "points": np.concatenate([o.points for o in observations]),
            "normals": np.concatenate([o.normals for o in observations])}


def _unpack(f) -> list:
    from hybridtrack.frames import Observation

    idx = np.cumsum(np.r_[0, f["counts"]])
    return [Observation(f["points"][a:b], f["normals"][a:b]) for a, b in zip(idx[:-1], idx[1:])]


def observations(motion: str, test, work: Path, n_frames: int) -> dict:
    """Condition -> list of (60 Hz frame index, Observation): rendered once, every condition's
    hull computed from the same masks, cached under ``work``."""
    from hybridtrack.cameras import Rig
    from hybridtrack.frames import Observation
    from hybridtrack.hull import HullConfig, visual_hull
    from hybridtrack.occlusion import OcclusionConfig, estimate_occluders, occlusion_aware_hull, spread_frames
    from hybridtrack.synth import Renderer, SynthConfig, body_scale

    path = work / f"obs3_{motion}_{n_frames}.npz"
    own = [c for c in CONDITIONS if c not in STRIDES]
    if not path.exists():
        t0 = time.perf_counter()
        rig = Rig.default(N_CAMERAS, SIZE, **STUDIO)
        names = list(rig.names)
        subsets = {c: [names[i] for i in np.round(np.linspace(0, N_CAMERAS, k, endpoint=False)).astype(int)]
                   for c, k in SUBSETS.items()}
        rigs = {c: rig.subset(s) for c, s in subsets.items()}
        hull_cfg = HullConfig(points_per_view=150)  # the tracker's default (tracker._default_hull)
        renderer = Renderer(rig, SynthConfig(noise="none", seed=0), scale=body_scale(test.joints))
        poles = occluder_masks(rig, test, n_frames)
        obs = {c: [] for c in own}
        hidden = []
        carved = []
        clean = []
        for t in range(n_frames):
            masks = renderer.render_frame(test.joints[t], {k: v[t] for k, v in test.extras.items()}, t).masks
            clean.append(masks)
            sets = {"60Hz": masks}
            for c, s in subsets.items():
                sets[c] = {n: masks[n] for n in s}
            for c, p in (("damaged 10%", 0.10), ("damaged 25%", 0.25)):
                rng = np.random.default_rng([7, t, int(100 * p)])
                sets[c] = {n: damage(m, rng) if rng.random() < p else m for n, m in masks.items()}
            # Camera 1's mask missing in runs of 5 frames, a third of the time.
            sets["camera missing"] = {n: m for n, m in masks.items() if not (n == names[0] and (t // 5) % 3 == 1)}
            occ = {}
            for n, m in masks.items():
                if n in poles:
                    pm, depth = poles[n]
                    if depth < float(np.linalg.norm(rig[n].center - test.joints[t, 0])):
                        hidden.append(float((m & pm).sum() / max(m.sum(), 1)))
                        m = m & ~pm
                occ[n] = m
            carved.append(occ)
            for c in own:
                if c in OCCLUDER_CONDITIONS:
                    continue
                h = visual_hull(sets[c], rigs.get(c, rig), hull_cfg)
                obs[c].append(Observation(h.points, h.normals))
        given = {n: pm for n, (pm, _) in poles.items()}
        # The clean 7-camera masks, kept (bit-packed) for the tracker's mask choice (--masks).
        np.savez_compressed(work / f"masks_{motion}_{n_frames}.npz", names=np.array(names),
                            masks=np.packbits(np.stack([[f[n] for n in names] for f in clean]), axis=-1))
        # The carved masks and the bollard's, kept (bit-packed) for studying the occluder estimate.
        np.savez_compressed(work / f"occmasks_{motion}_{n_frames}.npz", names=np.array(names),
                            masks=np.packbits(np.stack([[occ[n] for n in names] for occ in carved]), axis=-1),
                            given=np.packbits(np.stack([given.get(n, np.zeros_like(carved[0][n])) for n in names]), axis=-1))
        t1 = time.process_time()
        # As `track` estimates them when SEQ/occluders/ is absent (occlusion.occluders_for): from
        # at most OcclusionConfig.max_frames frames spread over the take.
        picks = spread_frames(len(carved), OcclusionConfig().max_frames)
        estimated = estimate_occluders([carved[k] for k in picks], rig, hull_cfg)
        est_seconds = time.process_time() - t1
        for c, occluders in (("occluder", given), ("occluder estimated", estimated), ("occluder unmasked", {})):
            for occ in carved:
                h = occlusion_aware_hull(occ, rig, occluders, hull_cfg)
                obs[c].append(Observation(h.points, h.normals))
        arrays = {}
        for c in own:
            for k, v in _pack(obs[c]).items():
                arrays[f"{c}/{k}"] = v
        arrays["occluded_fraction"] = np.array(hidden)
        arrays["occluder_cpu_seconds"] = np.array([est_seconds, len(picks)])
        # How well the estimate found the bollard, per occluded camera: IoU with its true mask.
        arrays["occluder_iou"] = np.array([(given[n] & estimated.get(n, given[n] & False)).sum()
                                           / max((given[n] | estimated.get(n, given[n] & False)).sum(), 1)
                                           for n in given])
        arrays["occluder_false_px"] = np.array(sum(int((m & ~given.get(n, m & False)).sum())
                                                   for n, m in estimated.items()))
        np.savez(path, **arrays)
        log(f"  {motion}: rendered {n_frames} frames x {N_CAMERAS} cameras and built {len(own)} conditions' hulls "
            f"in {time.perf_counter() - t0:.0f} s; the bollard hides {100 * np.mean(hidden):.0f}% of the silhouette "
            f"in the views it stands in; occluders estimated from {len(picks)} frames in {est_seconds:.1f} s CPU (cameras "
            f"{sorted(estimated)}, IoU with the bollard {np.round(arrays['occluder_iou'], 2).tolist()}, "
            f"{int(arrays['occluder_false_px'])} px outside it)")
    with np.load(path) as f:
        base = {c: _unpack({k: f[f"{c}/{k}"] for k in ("counts", "points", "normals")}) for c in own}
    out = {c: list(enumerate(base[c])) for c in own}
    for c, k in STRIDES.items():
        out[c] = [(i, o) for i, o in enumerate(base[STRIDE_BASE.get(c, "60Hz")]) if i % k == 0]
    return out


def condition_masks(motion: str, work: Path, n_frames: int) -> dict:
    """Condition -> per item (as :func:`observations`' lists) the frame's masks ``{camera: (h, w)
    bool}``, the same masks its hull was computed from (the clean renders kept by
    :func:`observations`, damaged, subset or carved as there)."""
    from hybridtrack.cameras import Rig

    with np.load(work / f"masks_{motion}_{n_frames}.npz") as f:
        names, packed = [str(n) for n in f["names"]], f["masks"]
    with np.load(work / f"occmasks_{motion}_{n_frames}.npz") as f:
        occ_packed = f["masks"]
    w = SIZE[0]
    clean = [{n: np.unpackbits(packed[t, i], axis=-1, count=w).astype(bool) for i, n in enumerate(names)}
             for t in range(n_frames)]
    carved = [{n: np.unpackbits(occ_packed[t, i], axis=-1, count=w).astype(bool) for i, n in enumerate(names)}
              for t in range(n_frames)]
    rig = Rig.default(N_CAMERAS, SIZE, **STUDIO)
    out = {"60Hz": clean}
    for c, k in SUBSETS.items():
        s = [names[i] for i in np.round(np.linspace(0, N_CAMERAS, k, endpoint=False)).astype(int)]
        out[c] = [{n: m[n] for n in s} for m in clean]
    for c, p in (("damaged 10%", 0.10), ("damaged 25%", 0.25)):
        out[c] = []
        for t, masks in enumerate(clean):
            rng = np.random.default_rng([7, t, int(100 * p)])
            out[c].append({n: damage(m, rng) if rng.random() < p else m for n, m in masks.items()})
    out["camera missing"] = [{n: m for n, m in masks.items() if not (n == names[0] and (t // 5) % 3 == 1)}
                             for t, masks in enumerate(clean)]
    for c in OCCLUDER_CONDITIONS:
        out[c] = carved
    for c, k in STRIDES.items():
        # As observations(): a strided condition's masks are its base condition's (the camera
        # subset's for "15Hz 3 cams"), every k-th frame.
        out[c] = [m for i, m in enumerate(out[STRIDE_BASE.get(c, "60Hz")]) if i % k == 0]
    return out, rig


def frame_masks_for(masks: list, rig) -> list:
    """The kernel's :class:`hybridtrack.mask_refine.FrameMasks` per item."""
    from hybridtrack.mask_refine import FrameMasks

    return [FrameMasks(rig, {n: m.astype(np.uint8) for n, m in ms.items()}) for ms in masks]


# -- tracking -------------------------------------------------------------------------------------
def make(method: str, prior, body, seed: int, threads: int, overrides: dict | None = None, fps: float = FPS,
         config=None):
    """The tracker of ``method``; ``overrides``: FilterConfig settings for hybrid and its
    ablations (``--hybrid``, to compare variants); ``fps``: the condition's frame rate (every
    method is told it, as ``track`` tells it the sequence's; a ``rate_adapt`` among the overrides
    applies to every method too); ``config``: the hybrid methods' TrackerConfig (the masks'
    settings, ``--mask-choice`` / ``--refine-masks``)."""
    from hybridtrack.api import make_tracker as _make
    from hybridtrack.proposals import DiffusedRefineProposal
    from hybridtrack.tracker import Tracker

    rate = {"fps": fps, **({"rate_adapt": overrides["rate_adapt"]} if overrides and "rate_adapt" in overrides else {})}
    kw = {**(overrides or {}), **rate}

    def make_tracker(prior, method, **k):
        return _make(prior, method, config=config if method == "hybrid" else None, **k)

    if method == "hybrid-uniform":
        return make_tracker(uniform_transitions(prior), "hybrid", threads=threads, seed=seed, body=body, **kw)
    if method == "hybrid-norate":
        # The ablation of hybridtrack.rate: the prior's 60 Hz steps used per tracked frame.
        return make_tracker(prior, "hybrid", threads=threads, seed=seed, body=body, **{**kw, "rate_adapt": "off"})
    if method == "hybrid-diffused":
        tr = make_tracker(prior, "hybrid", threads=threads, seed=seed, body=body, **kw)
        return Tracker(tr.config, prior=prior, body=body, proposal=DiffusedRefineProposal(tr.proposal.config))
    return make_tracker(prior, method, threads=threads, seed=seed, body=body, **(kw if method == "hybrid" else rate))


#: InitConfig overrides for every method (``--init``): the start-up's search, which icp shares.
INIT_OVERRIDES: dict = {}


def with_init(tracker):
    """``tracker`` with :data:`INIT_OVERRIDES` in its InitConfig (the same for every method)."""
    import dataclasses

    if INIT_OVERRIDES:
        tracker.config = dataclasses.replace(tracker.config,
                                             init=dataclasses.replace(tracker.config.init, **INIT_OVERRIDES))
    return tracker


def timed_steps(tracker) -> list[float]:
    """Time every ``tracker.step`` from now on: the returned list gets each step's CPU seconds
    (this process, all its threads). The first step initialises (the global search, and hybrid's
    limb search), so the start-up and the tracking after it can be told apart."""
    step_cpu: list[float] = []
    plain_step = tracker.step

    def timed_step(*a, **k):
        c0 = time.process_time()
        out = plain_step(*a, **k)
        step_cpu.append(time.process_time() - c0)
        return out

    tracker.step = timed_step
    return step_cpu


def run(method, prior, body, items, gt, seed, threads, overrides=None, fps=FPS, config=None, masks=None):
    """One run; ``masks``: per item its :class:`hybridtrack.mask_refine.FrameMasks`, given to the
    hybrid methods (with ``config``'s mask settings)."""
    from hybridtrack.pipeline import track

    hybrid = method.startswith("hybrid")
    tracker = with_init(make(method, prior, body, seed, threads, overrides, fps, config if hybrid else None))
    step_cpu = timed_steps(tracker)
    # The tracker's frame numbers are the items' positions, so that each frame's random numbers
    # depend on (seed, step), whatever the frame rate.
    cpu0 = time.process_time()
    source = (lambda k: masks[k]) if masks is not None and hybrid else None
    result, _ = track([(k, obs) for k, (_, obs) in enumerate(items)], tracker, masks=source)
    # CPU seconds of this process (all its threads) per frame, the initialisation included: on a
    # machine shared with other jobs the wall clock says more about the others than about us.
    cpu = (time.process_time() - cpu0) / len(items)
    frames = np.array([i for i, _ in items])
    # The filter's own estimates (FrameResult.joints), not track()'s smoothed joints: the bench
    # compares filters, and the smoother (which takes these items to be 60 Hz) would blur the
    # 30 / 15 Hz conditions for every method alike.
    joints = np.stack([r.joints for r in result.frames])
    err = np.linalg.norm(joints - gt[frames], axis=2).mean(axis=1)
    secs = result.seconds
    return {"mpjpe": float(err.mean()), "worst": float(err.max()), "over100": int((err > 100).sum()),
            "reinit": int(sum(r.reinitialised for r in result.frames)) - 1,
            "seconds": float(secs[1:].mean() if len(secs) > 1 else secs[0]), "cpu": float(cpu),
            # The first (initialising) step's CPU seconds, and the other steps' per frame.
            "cpu_init": float(step_cpu[0]),
            "cpu_track": float(np.mean(step_cpu[1:]) if len(step_cpu) > 1 else step_cpu[0]),
            # Frames where the gate opened (more than one particle: ESS above 1).
            "sampled": int(sum(bool(r.ess > 1.0 + 1e-9) for r in result.frames[1:])),
            "errors": err.round(1).tolist()}


def summarise(rows):
    out = {}
    for k in ("mpjpe", "worst", "over100", "reinit", "seconds", "cpu", "cpu_init", "cpu_track", "sampled"):
        v = np.array([r.get(k, np.nan) for r in rows], dtype=float)
        out[k] = [float(v.mean()), float(v.std())]
    out["seeds"] = len(rows)
    return out


# -- report ---------------------------------------------------------------------------------------
def targets(res: dict) -> dict:
    """The issue's targets per (motion, condition): where icp's MPJPE > 40 mm or it has frames
    over 100 mm, hybrid's MPJPE <= icp's / 2 and no hybrid frame over 100 mm; elsewhere hybrid
    <= icp + 1 mm; hybrid's time per frame <= 1.5 x icp's."""
    h, i = res["hybrid"], res["icp"]
    hard = i["mpjpe"][0] > 40.0 or i["over100"][0] > 0
    if hard:
        ok = h["mpjpe"][0] <= 0.5 * i["mpjpe"][0] and h["over100"][0] == 0
    else:
        ok = h["mpjpe"][0] <= i["mpjpe"][0] + 1.0
    def ratio(k):
        return float(h.get(k, [np.nan])[0] / max(i.get(k, [np.nan])[0], 1e-9))

    return {"icp_fails": bool(hard), "accuracy_ok": bool(ok), "time_ratio": h["seconds"][0] / max(i["seconds"][0], 1e-9),
            "cpu_ratio": ratio("cpu"), "cpu_track_ratio": ratio("cpu_track"), "cpu_init_ratio": ratio("cpu_init")}


def _cell(s):
    m, sd = s["mpjpe"]
    txt = f"{m:.1f}" + (f" +- {sd:.1f}" if s["seeds"] > 1 else "")
    return f"{txt} ({s['worst'][0]:.0f}/{s['over100'][0]:.0f}/{s['reinit'][0]:.0f})"


def write_report(results: dict, out: Path, tag: str = "robustness") -> None:
    runs = results["runs"]
    methods = [m for m in METHODS if any(m in r for r in runs.values())]
    lines = ["# Robustness bench (issue 12)", "",
             f"From `python bench/robustness.py {results['args']}`; {results['machine']}. Every method "
             "self-initialised; prior held out (another actor, see below). Cells: MPJPE mm mean +- sd over "
             "seeds (worst frame mm / frames over 100 mm / re-initialisations), the latter three averaged "
             "over seeds. `ok`: the issue's accuracy target for hybrid against icp.", "",
             "Held-out splits: " + "; ".join(f"{m}: {t}" for m, t in results["splits"].items()), "",
             "Seeds: " + ", ".join(f"{m} {n}" for m, n in results["seeds"].items()), ""]
    head = ("| motion | condition | " + " | ".join(methods) + " | ok | hybrid/icp wall time | hybrid/icp CPU time "
            "| hybrid/icp CPU, first frame | hybrid/icp CPU, other frames | hybrid frames sampled |")
    lines += [head, "|" + "---|" * (len(methods) + 8)]
    summary = {c: {m: [] for m in methods} for c in CONDITIONS}
    order = {c: i for i, c in enumerate(CONDITIONS)}
    for key, res in sorted(runs.items(), key=lambda kv: (list(MOTIONS).index(kv[0].split("|")[0]),
                                                         order[kv[0].split("|")[1]])):
        motion, cond = key.split("|")
        t = targets(res) if "hybrid" in res and "icp" in res else None
        cells = [(_cell(res[m]) if m in res else "") for m in methods]
        flag = "" if t is None else ("yes" if t["accuracy_ok"] else "**no**") + (" (icp fails)" if t["icp_fails"] else "")
        ratio = " | " * 3 if t is None else (f"{t['time_ratio']:.2f} | {t['cpu_ratio']:.2f} | {t['cpu_init_ratio']:.2f} | "
                                         f"{t['cpu_track_ratio']:.2f}")
        sampled = f"{res['hybrid']['sampled'][0]:.0f} / {len(res['hybrid']['per_seed'][0]['errors']) - 1}" if "hybrid" in res else ""
        lines.append(f"| {motion} | {cond} | " + " | ".join(cells) + f" | {flag} | {ratio} | {sampled} |")
        for m in methods:
            if m in res:
                summary[cond][m].append(res[m])
    lines += ["", "Mean over motions per condition: MPJPE mm (frames over 100 mm, summed), CPU ms per frame (this "
              "process's threads, initialisation included) / CPU ms per frame after the first (initialising) one:", "",
              "| condition | " + " | ".join(methods) + " |", "|" + "---|" * (len(methods) + 1)]
    for c in CONDITIONS:
        if not any(summary[c].values()):
            continue
        cells = []
        for m in methods:
            rows = summary[c][m]
            cells.append("" if not rows else f"{np.mean([r['mpjpe'][0] for r in rows]):.1f} "
                         f"({sum(r['over100'][0] for r in rows):.0f}) {1000 * np.mean([r['cpu'][0] for r in rows]):.0f} ms"
                         + (f" / {1000 * np.mean([r['cpu_track'][0] for r in rows]):.1f} ms"
                            if all("cpu_track" in r for r in rows) else ""))
        lines.append(f"| {c} | " + " | ".join(cells) + " |")
    (out / f"{tag}.md").write_text("\n".join(lines) + "\n")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--seed-start", type=int, default=0, help="the first seed (seeds run from it)")
    ap.add_argument("--pf-seeds", type=int, default=1, help="seeds of pf and apf (slow)")
    ap.add_argument("--frames", type=int, default=60, help="frames at 60 Hz per clip (1 s)")
    ap.add_argument("--motions", default=",".join(MOTIONS))
    ap.add_argument("--conditions", default=",".join(CONDITIONS))
    ap.add_argument("--methods", default=",".join(METHODS))
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--work", default=str(ROOT / "bench" / "work" / "robustness"))
    ap.add_argument("--out", default=str(ROOT / "bench" / "results"))
    ap.add_argument("--tag", default="robustness", help="result file name (robustness.md/.json)")
    ap.add_argument("--hybrid", default="{}", help="FilterConfig overrides (JSON) for hybrid and its ablations")
    ap.add_argument("--init", default="{}", help="InitConfig overrides (JSON) for every method: the "
                    "start-up's search (e.g. its stiffness per stage: stiffness, limb_stiffness, "
                    "stiffness_coarse_only)")
    ap.add_argument("--mask-choice", default="", help="MaskChoiceConfig settings (JSON) for the hybrid methods: "
                    "their sampled frames' estimate chosen by the masks (the masks given to the tracker)")
    ap.add_argument("--refine-masks", default="off", help="MaskRefineConfig.mode for the hybrid methods (the "
                    "estimate refined to the masks every frame), or its settings as JSON (also the settings "
                    "--mask-choice's refinement uses)")
    ap.add_argument("--merge", default="", help="comma-separated result JSONs (runs of other methods) to merge "
                    "into --tag's report, instead of running")
    ap.add_argument("--quick", action="store_true", help="one seed, hybrid and icp: a smoke run")
    args = ap.parse_args(argv)
    if not DATA.exists():
        sys.exit(f"the mocap data is not at {DATA}")
    work, out = Path(args.work), Path(args.out)
    work.mkdir(parents=True, exist_ok=True)
    out.mkdir(parents=True, exist_ok=True)
    if args.merge:
        parts = [json.loads(Path(p).read_text()) for p in args.merge.split(",")]
        merged = {**parts[0], "runs": {}, "seeds": {}, "splits": {}}
        merged["args"] = " + ".join(p["args"] for p in parts)
        for p in parts:
            merged["seeds"].update(p["seeds"])
            merged["splits"].update(p["splits"])
            for k, v in p["runs"].items():
                merged["runs"].setdefault(k, {}).update(v)
        (out / f"{args.tag}.json").write_text(json.dumps(merged, indent=1))
        write_report(merged, out, args.tag)
        return
    if args.quick:
        args.seeds = 1
        if args.methods == ",".join(METHODS):
            args.methods = "hybrid,icp"
    methods = args.methods.split(",")
    overrides = json.loads(args.hybrid)
    INIT_OVERRIDES.update(json.loads(args.init))
    conditions = args.conditions.split(",")
    unknown = [m for m in methods if m not in METHODS] + [c for c in conditions if c not in CONDITIONS]
    if unknown:
        sys.exit(f"unknown methods or conditions: {unknown}")
    seeds = {m: (1 if m == "icp" else args.pf_seeds if m in ("pf", "apf") else args.seeds) for m in methods}
    results = {"args": " ".join(argv if argv is not None else sys.argv[1:]) or "(defaults)",
               "machine": f"{os.cpu_count()} cores shared, {args.threads} threads", "splits": {}, "seeds": seeds,
               "runs": {}}
    config = None
    if args.mask_choice or args.refine_masks != "off":
        from hybridtrack.mask_refine import MaskChoiceConfig, MaskRefineConfig
        from hybridtrack.tracker import TrackerConfig

        config = TrackerConfig(mask_choice=MaskChoiceConfig(**json.loads(args.mask_choice or '{"mode": "off"}')),
                               refine_masks=MaskRefineConfig(**(json.loads(args.refine_masks)
                                                                 if args.refine_masks.startswith("{")
                                                                 else {"mode": args.refine_masks})))
    t_all = time.perf_counter()
    for motion in args.motions.split(","):
        train, test = clips(motion, work)
        prior = train_prior(train)
        spec = MOTIONS[motion]
        results["splits"][motion] = (f"train {', '.join(p for p, _, _ in spec['train'])} "
                                     f"({sum(c.n_frames for c in train)} frames at 60 Hz), test {spec['test'][0]} raw "
                                     f"frames {spec['test'][2][0]}:{spec['test'][2][1]}, first {args.frames} at 60 Hz")
        n = min(args.frames, test.n_frames)
        obs = observations(motion, test, work, n)
        all_masks = condition_masks(motion, work, n) if config is not None else None
        for cond in conditions:
            items = obs[cond]
            fm = None
            if all_masks is not None:
                masks, rig = all_masks
                fm = frame_masks_for(masks[cond], rig)
            res = {}
            for m in methods:
                fps = FPS / STRIDES.get(cond, 1)
                rows = [run(m, prior, test.body, items, test.joints, s, args.threads, overrides, fps, config, fm)
                        for s in range(args.seed_start, args.seed_start + seeds[m])]
                res[m] = {**summarise(rows), "per_seed": rows}
            results["runs"][f"{motion}|{cond}"] = res
            log(f"{motion:8s} {cond:15s} " + "  ".join(f"{m} {res[m]['mpjpe'][0]:.1f}/{res[m]['worst'][0]:.0f}/"
                                                        f"{res[m]['seconds'][0] * 1000:.0f}ms" for m in methods))
            (out / f"{args.tag}.json").write_text(json.dumps(results, indent=1))
    results["seconds"] = time.perf_counter() - t_all
    (out / f"{args.tag}.json").write_text(json.dumps(results, indent=1))
    write_report(results, out, args.tag)
    log(f"done in {results['seconds']:.0f} s -> {out / (args.tag + '.md')}")


if __name__ == "__main__":
    main()
