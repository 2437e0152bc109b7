"""Silhouettes + visual hull: time per frame at 7 x 640 x 480, and the number of points.

The scene: the tracker's own cylinder body model (so the true surface is known exactly) walking
across the default rig's volume, its silhouette per camera rasterised exactly (each part's
projection is convex: the filled convex hull of densely sampled surface points), composited onto
a textured background per camera with shading, a cast shadow and sensor noise. Backgrounds are
learned from 20 empty frames. Then the same motion rendered by hybridtrack.synth (its own body
surface, room, shadows, camouflage and clothing holes; ``--synth-noise`` levels) when that module
is present. One run over the frames, no warm-up beyond the first frame. Wall times and CPU times
(``time.process_time``, all threads) are both given: the machine is shared.

    PYTHONPATH=python python bench/bench_hull.py [--frames 30] [--synth-noise default high]
        [--out bench/results/hull.txt]
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from pathlib import Path

import cv2
import numpy as np

from hybridtrack.body import PART_NAMES, BodyDimensions, forward_kinematics, rest_pose, standing_height
from hybridtrack.cameras import Rig
from hybridtrack.geometry import nearest_points
from hybridtrack._reference import hull_crossings_all as _crossings_all, hull_first_intervals as _first_intervals
from hybridtrack.hull import HullConfig, _first_intervals_rust, _prepare, visual_hull
from hybridtrack.silhouettes import BackgroundModel, SilhouetteConfig, iou

from _report import report  # bench/_report.py: this script's folder is first on sys.path

SEED = 7
NOISE = 3.0


def walking_poses(n: int, body: BodyDimensions) -> np.ndarray:
    """A simple walk along +x with swinging arms and legs (radians, mm)."""
    t = np.arange(n) / 60.0
    phase = 2 * np.pi * 1.0 * t
    x = np.tile(rest_pose(standing_height(body)), (n, 1))
    x[:, 0] = -600.0 + 1200.0 * t * 60.0 / max(n - 1, 1)  # 1.2 m across the volume
    x[:, 5] = -np.pi / 2  # face +x
    x[:, 6] = 0.5 * np.sin(phase)  # r_shoulder_rx
    x[:, 9] = 0.4 + 0.2 * np.sin(phase)  # r_elbow_rx
    x[:, 10] = -0.5 * np.sin(phase)  # l_shoulder_rx
    x[:, 13] = 0.4 - 0.2 * np.sin(phase)  # l_elbow_rx
    x[:, 14] = -0.45 * np.sin(phase)  # r_hip_rx
    x[:, 17] = -0.3 * (1 + np.cos(phase))  # r_knee_rx (negative bends)
    x[:, 18] = 0.45 * np.sin(phase)  # l_hip_rx
    x[:, 21] = -0.3 * (1 - np.cos(phase))  # l_knee_rx
    return x


def part_surface_local(body: BodyDimensions, part: int, n_ring=48, n_len=12) -> np.ndarray:
    """Sampled surface points of one cylinder in its local frame (torso elliptic)."""
    L = body.lengths[part]
    rx = body.radii[part]
    ry = body.torso_radius_y if part == 0 else rx
    sign = 1.0 if PART_NAMES[part] in ("torso", "head") else -1.0
    a = np.linspace(0, 2 * np.pi, n_ring, endpoint=False)
    z = np.linspace(0, L, n_len) * sign
    ring = np.stack([rx * np.cos(a), ry * np.sin(a)], axis=1)
    pts = np.concatenate([np.c_[ring, np.full(n_ring, zz)] for zz in z])
    return pts


def true_masks(rig: Rig, transforms: np.ndarray, local_parts) -> dict:
    out = {}
    for cam in rig:
        m = np.zeros((cam.size[1], cam.size[0]), np.uint8)
        for part, loc in enumerate(local_parts):
            T = transforms[part]
            pw = loc @ T[:3, :3].T + T[:3, 3]
            uv = cam.project(pw)
            hull = cv2.convexHull(np.round(uv * 16).astype(np.int32))
            cv2.fillConvexPoly(m, hull, 255, lineType=cv2.LINE_8, shift=4)
        out[cam.name] = m
    return out


def textured_background(rng, w, h) -> np.ndarray:
    base = rng.uniform(40, 200, size=(h // 16 + 1, w // 16 + 1, 3)).astype(np.float32)
    img = cv2.resize(base, (w, h), interpolation=cv2.INTER_CUBIC)
    xx = np.arange(w, dtype=np.float32)[None, :]
    yy = np.arange(h, dtype=np.float32)[:, None]
    img += (20 * np.sin(xx / 9.0) * (np.sin(yy / 31.0) > 0))[..., None]
    img += rng.normal(0, 5, size=img.shape).astype(np.float32)
    return np.clip(img, 0, 255)


def compose(rng, bg: np.ndarray, person: np.ndarray) -> np.ndarray:
    img = bg.copy()
    ys, xs = np.nonzero(person)
    if len(xs):
        sh = np.zeros(person.shape, np.uint8)
        cv2.ellipse(sh, (int(xs.mean()) + 40, int(ys.max())), (max(20, int(np.ptp(xs))), 18), 0, 0, 360, 255, -1)
        img[(sh > 0) & (person == 0)] *= 0.65
        xc = xs.mean()
        shade = 0.55 + 0.45 * np.cos(np.clip((np.arange(person.shape[1]) - xc) / 60.0, -1.5, 1.5)).astype(np.float32)
        cloth = np.array([70, 100, 160], np.float32)[None, None, :] * shade[None, :, None]
        cloth = cloth + rng.normal(0, 8, size=img.shape).astype(np.float32)
        img[person > 0] = cloth[person > 0]
    img += rng.normal(0, NOISE, size=img.shape).astype(np.float32)
    return np.clip(img, 0, 255).astype(np.uint8)


def run_scene(label: str, rig: Rig, backgrounds, frames, truths, distance=None) -> list[str]:
    """Silhouettes + hull over ``frames`` for the default and the full-resolution silhouettes.
    ``distance(f, points)``: distance of hull points to the true surface at frame f (or None)."""
    hull_cfg = HullConfig()
    lines = [f"scene: {label}"]
    for scfg in (SilhouetteConfig(scale=1.0), SilhouetteConfig()):
        model = BackgroundModel(scfg).fit(rig, backgrounds)
        t_sil, t_hull, c_sil, c_hull, n_pts, ious, dists = [], [], [], [], [], [], []
        for f in range(len(frames)):
            t0, c0 = time.perf_counter(), time.process_time()
            masks = model.segment(frames[f])
            t1, c1 = time.perf_counter(), time.process_time()
            hp = visual_hull(masks, rig, hull_cfg)
            t2, c2 = time.perf_counter(), time.process_time()
            t_sil.append(t1 - t0)
            t_hull.append(t2 - t1)
            c_sil.append(c1 - c0)
            c_hull.append(c2 - c1)
            n_pts.append(len(hp))
            ious.extend(iou(masks[n], truths[f][n]) for n in rig.names)
            if distance is not None and len(hp):
                dists.append(distance(f, hp.points))
        ts, th = np.array(t_sil) * 1000, np.array(t_hull) * 1000
        tot = ts + th
        lines += [
            f"  silhouettes {scfg.method} scale={scfg.scale} (refine_boundary={scfg.refine_boundary and scfg.scale < 1}), "
            f"hull points_per_view={hull_cfg.points_per_view}:",
            f"    silhouettes  {ts.mean():6.1f} ms/frame wall (median {np.median(ts):.1f}, max {ts.max():.1f}); CPU {np.mean(c_sil) * 1000:.1f} ms (all threads)",
            f"    hull         {th.mean():6.1f} ms/frame wall (median {np.median(th):.1f}, max {th.max():.1f}); CPU {np.mean(c_hull) * 1000:.1f} ms",
            f"    total        {tot.mean():6.1f} ms/frame wall = {1000 / tot.mean():.1f} frames/s",
            f"    points       {np.mean(n_pts):.0f} per frame (min {min(n_pts)}, max {max(n_pts)}) of {hull_cfg.points_per_view * len(rig)} sampled",
            f"    silhouette IoU vs true masks: mean {np.mean(ious):.4f}, min {np.min(ious):.4f}",
        ]
        if dists:
            d = np.concatenate(dists)
            lines.append(f"    hull point distance to the true body surface: median {np.median(d):.1f} mm, "
                         f"90% {np.percentile(d, 90):.1f} mm, 99% {np.percentile(d, 99):.1f} mm")
    return lines + [""]


def synth_scene(rig: Rig, poses: np.ndarray, body: BodyDimensions, noise: str):
    """The renderer's images of the same motion (hybridtrack.synth), or None if it is missing."""
    try:
        from hybridtrack.mocap.clip import MocapClip
        from hybridtrack.synth import Renderer, SynthConfig, body_scale
    except ImportError:
        return None
    clip = MocapClip.from_poses(poses, body, 60.0)
    r = Renderer(rig, SynthConfig(noise=noise), scale=body_scale(clip.joints))
    bgs = [r.background_frame(b) for b in range(20)]
    backgrounds = {n: [b[n] for b in bgs] for n in rig.names}
    frames, truths = [], []
    for t in range(len(poses)):
        fr = r.render_frame(clip.joints[t], {k: v[t] for k, v in clip.extras.items()}, t)
        frames.append(fr.images)
        truths.append({n: fr.masks[n].astype(np.uint8) * 255 for n in rig.names})
    return backgrounds, frames, truths


def backend_comparison(rig: Rig, truths: list[dict]) -> list[str]:
    """The hull with the Rust kernel (default) and the NumPy path, one run over the frames' true
    masks: the whole visual_hull, and the ray intervals alone (per frame, all 7 source views)."""
    cfg = HullConfig()
    lines = ["hull backends on the true masks, one run over the frames, wall time per frame:"]
    whole = {}
    for backend in ("numpy", "rust"):
        c = HullConfig(backend=backend)
        visual_hull(truths[0], rig, c)  # first call: imports, caches
        t0 = time.perf_counter()
        n = [len(visual_hull(m, rig, c)) for m in truths]
        whole[backend] = (time.perf_counter() - t0) / len(truths) * 1000
        lines.append(f"  visual_hull backend={backend!r}: {whole[backend]:6.2f} ms/frame, {np.mean(n):.0f} points")
    lines.append(f"  ratio numpy / rust: {whole['numpy'] / whole['rust']:.2f}")
    t_np = t_rs = 0.0
    n_rays = 0
    for m in truths:
        views = [v for v in (_prepare(c, i, m[c.name], cfg) for i, c in enumerate(rig)) if v is not None]
        for vi in views:
            others = [vj for vj in views if vj is not vi]
            targets = others + [vj.frame for vj in others if vj.frame is not None]
            d = vi.cam.rays(vi.samples)
            n_rays += len(d)
            t0 = time.perf_counter()
            ray, t, slot, start_inside = _crossings_all(vi.cam.center, d, targets)
            _first_intervals(len(d), ray, t, slot, start_inside, len(views) - 1)
            t1 = time.perf_counter()
            _first_intervals_rust(vi.cam.center, d, targets, len(views) - 1)
            t2 = time.perf_counter()
            t_np += t1 - t0
            t_rs += t2 - t1
    k = len(truths)
    lines += [
        f"  ray intervals alone ({n_rays / k:.0f} rays per frame): numpy (_crossings_all + _first_intervals) "
        f"{t_np / k * 1000:.2f} ms/frame, rust (_core.hull_intervals, 1 thread) {t_rs / k * 1000:.2f} ms/frame, "
        f"ratio {t_np / t_rs:.1f}",
        "",
    ]
    return lines


def serial_part(rig: Rig, truths: list, cfg: HullConfig, repeats: int = 5) -> list[str]:
    """The hull's serial part (every view prepared ahead, as the front end's camera threads do):
    the core's crossings on 1 and 2 threads (HullConfig.threads), interleaved, wall and CPU ms per
    frame (the least of ``repeats``), and whether the points are the same bits."""
    from dataclasses import replace

    from hybridtrack.hull import prepare_view

    prepared = [{n: prepare_view(n, m[n], rig, cfg) for n in rig.names} for m in truths]
    best: dict[int, list[float]] = {1: [np.inf, np.inf], 2: [np.inf, np.inf]}
    pts: dict[int, list] = {}
    for _ in range(repeats):
        for threads in (1, 2):
            c = replace(cfg, threads=threads)
            w0, c0 = time.perf_counter(), time.process_time()
            out = [visual_hull(m, rig, c, prepared=p) for m, p in zip(truths, prepared)]
            w, cpu = (time.perf_counter() - w0) / len(truths) * 1e3, (time.process_time() - c0) / len(truths) * 1e3
            best[threads] = [min(best[threads][0], w), min(best[threads][1], cpu)]
            pts[threads] = out
    same = all(np.array_equal(a.points, b.points) and np.array_equal(a.normals, b.normals) for a, b in zip(pts[1], pts[2]))
    return [f"hull's serial part (views prepared ahead), the least of {repeats} interleaved runs: 1 thread "
            f"{best[1][0]:.2f} ms wall / {best[1][1]:.2f} ms CPU per frame, 2 threads {best[2][0]:.2f} / {best[2][1]:.2f}; "
            f"wall ratio {best[1][0] / best[2][0]:.2f}x; the same points and normals bit for bit: {same}"]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("--synth-noise", nargs="*", default=["default"], help="noise levels of the renderer's scene (none to skip)")
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parent / "results" / "hull.txt")
    args = ap.parse_args(argv)

    rng = np.random.default_rng(SEED)
    rig = Rig.default()
    body = BodyDimensions()
    poses = walking_poses(args.frames, body)
    tf = forward_kinematics(poses, body).transforms
    local = [part_surface_local(body, p) for p in range(len(PART_NAMES))]
    bgs = {c.name: textured_background(rng, *c.size) for c in rig}
    backgrounds = {n: [np.clip(b + rng.normal(0, NOISE, b.shape), 0, 255).astype(np.uint8) for _ in range(20)] for n, b in bgs.items()}
    truths = [true_masks(rig, tf[f], local) for f in range(args.frames)]
    frames = [{n: compose(rng, bgs[n], truths[f][n]) for n in rig.names} for f in range(args.frames)]

    # JPEG decode, for the per-frame budget (not part of silhouettes + hull)
    enc = [cv2.imencode(".jpg", frames[0][n], [cv2.IMWRITE_JPEG_QUALITY, 92])[1] for n in rig.names]
    t0 = time.perf_counter()
    for _ in range(5):
        for e in enc:
            cv2.imdecode(e, cv2.IMREAD_COLOR)
    t_decode = (time.perf_counter() - t0) / 5

    lines = [
        "bench_hull: silhouettes + visual hull per frame, 7 cameras x 640x480 (Rig.default)",
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, OpenCV {cv2.__version__} "
        f"(threads {cv2.getNumThreads()}), numpy {np.__version__}; {args.frames} frames of a walking cylinder body, seed {SEED}",
        f"load average before the run: {os.getloadavg()[0]:.2f} (the machine is shared: other jobs inflate the times)",
        f"(for reference: decoding 7 JPEGs (q92) takes {t_decode * 1000:.1f} ms per frame)",
        "",
    ]
    lines += run_scene("own composite (textured background, shaded cylinder body, cast shadow, noise 3)", rig,
                       backgrounds, frames, truths,
                       lambda f, pts: np.abs(nearest_points(poses[f], pts, body).distance))
    for noise in args.synth_noise:
        scene = synth_scene(rig, poses, body, noise)
        if scene is None:
            lines += ["scene: hybridtrack.synth not available, skipped", ""]
            break
        lines += run_scene(f"hybridtrack.synth renderer, noise {noise!r} (same motion; its body is not the cylinder model)",
                           rig, *scene)
    lines += backend_comparison(rig, truths)
    hull_cfg = HullConfig()
    # Profile of the hull on true masks: preparing the views (contours, polygons) vs the rest.
    masks = truths[args.frames // 2]
    t0 = time.process_time()
    for _ in range(5):
        for i, c in enumerate(rig):
            _prepare(c, i, masks[c.name], hull_cfg)
    t_prep = (time.process_time() - t0) / 5 * 1000
    t0 = time.process_time()
    for _ in range(5):
        hp = visual_hull(masks, rig, hull_cfg)
    t_all = (time.process_time() - t0) / 5 * 1000
    lines += [
        f"hull profile on true masks, CPU time ({len(hp)} points): {t_all:.1f} ms in all, of which each view's part "
        f"(prepare_view: contours, polygons, rays, normals; a front end's camera threads) {t_prep:.1f} ms, "
        f"the serial rest (intervals, points, outliers) {t_all - t_prep:.1f} ms",
    ]
    lines += serial_part(rig, truths, hull_cfg)
    for ppv in (100, 200, 500):
        cfg = HullConfig(points_per_view=ppv)
        t0 = time.process_time()
        for _ in range(3):
            hp = visual_hull(masks, rig, cfg)
        lines.append(f"  points_per_view={ppv}: {(time.process_time() - t0) / 3 * 1000:.1f} ms CPU, {len(hp)} points")
    lines.append(f"load average after the run: {os.getloadavg()[0]:.2f}")
    report(lines, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
