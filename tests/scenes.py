"""Small generated scenes shared by the tests: a motion prior trained on a procedural walk and a
rendered walk, each fixed by its seeds (so every test that uses them is deterministic)."""

from __future__ import annotations

from pathlib import Path


def walk_prior(root: Path, n_train: int, clip_seed: int, n_regions: int, fps: float = 60.0, n_dims: int = 3):
    """A VQPCA prior fitted to ``n_train`` frames of a procedural walk (default body), saved as
    ``root/model.npz``; returns ``(prior, path)``."""
    from hybridtrack.body import BodyDimensions
    from hybridtrack.mocap import procedural
    from hybridtrack.prior import VQPCAPrior

    body = BodyDimensions()
    train = procedural.generate("walk", n_train, fps=fps, seed=clip_seed, body=body)
    prior = VQPCAPrior(n_regions=n_regions, n_dims=n_dims, random_state=0).fit(train.poses)
    prior.body = body
    prior.save(root / "model.npz")
    return prior, root / "model.npz"


def rendered_walk(out: Path, n_frames: int, clip_seed: int, cameras: int, size: tuple[int, int], fps: float = 60.0,
                  **synth):
    """``n_frames`` of a procedural walk rendered to ``out`` by ``cameras`` default cameras of
    ``size``; ``synth``: :class:`hybridtrack.synth.SynthConfig` fields. Returns ``(clip, sequence folder)``."""
    from hybridtrack.body import BodyDimensions
    from hybridtrack.cameras import Rig
    from hybridtrack.mocap import procedural
    from hybridtrack.synth import SynthConfig, render_sequence

    clip = procedural.generate("walk", n_frames, fps=fps, seed=clip_seed, body=BodyDimensions())
    return clip, render_sequence(clip, out, rig=Rig.default(cameras, size), config=SynthConfig(**synth))
