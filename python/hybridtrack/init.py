"""Finding the person in a frame without ground truth: a global search over position, heading
and the prior's poses, each candidate refined, the best kept.

Why this way: the hull tells where the person stands (its points' centroid) and how tall they
are, but neither the heading nor the articulation; the front/back ambiguity of a cylinder model
is broken only by the joint limits (knees bend backwards, elbows forwards), which the refined fit
respects. So every heading on a circle is tried with every region centre of the motion prior
(the typical poses of the motion), the force/moment refinement pulls each candidate onto its
nearest fit, and the lowest D wins. Several distinct winners seed the particle set, so the
filter can still resolve an ambiguity over the next frames.

Coarse to fine: most candidates are far from any fit, and telling them apart takes neither all
the points nor all the iterations. Given a ``coarse_fn``, every candidate is first refined for
``coarse_iterations`` against every ``coarse_stride``-th point (at least ``coarse_min_points``
of them), and only the ``coarse_keep`` lowest D go on to the full refinement with all the points
(``bench/bench_tracking.py``: the first frame's search costs a quarter of the all-candidates
search, for the same track).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .body import GLOBAL_DOFS, N_DOF, BodyDimensions, JointLimits, standing_height
from .errors import InputDataError


@dataclass(frozen=True)
class InitConfig:
    """``headings``: evenly spaced headings tried; ``poses_per_heading``: prior poses tried at
    each (region centres, most populated first); ``iterations``: refinement iterations per
    candidate; ``ankle_height``: mm from the sole to the ankle, to place the pelvis.
    ``coarse_stride``, ``coarse_iterations``, ``coarse_keep``, ``coarse_min_points``: the coarse
    stage (module docs): every candidate refined for ``coarse_iterations`` against every
    ``coarse_stride``-th point (a smaller stride where that would leave under
    ``coarse_min_points`` points; a hull too small to thin out at all is searched fully), the
    ``coarse_keep`` best refined fully;
    ``coarse_keep = 0`` refines every candidate fully (the search without a coarse stage).
    ``stiffness``: the refinement's stiffness (:class:`hybridtrack.refine.RefineConfig`) in the
    global search (None: the tracker's refinement's, 5 by default); ``limb_stiffness``: the same
    for the hybrid filter's limb search (None: ``stiffness``'s); ``stiffness_coarse_only``: both
    only in the coarse stages, the full refinements at the tracker's (README robustness, item 25)."""

    headings: int = 12
    poses_per_heading: int = 12
    iterations: int = 15
    ankle_height: float = 80.0
    coarse_stride: int = 4
    coarse_iterations: int = 5
    coarse_keep: int = 24
    coarse_min_points: int = 250
    stiffness: float | None = None
    limb_stiffness: float | None = None
    stiffness_coarse_only: bool = False

    def __post_init__(self) -> None:
        for name in ("stiffness", "limb_stiffness"):
            v = getattr(self, name)
            if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating))
                                  or not np.isfinite(v) or v < 0):
                raise InputDataError(f"InitConfig.{name} must be None or a number >= 0, got {v!r}")
        if not isinstance(self.stiffness_coarse_only, (bool, np.bool_)):
            raise InputDataError(f"InitConfig.stiffness_coarse_only must be true or false, got {self.stiffness_coarse_only!r}")
        for name in ("headings", "poses_per_heading", "iterations", "coarse_stride", "coarse_iterations",
                     "coarse_min_points"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise InputDataError(f"InitConfig.{name} must be a whole number >= 1, got {v!r}")
        v = self.coarse_keep
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
            raise InputDataError(f"InitConfig.coarse_keep must be a whole number >= 0, got {v!r}")


def candidate_articulations(prior, n: int) -> np.ndarray:
    """Up to ``n`` articulations ``(k, 25)`` (global entries zero): the prior's region centres,
    the most visited first, or the rest pose if there is no prior."""
    if prior is None:
        return np.zeros((1, N_DOF))
    X = prior.typical_poses(n)
    X[:, list(GLOBAL_DOFS)] = 0.0
    return X


def global_search(points, normals, body: BodyDimensions, limits: JointLimits, prior, refine_fn,
                  config: InitConfig = InitConfig(), around=None, keep: int = 1, coarse_fn=None):
    """Candidates over heading x prior pose at the hull's position, refined by ``refine_fn(poses)
    -> (poses, D)``; returns the ``keep`` best ``(poses (keep, 25), D (keep,))``.

    ``around``: a previous estimate whose position is tried too (re-initialisation after a lost
    track). ``coarse_fn(poses, points, normals, iterations) -> (poses, D)``: the same refinement
    against other points with another iteration budget, for the coarse stage (module docs);
    without it every candidate is refined fully."""
    points = np.asarray(points)
    centre = np.median(points[:, :2], axis=0)
    floor = np.percentile(points[:, 2], 1.0)
    z = floor + standing_height(body) + config.ankle_height
    positions = [np.array([centre[0], centre[1], z])]
    if around is not None:
        positions.append(np.asarray(around[:3], dtype=np.float64))
    arts = candidate_articulations(prior, config.poses_per_heading)
    headings = np.arange(config.headings) * (2 * np.pi / config.headings)
    cands = []
    for pos in positions:
        for h in headings:
            for a in arts:
                x = a.copy()
                x[:3] = pos
                x[5] = h
                cands.append(x)
    cands = limits.clamp(np.asarray(cands))
    # Every stride-th point, but never fewer than coarse_min_points of them; a hull too small to
    # thin out is searched fully (measured on 3 cameras at 320 x 240: the full search's start).
    stride = max(1, min(config.coarse_stride, len(points) // config.coarse_min_points))
    n_fine = max(config.coarse_keep, keep)
    if coarse_fn is not None and config.coarse_keep > 0 and n_fine < len(cands) and stride > 1:
        # The coarse stage: every candidate on a subsample, the best few go on.
        normals = np.asarray(normals)
        coarse, d_coarse = coarse_fn(cands, points[::stride], normals[::stride], config.coarse_iterations)
        cands = coarse[np.argsort(d_coarse, kind="stable")[:n_fine]]
    refined, d = refine_fn(cands)
    order = np.argsort(d, kind="stable")
    return refined[order[:keep]], d[order[:keep]]


__all__ = ["InitConfig", "candidate_articulations", "global_search"]
