"""The tracking model, separate from the filter (after the ``particles`` library): the body and
its limits, the motion prior, the likelihood, the refinement and the global dynamics. It knows
poses and observations, nothing of frames, files or resampling.

Global position and heading: the prior is learnt from a few seconds of mocap and covers the
articulation, not every place or direction a person may stand or face, so those four entries
(x, y, z, heading) get their own dynamics (:class:`GlobalDynamics`): a constant-velocity
prediction from the last two estimates plus Gaussian noise. The velocity makes a 3 m/s jog a
prediction rather than a jump, and the noise covers accelerations; the refinement corrects the
rest.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .body import GLOBAL_DOFS, BodyDimensions, JointLimits
from .frames import Observation
from .geometry import LikelihoodConfig, distance_term
from .refine import refine


@dataclass(frozen=True)
class DynamicsConfig:
    """``translation_sigma`` (mm) and ``heading_sigma`` (rad): per-frame noise of the global
    dynamics, added to a constant-velocity prediction; ``velocity_damping`` in [0, 1] scales the
    velocity."""

    translation_sigma: float = 15.0
    heading_sigma: float = 0.04
    velocity_damping: float = 0.8


class GlobalDynamics:
    """Constant-velocity prediction of x, y, z and heading from the last two estimates, plus
    noise."""

    def __init__(self, config: DynamicsConfig = DynamicsConfig()):
        self.config = config

    def predict(self, X: np.ndarray, history: list[np.ndarray], rng: np.random.Generator,
                noise: bool = True) -> np.ndarray:
        """``X (N, 25)`` moved by the damped velocity of ``history`` (the last two estimates)
        plus, with ``noise``, Gaussian noise of the configured sigmas (without it, the same
        random numbers are drawn with sigma zero, so the stream does not depend on it)."""
        c = self.config
        sigma_t, sigma_h = (c.translation_sigma, c.heading_sigma) if noise else (0.0, 0.0)
        X = X.copy()
        if len(history) >= 2:
            v = history[-1][list(GLOBAL_DOFS)] - history[-2][list(GLOBAL_DOFS)]
            # The heading's change wrapped to (-pi, pi]: 361 -> 3 degrees is a turn of 2, not -358
            # (damped, the latter would turn the body 73 degrees).
            v[3] = -((-v[3] + np.pi) % (2 * np.pi) - np.pi)
            X[:, list(GLOBAL_DOFS)] += c.velocity_damping * v
        X[:, :3] += rng.normal(0.0, sigma_t, (len(X), 3))
        X[:, 5] += rng.normal(0.0, sigma_h, len(X))
        return X


class TrackingModel:
    """The kernels every proposal shares. ``prior``: a fitted
    :class:`hybridtrack.prior.VQPCAPrior` or ``None``; ``refine_config``: a
    :class:`hybridtrack.refine.RefineConfig` (``None`` for methods that never refine)."""

    def __init__(self, body: BodyDimensions, limits: JointLimits, prior=None, likelihood: LikelihoodConfig = LikelihoodConfig(),
                 refine_config=None, dynamics: GlobalDynamics | None = None, threads: int = 0):
        self.body, self.limits, self.prior = body, limits, prior
        self.likelihood, self.refine_config, self.threads = likelihood, refine_config, threads
        self.dynamics = dynamics or GlobalDynamics()

    def refine(self, poses: np.ndarray, obs: Observation, iterations: int | None = None):
        """Force/moment refinement (Eqs. 32-41) of ``poses (N, 25)``: ``(poses (N, 25), D (N,))``."""
        cfg = self.refine_config
        if iterations is not None:
            cfg = dataclasses.replace(cfg, max_iter=iterations)
        r = refine(poses, obs.points, obs.normals, body=self.body, limits=self.limits, config=cfg,
                   likelihood=self.likelihood, threads=self.threads)
        return r.poses, r.distance

    def distance(self, poses: np.ndarray, obs: Observation) -> np.ndarray:
        """D (Eq. 30) of ``poses (N, 25)`` against the observation: ``(N,)``."""
        return np.atleast_1d(distance_term(poses, obs.points, obs.normals, body=self.body,
                                           config=self.likelihood, threads=self.threads))

    def log_likelihood(self, d: np.ndarray) -> np.ndarray:
        """``log p(I | x)`` up to a constant from D ``(N,)``."""
        # Eq. 29: p(I | x) ~ exp(-D / sigma^2)
        return -d / self.likelihood.sigma**2

    def assign(self, poses: np.ndarray) -> np.ndarray:
        """The prior's region of each pose ``(N,)`` (all zero without a prior)."""
        if self.prior is None:
            return np.zeros(len(poses), dtype=int)
        return np.asarray(self.prior.assign(poses), dtype=int)


__all__ = ["DynamicsConfig", "GlobalDynamics", "TrackingModel"]
