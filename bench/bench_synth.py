"""Time the synthetic renderer at the benchmark setting: 7 cameras x 640 x 480, one core.

Prints the set-up time (rays and room textures of every camera), the per-frame time of the
renderer split into rasterising + shading + noise and JPEG encoding + writing, and the end-to-end
``render_sequence`` time per frame (which also writes the background frames and the
calibration). Run from the repository root:

    PYTHONPATH=python python bench/bench_synth.py [--frames 60] [--noise default] [--out bench/results/synth.txt]
    PYTHONPATH=python python bench/bench_synth.py --iou [--out bench/results/synth_iou.txt]

``--iou`` instead measures how hard each noise level is to segment: the IoU of the default
``hybridtrack.silhouettes.BackgroundModel`` silhouettes (fitted on 20 JPEG background frames)
against the renderer's true masks, on every 12th frame, per camera.

The motion is the procedural walk when ``hybridtrack.mocap.procedural`` is available, else a
sine walk made with ``MocapClip.from_poses``.
"""

from __future__ import annotations

import os

# One core: keep BLAS / OpenMP from spreading the small matrix products over threads.
for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")

import argparse  # noqa: E402
import platform  # noqa: E402
import shutil  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from hybridtrack.body import DOF_INDEX, N_DOF, BodyDimensions  # noqa: E402
from hybridtrack.cameras import Rig  # noqa: E402
from hybridtrack.mocap import MocapClip  # noqa: E402
from hybridtrack.synth import Renderer, SynthConfig, body_scale, center_clip, render_sequence  # noqa: E402

from _report import report  # bench/_report.py: this script's folder is first on sys.path


def sine_walk(n: int, fps: float = 60.0) -> MocapClip:
    t = np.arange(n) / fps
    ph = 2 * np.pi * t
    P = np.zeros((n, N_DOF))
    P[:, 1] = 1300.0 * t
    P[:, 2] = 950.0 + 10.0 * np.cos(2 * ph)
    sw = np.sin(ph)
    for side, sgn in (("r", 1.0), ("l", -1.0)):
        P[:, DOF_INDEX[f"{side}_hip_rx"]] = 0.45 * sgn * sw
        P[:, DOF_INDEX[f"{side}_knee_rx"]] = -0.6 * np.maximum(0.0, -sgn * np.sin(ph + 0.6))
        P[:, DOF_INDEX[f"{side}_shoulder_rx"]] = -0.35 * sgn * sw
        P[:, DOF_INDEX[f"{side}_elbow_rx"]] = 0.3 + 0.2 * np.maximum(0.0, -sgn * sw)
    return MocapClip.from_poses(P, BodyDimensions(), fps, name="sine-walk")


def motion(n: int) -> MocapClip:
    try:
        from hybridtrack.mocap.procedural import generate
    except ImportError:
        return sine_walk(n)
    return generate("walk", n, fps=60.0, seed=0)


def _jpeg(im: np.ndarray, quality: int) -> np.ndarray:
    return cv2.imdecode(cv2.imencode(".jpg", im, [cv2.IMWRITE_JPEG_QUALITY, quality])[1], cv2.IMREAD_COLOR)


def segmentation_iou(clip: MocapClip, rig: Rig) -> list[str]:
    """IoU of the default silhouettes against the true masks, per noise level and camera."""
    from hybridtrack.silhouettes import BackgroundModel, iou
    from hybridtrack.synth import NOISE_LEVELS

    lines = []
    for level in NOISE_LEVELS:
        config = SynthConfig(noise=level, seed=0)
        r = Renderer(rig, config, scale=body_scale(clip.joints))
        backgrounds = {n: [] for n in rig.names}
        for b in range(20):
            for n, im in r.background_frame(b).items():
                backgrounds[n].append(_jpeg(im, config.jpeg_quality))
        model = BackgroundModel().fit(rig, backgrounds)
        per_cam = {n: [] for n in rig.names}
        for t in range(0, clip.n_frames, 12):
            f = r.render_frame(clip.joints[t], {k: v[t] for k, v in clip.extras.items()}, t)
            seg = model.segment({n: _jpeg(im, config.jpeg_quality) for n, im in f.images.items()})
            for n in rig.names:
                per_cam[n].append(iou(seg[n], f.masks[n]))
        allv = np.concatenate([np.array(v) for v in per_cam.values()])
        lines.append(f"noise={level:8s} IoU mean {allv.mean():.3f}, min {allv.min():.3f}; per camera "
                     + " ".join(f"{n} {np.mean(v):.3f}" for n, v in per_cam.items()))
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--noise", default="default")
    ap.add_argument("--iou", action="store_true", help="measure segmentation IoU per noise level instead of time")
    ap.add_argument("--out", type=Path, default=None, help="also write the figures to this file")
    args = ap.parse_args()

    clip, _ = center_clip(motion(args.frames))
    config = SynthConfig(noise=args.noise, seed=0, n_background=20)
    rig = Rig.default(n_cameras=7, size=(640, 480))
    if args.iou:
        lines = [f"bench_synth --iou: {clip.name}, frames 0..{clip.n_frames - 1} step 12, 7 x 640 x 480, "
                 "default SilhouetteConfig (MOG2), JPEG round trip"] + segmentation_iou(clip, rig)
        report(lines, args.out)
        return
    lines = [f"bench_synth: {clip.name}, {clip.n_frames} frames, 7 x 640 x 480, noise={args.noise}, "
             f"python {platform.python_version()}, numpy {np.__version__}, opencv {cv2.__version__}, "
             f"cpu {platform.processor() or platform.machine()}, threads=1, "
             f"load average at start {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores"]

    t0 = time.perf_counter()
    renderer = Renderer(rig, config, scale=body_scale(clip.joints))
    setup = time.perf_counter() - t0

    render_s, encode_s, pixels = [], [], []
    cpu0 = time.process_time()
    for t in range(clip.n_frames):
        t1 = time.perf_counter()
        frame = renderer.render_frame(clip.joints[t], {k: v[t] for k, v in clip.extras.items()}, t)
        t2 = time.perf_counter()
        for im in frame.images.values():
            cv2.imencode(".jpg", im, [cv2.IMWRITE_JPEG_QUALITY, config.jpeg_quality])
        t3 = time.perf_counter()
        render_s.append(t2 - t1)
        encode_s.append(t3 - t2)
        pixels.append(sum(int(m.sum()) for m in frame.masks.values()) / len(frame.masks))
    cpu_per_frame = (time.process_time() - cpu0) / clip.n_frames
    render_s, encode_s = np.array(render_s), np.array(encode_s)

    tmp = Path(tempfile.mkdtemp(prefix="bench_synth_"))
    try:
        t4 = time.perf_counter()
        render_sequence(clip, tmp / "SEQ", rig=rig, config=config)
        total = time.perf_counter() - t4
        size_mb = sum(p.stat().st_size for p in (tmp / "SEQ").rglob("*") if p.is_file()) / 1e6
    finally:
        shutil.rmtree(tmp)

    lines += [
        f"renderer set-up (rays + room, 7 cameras): {setup:.2f} s",
        f"render per frame (7 views: ray casting, shading, shadow, noise): median {np.median(render_s):.3f} s, "
        f"p90 {np.percentile(render_s, 90):.3f} s, max {render_s.max():.3f} s",
        f"CPU time per frame (render + encode, this process): {cpu_per_frame:.3f} s",
        f"JPEG encoding per frame (7 images, quality {config.jpeg_quality}): median {np.median(encode_s):.3f} s",
        f"person pixels per view: mean {np.mean(pixels):.0f} ({100 * np.mean(pixels) / (640 * 480):.1f}% of the image)",
        f"render_sequence end to end: {total:.1f} s for {clip.n_frames} frames + {config.n_background} background "
        f"frames = {total / clip.n_frames:.3f} s per frame; {size_mb:.1f} MB written",
        f"projected for 3 motions x 300 frames: {3 * 300 * total / clip.n_frames / 60:.1f} min",
    ]
    report(lines, args.out)


if __name__ == "__main__":
    main()
