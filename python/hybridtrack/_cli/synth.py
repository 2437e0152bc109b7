"""``hybridtrack synth``: render a motion (a mocap file or a procedural walk/jog/box) into a
synthetic multi-view sequence folder with ground truth."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from ..errors import HybridTrackError, InputDataError
from .common import non_negative_int, parse_frames, parse_size, positive_float, positive_int

PROCEDURAL = ("walk", "jog", "box")
#: Frames of a procedural motion when ``--frames`` is not given.
DEFAULT_PROCEDURAL_FRAMES = 300


def add_parser(subparsers) -> argparse.ArgumentParser:
    from ..synth import NOISE_LEVELS

    p = subparsers.add_parser(
        "synth",
        help="render a motion into a synthetic multi-view sequence with ground truth",
        description=(
            "Render MOTION (a BVH or AMC file, or one of the procedural motions walk, jog, box) as "
            "seen by a HumanEva-like camera rig, into the sequence folder SEQ: calibration, images, "
            "background frames, ground_truth.npz and synth.json."
        ),
    )
    p.add_argument("motion", metavar="MOTION", help="a .bvh or .amc file, or walk | jog | box")
    p.add_argument("--skeleton", metavar="FILE.asf", help="the ASF skeleton of an AMC motion")
    p.add_argument("--out", metavar="SEQ", required=True, help="the sequence folder to write (must be new or empty)")
    p.add_argument("--cameras", type=positive_int, default=7, help="cameras in the default rig (default: 7)")
    p.add_argument("--size", type=parse_size, default=(640, 480), metavar="WxH", help="image size (default: 640x480)")
    p.add_argument("--fps", type=positive_float, default=60.0,
                   help="frame rate of the sequence; the motion is resampled to it (default: 60)")
    p.add_argument("--frames", type=parse_frames, default=None, metavar="A:B",
                   help="frames A..B-1 of the motion at the sequence's rate (default: all; "
                        f"{DEFAULT_PROCEDURAL_FRAMES} for a procedural motion)")
    p.add_argument("--noise", choices=tuple(NOISE_LEVELS), default="default",
                   help="sensor noise and segmentation trouble (default: default)")
    p.add_argument("--seed", type=non_negative_int, default=0, help="seed of the scene, clothing patches and noise (default: 0)")
    p.add_argument("--background-frames", type=int, default=20, metavar="N",
                   help="frames of the empty scene per camera (default: 20)")
    from ..synth.builds import BUILDS

    p.add_argument("--shape", default="default", metavar="NAME|FILE",
                   help="the person's build: one of " + ", ".join(BUILDS) + ", or a JSON build file "
                        "(fields in hybridtrack.synth.builds; default: default)")
    p.add_argument("--masks", action="store_true", help="also write the renderer's true silhouettes to SEQ/masks")
    p.add_argument("--no-center", action="store_true",
                   help="keep the motion where it is (default: centre its path in the capture volume)")
    p.add_argument("--overwrite", action="store_true", help="allow writing into a non-empty SEQ")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    return p


def load_clip(motion: str, skeleton: str | None, fps: float, frames: tuple[int, int | None] | None, seed: int):
    """The clip ``synth`` renders: loaded or generated, resampled to ``fps``, sliced to ``frames``."""
    path = Path(motion)
    if motion in PROCEDURAL and not path.exists():
        if skeleton is not None:
            raise InputDataError(f"--skeleton applies to AMC files, not to the procedural motion {motion!r}")
        try:
            from ..mocap.procedural import generate
        except ModuleNotFoundError as exc:
            if exc.name != "hybridtrack.mocap.procedural":
                raise
            raise HybridTrackError(f"the procedural motion {motion!r} needs hybridtrack.mocap.procedural, "
                                   "which this installation lacks") from None
        stop = DEFAULT_PROCEDURAL_FRAMES if frames is None or frames[1] is None else frames[1]
        clip = generate(motion, stop, fps=fps, seed=seed)
    else:
        if not path.is_file():
            raise InputDataError(f"{motion}: no such motion file (or use one of {', '.join(PROCEDURAL)})")
        if skeleton is not None and not Path(skeleton).is_file():
            raise InputDataError(f"{skeleton}: no such skeleton file")
        try:
            from ..mocap import load_motion
        except ImportError:
            raise HybridTrackError(f"{motion}: reading motion files needs hybridtrack.mocap.load_motion, "
                                   "which this installation lacks") from None
        clip = load_motion(path, skeleton=skeleton).resample(fps)
    if frames is not None:
        a, b = frames
        n = clip.n_frames
        b = n if b is None else b
        if b > n:
            raise InputDataError(f"--frames {a}:{b}: {motion} has only {n} frames at {fps:g} fps")
        clip = clip.slice(a, b)
    return clip


def run(args) -> int:
    from ..synth import SynthConfig, center_clip, render_sequence
    from ..synth.builds import resolve_build

    if args.background_frames < 0:
        raise InputDataError(f"--background-frames must be >= 0, got {args.background_frames}")
    config = SynthConfig(size=args.size, n_cameras=args.cameras, noise=args.noise, seed=args.seed,
                         n_background=args.background_frames, write_masks=args.masks)
    skeleton = args.skeleton
    if skeleton is None and Path(args.motion).suffix.lower() == ".amc" and Path(args.motion).is_file():
        from ..mocap import find_skeleton

        skeleton = str(find_skeleton(args.motion))   # recorded in synth.json, not null
    build = resolve_build(args.shape)
    clip = load_clip(args.motion, skeleton, args.fps, args.frames, args.seed)
    offset = [0.0, 0.0, 0.0]
    if not args.no_center:
        clip, off = center_clip(clip)
        offset = [round(float(v), 3) + 0.0 for v in off]  # + 0.0: no "-0.0" in synth.json
    info = {"motion": args.motion, "skeleton": skeleton, "fps": args.fps,
            "frames": None if args.frames is None else list(args.frames), "offset_mm": offset,
            "shape": args.shape}
    start = time.perf_counter()

    def progress(done: int, total: int) -> None:
        if args.quiet:
            return
        # The same line as track's: done/total, frames/s over the wall clock, the time left.
        elapsed = time.perf_counter() - start
        rate = done / max(elapsed, 1e-9)
        left = int(round((total - done) / max(rate, 1e-9)))
        print(f"\rsynth: frame {done}/{total}, {rate:.1f} frames/s, ETA {left // 60}:{left % 60:02d}  ",
              end="\n" if done == total else "", file=sys.stderr, flush=True)

    out = render_sequence(clip, args.out, config=config, overwrite=args.overwrite, progress=progress,
                          info=info, build=build)
    secs = time.perf_counter() - start
    if not args.quiet:
        print(f"wrote {clip.n_frames} frames x {args.cameras} cameras of {clip.name!r} ({build.name} build) to {out} "
              f"in {secs:.1f} s ({secs / max(clip.n_frames, 1):.2f} s per frame)")
    return 0
