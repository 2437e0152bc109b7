"""``hybridtrack train``: learn the VQPCA + HMM motion prior from motion files or procedural
motion, and save it (with the training skeleton's body dimensions) for ``track``."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ..errors import InputDataError
from .common import parse_frames, positive_float

#: The rate ``train`` learns at unless ``--fps`` says otherwise (that of ``synth``'s sequences).
DEFAULT_FPS = 60.0


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "train", help="learn the motion prior (VQPCA + HMM) from mocap files or procedural motion",
        description="Learn the VQPCA + HMM motion prior (paper Section IV) from BVH or ASF/AMC files, "
                    "or from procedural motion (walk, jog, box), and save it for `hybridtrack track`.")
    p.add_argument("motion", nargs="+", metavar="MOTION",
                   help="a .bvh or .amc file, or a procedural motion name: walk, jog or box")
    p.add_argument("--skeleton", type=Path, help="the .asf for .amc files (default: the matching .asf beside each)")
    p.add_argument("--out", type=Path, required=True, metavar="MODEL", help="model file to write (.npz)")
    p.add_argument("--regions", type=int, default=20, metavar="M", help="number of regions M (default 20)")
    p.add_argument("--dims", type=int, default=3, metavar="m", help="subspace dimension m (default 3)")
    p.add_argument("--fps", type=positive_float, default=DEFAULT_FPS,
                   help="frame rate the prior is learnt at: every motion file is resampled to it (linear "
                        "interpolation, MocapClip.resample) and procedural motion is generated at it; use the "
                        f"rate of the sequences you will track (default {DEFAULT_FPS:g})")
    p.add_argument("--source-fps", type=float, default=None,
                   help="frame rate of the motion files, for AMC files recorded at another rate than 120 Hz "
                        "(AMC does not store it; BVH does)")
    p.add_argument("--frames", type=parse_frames, default=None, metavar="A:B",
                   help="use frames A..B-1 of each motion (after resampling)")
    p.add_argument("--seed", type=int, default=0, help="random seed for EM and procedural motion")
    p.add_argument("--procedural-frames", type=int, default=200, help="length of procedural motion (default 200)")
    return p


def load_training_clip(spec: str, skeleton: Path | None, fps: float | None, seed: int, n_frames: int,
                       source_fps: float | None = None):
    """A clip for one MOTION argument, resampled to ``fps`` when given (procedural motion is
    generated at ``fps``, 60 when None)."""
    from ..mocap import load_motion
    from ..mocap.procedural import KINDS, generate

    if spec in KINDS:
        clip = generate(spec, n_frames, fps=fps or DEFAULT_FPS, seed=seed)
        clip.source = f"procedural:{spec}:seed={seed}:frames={n_frames}"
        return clip
    path = Path(spec)
    clip = load_motion(path, skeleton=skeleton if path.suffix.lower() == ".amc" else None, fps=source_fps)
    if fps is not None:
        clip = clip.resample(fps)
    return clip


def run(args) -> int:
    from ..prior import VQPCAPrior

    clips = [load_training_clip(m, args.skeleton, args.fps, args.seed, args.procedural_frames, args.source_fps) for m in args.motion]
    if args.frames is not None:
        a, b = args.frames
        clips = [c.slice(a, c.n_frames if b is None else b) for c in clips]
    empty = [c.name for c in clips if c.n_frames == 0]
    if empty:
        raise InputDataError(f"--frames leaves no frames of {', '.join(empty)}")
    X = np.concatenate([c.poses for c in clips])
    lengths = [c.n_frames for c in clips]
    prior = VQPCAPrior(n_regions=args.regions, n_dims=args.dims, random_state=args.seed)
    prior.fit(X, lengths, body=clips[0].body, names=[c.source for c in clips], fps=args.fps)
    prior.save(args.out)
    err = prior.reconstruction_error(X)
    print(f"trained on {X.shape[0]} frames from {len(clips)} motion(s) at {args.fps:g} fps; M={args.regions}, m={args.dims}; "
          f"EM {prior.monitor_.n_iter} iterations ({'converged' if prior.monitor_.converged else 'not converged'}); "
          f"average reconstruction error {err:.3g} rad^2 (RMS {np.degrees(np.sqrt(err / len(prior.dofs_))):.2f} deg "
          f"per entry); wrote {args.out}")
    if len(clips) > 1:
        print("body dimensions are those of the first motion's skeleton")
    return 0
