"""Local optimisation of poses by simulated physical forces and moments (paper Section V-B,
Eqs. 32-41), in the Rust core with the GIL released.

Every scene point pulls on its nearest model point with a force ``F = m_F (p - p')``
(Eq. 32, ``m_F = cos(n_p, n_p')``; points beyond the likelihood's truncation, or whose normals
face away from the model's, exert none). Its moment about every joint it acts through (Eq. 33)
is accumulated up the body tree (Eqs. 38-40): the torso's translation and rotation take every
point, a joint the points on its part and its descendants, an elbow or knee only the component
about its X axis. The accumulated forces and moments are the gradient of a weighted least
squares fit; the step normalises them by the Gauss-Newton matrix of the same fit (the paper's
open step sizes rho and lambda of Eqs. 34-35, made scale-free: the same for any number of points
and in any length unit), halves the step when D rises and clamps the pose to the joint limits
(Eq. 41). See ``rust/src/refine/`` (its ``mod.rs``) for the derivation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from . import _core
from ._validate import as_float_array, as_scene, as_threads
from .body import N_DOF, BodyDimensions, JointLimits
from .errors import InputDataError
from .geometry import LikelihoodConfig

_SOLVERS = ("gauss_newton", "jacobi")
_DEFAULTS = _core.RefineConfig()


@dataclass(frozen=True)
class RefineConfig:
    """Parameters of the refinement.

    ``max_iter``: iterations (trial poses, each one nearest-point pass over the S points).
    ``tol``: balance tolerance in mm; stop when the next step would move the correspondences
    by less (root mean square). ``min_improvement``: stop when an accepted step lowers D by less
    than this fraction. ``step``: initial step scale (1 = the full normalised step), halved when D
    rises, at most ``max_halvings`` times in a row. ``damping``: Levenberg-Marquardt damping of
    the normal matrix. ``plane_weight``: blend of the point-to-plane (1) and point-to-point (0)
    Gauss-Newton matrices. ``solver``: ``"gauss_newton"`` (all joints coupled) or ``"jacobi"``
    (each joint normalised by its own block only, the paper's independent per-part update).
    ``stiffness``: a Tikhonov pull of every joint (not the torso) back to the start pose, as
    scene points per thousand at a 100 mm lever arm (0 = off, the paper's refinement; the
    tracker uses 5 so that a limb few points see keeps the sampled pose).
    """

    # The defaults are the Rust core's (rust/src/refine/config.rs), read from it once.
    # min_improvement 1e-4: with hands and heels on the limbs, 3e-4 stops 3 of 10 perturbed
    # starts in a shallow place (13-37 mm off) that 1e-4 gets out of (rust/src/refine tests).
    max_iter: int = _DEFAULTS.max_iter
    tol: float = _DEFAULTS.tol
    min_improvement: float = _DEFAULTS.min_improvement
    step: float = _DEFAULTS.step
    max_halvings: int = _DEFAULTS.max_halvings
    damping: float = _DEFAULTS.damping
    plane_weight: float = _DEFAULTS.plane_weight
    solver: str = _DEFAULTS.solver
    stiffness: float = _DEFAULTS.stiffness

    def __post_init__(self) -> None:
        def whole(name: str, lo: int, hi: int) -> None:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not lo <= v <= hi:
                raise InputDataError(f"RefineConfig.{name} must be a whole number in [{lo}, {hi}], got {v!r}")

        def real(name: str, ok, what: str) -> None:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)) or not math.isfinite(v) or not ok(v):
                raise InputDataError(f"RefineConfig.{name} must be {what}, got {v!r}")

        whole("max_iter", 0, 100_000)
        whole("max_halvings", 0, 60)
        real("tol", lambda v: v >= 0, "a distance >= 0 in mm")
        real("min_improvement", lambda v: v >= 0, ">= 0")
        real("step", lambda v: 0 < v <= 4, "in (0, 4]")
        real("damping", lambda v: v >= 0, ">= 0")
        real("plane_weight", lambda v: 0 <= v <= 1, "in [0, 1]")
        real("stiffness", lambda v: v >= 0, ">= 0")
        if self.solver not in _SOLVERS:
            raise InputDataError(f"RefineConfig.solver must be one of {_SOLVERS}, got {self.solver!r}")

    def _as_core(self) -> _core.RefineConfig:
        """The settings as the Rust core takes them: one typed object, checked there too."""
        return _core.RefineConfig(
            max_iter=int(self.max_iter), tol=float(self.tol), min_improvement=float(self.min_improvement),
            step=float(self.step), max_halvings=int(self.max_halvings), damping=float(self.damping),
            plane_weight=float(self.plane_weight), solver=str(self.solver), stiffness=float(self.stiffness))


class RefineResult(NamedTuple):
    """Refined ``poses (N, 25)`` (or ``(25,)`` for one pose), their ``distance`` D (Eq. 30),
    ``(N,)`` or a float, and the ``iterations (N,)`` (or an int) each used."""

    poses: np.ndarray
    distance: np.ndarray
    iterations: np.ndarray


def _inputs(points, normals, body, limits, config, likelihood):
    body = body if body is not None else BodyDimensions()
    limits = limits if limits is not None else JointLimits()
    config = config if config is not None else RefineConfig()
    likelihood = likelihood if likelihood is not None else LikelihoodConfig()
    if not isinstance(body, BodyDimensions):
        raise InputDataError(f"body: expected BodyDimensions, got {type(body).__name__}")
    if not isinstance(limits, JointLimits):
        raise InputDataError(f"limits: expected JointLimits, got {type(limits).__name__}")
    if not isinstance(config, RefineConfig):
        raise InputDataError(f"config: expected RefineConfig, got {type(config).__name__}")
    if not isinstance(likelihood, LikelihoodConfig):
        raise InputDataError(f"likelihood: expected LikelihoodConfig, got {type(likelihood).__name__}")
    if normals is None:
        raise InputDataError("normals: the refinement needs the scene's normals (S, 3), got None")
    pts, nrm = as_scene(points, normals)
    return (body.to_array(), pts, nrm, limits.lower_array, limits.upper_array, likelihood._as_core(),
            config._as_core())


def refine(poses, points, normals, body: BodyDimensions | None = None, limits: JointLimits | None = None,
           config: RefineConfig | None = None, likelihood: LikelihoodConfig | None = None,
           threads: int = 0) -> RefineResult:
    """Refine ``poses: (25,)`` or ``(N, 25)`` against scene ``points, normals: (S, 3)``.

    Each pose is first clamped to ``limits``; D of the returned pose is never above D of that
    start, and every returned pose lies within the limits. Runs in parallel over the poses on
    ``threads`` workers (0 = one per core) with identical results for any thread count.
    """
    p = np.asarray(poses)
    single = p.ndim == 1
    x = as_float_array(p.reshape(1, -1) if single else p, "poses", (-1, N_DOF))
    args = _inputs(points, normals, body, limits, config, likelihood)
    out, d, it = _core.refine_poses(x, *args, as_threads(threads))
    if single:
        return RefineResult(out[0], float(d[0]), int(it[0]))
    return RefineResult(out, d, it)


def refine_step(pose, points, normals, body: BodyDimensions | None = None, limits: JointLimits | None = None,
                config: RefineConfig | None = None, likelihood: LikelihoodConfig | None = None) -> np.ndarray:
    """One iteration of ``pose: (25,)`` at the initial step scale ``config.step``, without the
    line search: the (clamped) pose moved by one normalised force/moment step and clamped
    again. Mostly for tests and diagnostics; :func:`refine` is the one to use."""
    x = as_float_array(pose, "pose", (N_DOF,))
    return _core.refine_step(x, *_inputs(points, normals, body, limits, config, likelihood))


__all__ = ["RefineConfig", "RefineResult", "refine", "refine_step"]
