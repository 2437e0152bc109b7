"""The motion prior used at another frame rate than the one it was learnt at.

The prior's HMM transitions ``a_ij`` (:attr:`hybridtrack.prior.VQPCAPrior.transmat_`) are per
step of its training clips (``prior.fps``, e.g. 60 Hz), and the hybrid filter's per-frame
spreads (the subspace step ``subspace_scale * Lambda``, the global dynamics' noise) were set on
60 Hz takes. A take at ``fps`` spans ``k = prior.fps / fps`` prior steps per tracked frame (4 at
15 Hz): one tracked frame's region move is ``A^k``, and a random walk's variance grows ``k``-fold
(its spread ``sqrt(k)``-fold). :func:`adapt_to_rate` applies this to a tracker's settings and
prior; at ``k == 1`` (or when either rate is unknown) it returns them unchanged, so a take at the
prior's rate tracks bit-identically.

What is scaled is chosen by :attr:`hybridtrack.tracker.FilterConfig.rate_adapt` (comma-separated):
``transitions`` (``A^k``), ``spread`` (``subspace_scale * k``, at most ``max_subspace_scale``),
``dynamics`` (the global dynamics' ``translation_sigma`` and ``heading_sigma`` times ``sqrt(k)``),
``stiffness`` (the refinement's pull back to the predicted pose divided by ``k``: a Tikhonov
weight is an inverse variance). The global dynamics' velocity is measured between tracked frames,
so it is already at the take's rate.
"""

from __future__ import annotations

import copy
import dataclasses

import numpy as np

from .errors import InputDataError

#: The parts :func:`adapt_to_rate` can scale.
RATE_PARTS = ("transitions", "spread", "dynamics", "stiffness")
#: ``spread`` never makes a frame's subspace step wider than the region's whole spread Lambda.
MAX_SUBSPACE_SCALE = 1.0


def transitions_at(transmat: np.ndarray, k: float) -> np.ndarray:
    """The transition matrix of ``k`` steps of ``transmat (M, M)`` (row-stochastic): ``A^k`` for
    a whole ``k``; for a fractional one the linear blend of ``A^floor(k)`` and ``A^ceil(k)``
    (``A^0 = I``: below one step, the chain stays with probability ``1 - k``), which is again
    row-stochastic and equals ``A^k`` at whole ``k``."""
    A = np.asarray(transmat, dtype=np.float64)
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise InputDataError(f"transitions_at: a square matrix expected, got shape {A.shape}")
    if not (np.isfinite(k) and k > 0):
        raise InputDataError(f"transitions_at: the number of steps must be > 0, got {k}")
    lo = int(np.floor(k))
    f = float(k - lo)
    P = np.linalg.matrix_power(A, lo)
    if f > 1e-12:
        P = (1.0 - f) * P + f * (P @ A)
    # Rounding: rows back to sums of exactly 1, no negative zeros.
    P = np.maximum(P, 0.0)
    return P / P.sum(axis=1, keepdims=True)


def steps_per_frame(prior_fps: float | None, fps: float | None) -> float:
    """``prior_fps / fps``: the prior's steps per tracked frame (1 when either is unknown)."""
    if prior_fps is None or fps is None:
        return 1.0
    if not (np.isfinite(prior_fps) and prior_fps > 0 and np.isfinite(fps) and fps > 0):
        raise InputDataError(f"frame rates must be positive numbers, got the prior's {prior_fps} and the take's {fps}")
    return float(prior_fps) / float(fps)


def parse_parts(spec: str) -> tuple[str, ...]:
    """``"transitions,spread"`` -> ``("transitions", "spread")``; ``""`` or ``"off"``: none."""
    parts = tuple(p.strip() for p in str(spec).split(",") if p.strip() and p.strip() != "off")
    bad = [p for p in parts if p not in RATE_PARTS]
    if bad:
        raise InputDataError(f"rate_adapt: unknown part {bad[0]!r}; choose from {', '.join(RATE_PARTS)} (or 'off')")
    return parts


def prior_at_rate(prior, fps: float):
    """A copy of ``prior`` whose transitions are those of one frame at ``fps``
    (:func:`transitions_at` with ``prior.fps / fps`` steps) and whose ``fps`` is ``fps``; the
    regions are shared (not copied). ``prior`` itself when its rate is unknown or equal."""
    k = steps_per_frame(getattr(prior, "fps", None), fps)
    if k == 1.0:
        return prior
    out = copy.copy(prior)
    out.transmat_ = transitions_at(prior.transmat_, k)
    out.fps = float(fps)
    return out


def adapt_to_rate(config, prior):
    """``(config, prior, info)``: the :class:`hybridtrack.tracker.TrackerConfig` ``config`` and
    the prior as one tracked frame at ``config.filter.fps`` needs them (see the module's
    docstring), and ``info`` (``{"steps_per_frame": k, "parts": [...]}``). Unchanged (the same
    objects) when ``k == 1``, no part is asked for, or either rate is unknown."""
    f = config.filter
    parts = parse_parts(f.rate_adapt)
    k = steps_per_frame(getattr(prior, "fps", None), f.fps)
    info = {"steps_per_frame": k, "parts": list(parts) if k != 1.0 else []}
    if k == 1.0 or not parts:
        return config, prior, info
    changes = {}
    if "spread" in parts:
        changes["subspace_scale"] = min(f.subspace_scale * k, max(f.subspace_scale, MAX_SUBSPACE_SCALE))
    if "dynamics" in parts:
        changes["translation_sigma"] = f.translation_sigma * np.sqrt(k)
        changes["heading_sigma"] = f.heading_sigma * np.sqrt(k)
    if changes:
        config = dataclasses.replace(config, filter=dataclasses.replace(f, **changes))
    if "stiffness" in parts and getattr(config.refine, "stiffness", None) is not None:
        config = dataclasses.replace(config, refine=dataclasses.replace(config.refine, stiffness=config.refine.stiffness / k))
    if "transitions" in parts:
        prior = prior_at_rate(prior, f.fps)
    return config, prior, info


__all__ = ["transitions_at", "steps_per_frame", "prior_at_rate", "adapt_to_rate", "parse_parts", "RATE_PARTS"]
