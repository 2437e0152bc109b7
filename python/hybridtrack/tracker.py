"""The hybrid tracker (paper Section V-A) and its baselines.

Design (after the ``particles`` library): the *model* (motion prior + global dynamics +
likelihood) is separate from the *filter*; :meth:`Tracker.step` advances one frame and returns
that frame's result with its diagnostics; :meth:`Tracker.run` iterates a sequence.

Methods, all with the same likelihood (Eq 29) and the same self-initialisation:

* ``hybrid``: the paper's modified particle filter: selection by weight (step 2), a new region
  from the HMM transitions (3a), projection into that region's subspace (Eq 27), a sample
  ``z ~ N(z_{t-1}, Lambda)`` (3c), reconstruction (Eq 28), force/moment refinement (step 4),
  weighting (step 5). 40 particles by default.
* ``icp``: one particle, refinement only, each frame starting from the last estimate.
* ``pf``: a particle filter in the full 25-D space, Gaussian diffusion, no refinement, 1000
  particles by default.
* ``apf``: an annealed particle filter (Deutscher et al. 2000), layers of re-weighting with a
  sharpening exponent and shrinking diffusion, no refinement.

Global position and heading: the prior is learnt from a few seconds of mocap and covers the
articulation, not every place or direction a person may stand or face, so those four entries
(x, y, z, heading) get their own dynamics: a constant-velocity prediction from the last two
estimates plus Gaussian noise. The velocity makes a 3 m/s jog a prediction rather than a jump,
and the noise covers accelerations; the refinement corrects the rest.

Departure from the paper (one line each, where it happens): one particle of the hybrid filter
continues the last estimate itself (``keep_previous``), so that a good track is never lost to an
unlucky draw; and a lost track (D or the effective sample size collapsing) is re-initialised
by the global search of :mod:`hybridtrack.init`.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator, NamedTuple

import numpy as np

from .body import DOF_NAMES, GLOBAL_DOFS, JOINT_NAMES, N_DOF, BodyDimensions, JointLimits, forward_kinematics
from .errors import InputDataError
from .geometry import LikelihoodConfig, distance_term
from .init import InitConfig, global_search

METHODS = ("hybrid", "icp", "pf", "apf")
DEFAULT_PARTICLES = {"hybrid": 40, "icp": 1, "pf": 1000, "apf": 200}


@dataclass(frozen=True)
class FilterConfig:
    """The filter's settings.

    ``translation_sigma`` (mm) and ``heading_sigma`` (rad): per-frame noise of the global
    dynamics, added to a constant-velocity prediction (``velocity_damping`` in [0, 1] scales the
    velocity). ``subspace_scale`` multiplies Lambda of step 3c. ``keep_residual``: step 3d adds
    the sampled change to the particle (``x_t = x_{t-1} + P (z_t - z_{t-1})``) instead of
    replacing the articulation by its reconstruction from the subspace (Eq 28, ``False``), which
    would throw away, every frame, everything the region's m directions do not hold. ``pf_sigma_*``: diffusion of the
    full-space baseline. ``lost_distance`` (mm^2): a best D above this for ``lost_frames``
    frames in a row, or an effective sample size below ``lost_ess`` of the particles, marks the
    track lost and re-initialises it.
    """

    method: str = "hybrid"
    n_particles: int | None = None
    estimate: str = "map"
    # A quarter of each region's spread per frame: the region's whole Lambda is the spread of the
    # region, not a frame's change. With keep_residual, on real jogging / boxing: RMSE 18.9 / 18.7
    # mm, against 19.9 / 19.0 for the paper's Eq 28 with the whole Lambda.
    subspace_scale: float = 0.25
    keep_residual: bool = True
    translation_sigma: float = 15.0
    heading_sigma: float = 0.04
    velocity_damping: float = 0.8
    keep_previous: bool = True
    pf_sigma_translation: float = 15.0
    pf_sigma_angle: float = 0.06
    apf_layers: int = 5
    apf_alpha: float = 0.5
    lost_distance: float = 600.0
    lost_ess: float = 0.0
    lost_frames: int = 3
    icp_iterations: int = 30

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise InputDataError(f"method must be one of {METHODS}, got {self.method!r}")
        if self.estimate not in ("map", "mean"):
            raise InputDataError(f"estimate must be 'map' or 'mean', got {self.estimate!r}")
        if self.n_particles is not None and self.n_particles < 1:
            raise InputDataError(f"n_particles must be >= 1, got {self.n_particles}")

    @property
    def particles(self) -> int:
        return 1 if self.method == "icp" else (self.n_particles or DEFAULT_PARTICLES[self.method])


def _default_refine():
    from .refine import RefineConfig

    # The tracker's refinement pulls each joint back to its sampled pose (see RefineConfig):
    # the prior's sample is kept where the hull says little (forearms beside the torso).
    return RefineConfig(stiffness=5.0)


def _default_silhouettes():
    from .silhouettes import SilhouetteConfig

    return SilhouetteConfig()


def _default_hull():
    from .hull import HullConfig

    # 150 contour points per view (~900 hull points): on real jogging the joint RMSE is the same
    # as with 300 (20.4 against 20.5 mm) at 60% of the refinement time.
    return HullConfig(points_per_view=150)


@dataclass(frozen=True)
class TrackerConfig:
    """Everything that decides a run, saved with every result so it can be repeated: one typed
    config per subsystem (silhouettes, hull, likelihood, refinement, filter, initialisation)."""

    filter: FilterConfig = field(default_factory=FilterConfig)
    refine: object = field(default_factory=_default_refine)
    likelihood: LikelihoodConfig = field(default_factory=LikelihoodConfig)
    init: InitConfig = field(default_factory=InitConfig)
    silhouettes: object = field(default_factory=_default_silhouettes)
    hull: object = field(default_factory=_default_hull)
    threads: int = 0
    seed: int = 0

    def to_dict(self) -> dict:
        return {k: dataclasses.asdict(v) if dataclasses.is_dataclass(v) else v for k, v in
                ((f.name, getattr(self, f.name)) for f in dataclasses.fields(self))}


class Observation(NamedTuple):
    """One frame's data for the filter: hull ``points (S, 3)`` and unit ``normals (S, 3)``."""

    points: np.ndarray
    normals: np.ndarray


@dataclass
class FrameResult:
    """One frame's estimate and diagnostics."""

    frame: int
    pose: np.ndarray
    joints: np.ndarray
    distance: float
    seconds: float
    n_points: int
    ess: float
    reinitialised: bool = False
    lost: bool = False
    timings: dict = field(default_factory=dict)

    def to_json(self) -> dict:
        return {
            "frame": self.frame, "pose": self.pose.tolist(), "joints": self.joints.tolist(),
            "distance": self.distance, "seconds": self.seconds, "n_points": self.n_points, "ess": self.ess,
            "reinitialised": self.reinitialised, "lost": self.lost, "timings": self.timings,
        }


def systematic_resample(weights: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Systematic resampling: indices into ``weights`` (which sum to 1)."""
    n = len(weights)
    positions = (rng.random() + np.arange(n)) / n
    cum = np.cumsum(weights)
    cum[-1] = 1.0
    return np.searchsorted(cum, positions, side="left")


def normalised_weights(log_w: np.ndarray) -> tuple[np.ndarray, float]:
    """Normalised weights and the effective sample size ``1 / sum(w^2)``."""
    w = np.exp(log_w - np.max(log_w))
    w /= w.sum()
    return w, float(1.0 / np.sum(w**2))


class Tracker:
    """Tracks one person through a sequence.

    ``prior``: a fitted :class:`hybridtrack.prior.VQPCAPrior` (required for ``hybrid``; used by
    every method to initialise). ``body``: dimensions (default: the prior's, else adult defaults).
    """

    def __init__(self, config: TrackerConfig | None = None, prior=None, body: BodyDimensions | None = None,
                 limits: JointLimits | None = None):
        self.config = config or TrackerConfig()
        self.prior = prior
        self.body = body or getattr(prior, "body", None) or BodyDimensions()
        self.limits = limits or JointLimits()
        if self.config.filter.method == "hybrid" and prior is None:
            raise InputDataError("the hybrid method needs a motion prior (train one with 'hybridtrack train')")
        self.reset()

    # -- state -------------------------------------------------------------------------------
    def reset(self) -> None:
        self.particles: np.ndarray | None = None  # (N, 25)
        self.regions: np.ndarray | None = None    # (N,)
        self.log_w: np.ndarray | None = None      # (N,)
        self.history: list[np.ndarray] = []       # the last two estimates
        self._bad_frames = 0
        self._frame = 0

    # -- the kernels -------------------------------------------------------------------------
    def _refine(self, poses: np.ndarray, points, normals, iterations: int | None = None):
        from .refine import refine

        cfg = self.config.refine
        if iterations is not None:
            cfg = dataclasses.replace(cfg, max_iter=iterations)
        r = refine(poses, points, normals, body=self.body, limits=self.limits, config=cfg,
                   likelihood=self.config.likelihood, threads=self.config.threads)
        return r.poses, r.distance

    def _distance(self, poses: np.ndarray, obs: Observation) -> np.ndarray:
        return np.atleast_1d(distance_term(poses, obs.points, obs.normals, body=self.body,
                                           config=self.config.likelihood, threads=self.config.threads))

    def _log_likelihood(self, d: np.ndarray) -> np.ndarray:
        # Eq. 29: p(I | x) ~ exp(-D / sigma^2)
        return -d / self.config.likelihood.sigma**2

    def _assign(self, poses: np.ndarray) -> np.ndarray:
        if self.prior is None:
            return np.zeros(len(poses), dtype=int)
        return np.asarray(self.prior.assign(poses), dtype=int)

    # -- initialisation ----------------------------------------------------------------------
    def initialise(self, obs: Observation, around=None, truth=None) -> np.ndarray:
        """Seed the particles from a global search (or from ``truth``, a ``(25,)`` pose);
        returns D of each particle."""
        n = self.config.filter.particles
        if truth is not None:
            best = self.limits.clamp(np.asarray(truth, dtype=np.float64))[None, :]
            d = self._distance(best, obs)
        else:
            it = self.config.init.iterations
            best, d = global_search(obs.points, obs.normals, self.body, self.limits, self.prior,
                                    lambda X: self._refine(X, obs.points, obs.normals, it),
                                    self.config.init, around=around, keep=min(n, 8))
        reps = int(np.ceil(n / len(best)))
        self.particles = np.repeat(best, reps, axis=0)[:n].copy()
        d = np.repeat(np.asarray(d, dtype=np.float64), reps)[:n].copy()
        self.log_w = self._log_likelihood(d)
        self.regions = self._assign(self.particles)
        self.history = [best[0].copy()]
        return d

    # -- dynamics ------------------------------------------------------------------------------
    def _predict_global(self, X: np.ndarray, rng: np.random.Generator, sigma_t: float, sigma_h: float) -> np.ndarray:
        """Constant-velocity prediction of x, y, z and heading, plus noise."""
        f = self.config.filter
        X = X.copy()
        if len(self.history) >= 2:
            v = self.history[-1][list(GLOBAL_DOFS)] - self.history[-2][list(GLOBAL_DOFS)]
            # The heading's change wrapped to (-pi, pi]: 361 -> 3 degrees is a turn of 2, not -358
            # (damped, the latter would turn the body 73 degrees).
            v[3] = -((-v[3] + np.pi) % (2 * np.pi) - np.pi)
            X[:, list(GLOBAL_DOFS)] += f.velocity_damping * v
        X[:, :3] += rng.normal(0.0, sigma_t, (len(X), 3))
        X[:, 5] += rng.normal(0.0, sigma_h, len(X))
        return X

    def _propagate_hybrid(self, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        prior, f = self.prior, self.config.filter
        w, _ = normalised_weights(self.log_w)
        # Step 2: selection by weight.
        idx = systematic_resample(w, rng)
        X, s_prev = self.particles[idx], self.regions[idx]
        n = len(X)
        # Step 3a: a new region from the transition probabilities a_{L.}.
        cum = np.cumsum(prior.transmat_[s_prev], axis=1)
        s = np.minimum((rng.random(n)[:, None] > cum).sum(axis=1), len(prior.centers_) - 1)
        dofs = np.asarray(prior.dofs_)
        r = prior.centers_[s]                 # (N, n_d)
        P = prior.bases_[s]                   # (N, n_d, m)
        Lam = prior.subspace_cov_[s]          # (N, m, m)
        # Eq. 27: z_{t-1} = P^T (x_{t-1} - r)
        z = np.einsum("nij,ni->nj", P, X[:, dofs] - r)
        z_prev = z
        # Step 3c: z_t ~ N(z_{t-1}, Lambda)
        L = np.linalg.cholesky(Lam * f.subspace_scale + 1e-12 * np.eye(Lam.shape[-1]))
        z = z + np.einsum("nij,nj->ni", L, rng.standard_normal(z.shape))
        Xn = X.copy()
        if f.keep_residual:
            # Departure from Eq 28: x_t = x_{t-1} + P (z_t - z_{t-1}), the particle keeps what
            # lies outside the subspace (a 3-D subspace of 21 angles holds new poses only to 4-14
            # degrees per angle), so the refinement starts from the last fit, not from its shadow.
            Xn[:, dofs] = X[:, dofs] + np.einsum("nij,nj->ni", P, z - z_prev)
        else:
            # Eq. 28: x_t = r + sum_j z_j e_j
            Xn[:, dofs] = r + np.einsum("nij,nj->ni", P, z)
        Xn = self._predict_global(Xn, rng, f.translation_sigma, f.heading_sigma)
        if f.keep_previous:
            # Departure from the paper: particle 0 continues the last estimate unperturbed.
            Xn[0] = self._predict_global(self.history[-1][None, :], rng, 0.0, 0.0)[0]
            s[0] = self._assign(Xn[:1])[0]
        return self.limits.clamp(Xn), s

    def _diffuse(self, X: np.ndarray, rng: np.random.Generator, scale: float = 1.0, predict: bool = True) -> np.ndarray:
        """Gaussian diffusion in the full space (the baselines), after the global prediction."""
        f = self.config.filter
        if predict:
            X = self._predict_global(X, rng, 0.0, 0.0)
        sig = np.r_[[f.pf_sigma_translation] * 3, [f.pf_sigma_angle] * (N_DOF - 3)] * scale
        return self.limits.clamp(X + rng.normal(size=X.shape) * sig)

    # -- one frame -----------------------------------------------------------------------------
    def step(self, obs: Observation, frame: int | None = None, truth=None) -> FrameResult:
        """Advance one frame with ``obs`` (hull points and normals). ``truth``: a ``(25,)`` pose
        used only to initialise (``--init-from-ground-truth``)."""
        t0 = time.perf_counter()
        frame = self._frame if frame is None else frame
        self._frame = frame + 1
        f = self.config.filter
        rng = np.random.default_rng([self.config.seed, frame])
        points, normals = obs
        reinit = False
        if len(points) == 0:
            if self.particles is None:
                # Nobody seen yet: no estimate for this frame (NaN); the track starts when the
                # person appears.
                nan = np.full(N_DOF, np.nan)
                return FrameResult(frame=frame, pose=nan, joints=np.full((len(JOINT_NAMES), 3), np.nan),
                                   distance=float("nan"), seconds=time.perf_counter() - t0, n_points=0,
                                   ess=float("nan"), lost=True)
            # Nothing seen (an empty silhouette): predict and carry on.
            est = self._predict_global(self.history[-1][None, :], rng, 0.0, 0.0)[0]
            self._push(est)
            return self._result(frame, est, float("nan"), t0, 0, float("nan"), False, True)
        if self.particles is None:
            d = self.initialise(obs, truth=truth)
            reinit = True
            X = self.particles
        elif f.method == "hybrid":
            X, s = self._propagate_hybrid(rng)
            # Step 4: refinement; step 5: weighting.
            X, d = self._refine(X, points, normals)
            self.regions = s
        elif f.method == "icp":
            X = self._predict_global(self.history[-1][None, :], rng, 0.0, 0.0)
            X, d = self._refine(self.limits.clamp(X), points, normals, f.icp_iterations)
        elif f.method == "pf":
            w, _ = normalised_weights(self.log_w)
            X = self._diffuse(self.particles[systematic_resample(w, rng)], rng)
            d = self._distance(X, obs)
        else:  # apf
            X, d = self._anneal(obs, rng)
        self.particles, self.log_w = X, self._log_likelihood(d)
        w, ess = normalised_weights(self.log_w)
        best = int(np.argmin(d))
        est = X[best] if f.estimate == "map" else self._weighted_mean(X, w)
        d_est = float(d[best]) if f.estimate == "map" else float(self._distance(est[None, :], obs)[0])
        # Lost-track detection: D stays high, or the weights collapse.
        bad = d_est > f.lost_distance or (len(X) > 1 and ess < f.lost_ess * len(X))
        self._bad_frames = self._bad_frames + 1 if bad else 0
        lost = False
        if self._bad_frames >= f.lost_frames and not reinit:
            lost = True
            d = self.initialise(obs, around=est)
            reinit = True
            X = self.particles
            best = int(np.argmin(d))
            est, d_est = X[best], float(d[best])
            self._bad_frames = 0
        if self.regions is None or len(self.regions) != len(X):
            self.regions = self._assign(X)
        self._push(est)
        return self._result(frame, est, d_est, t0, len(points), ess, reinit, lost)

    def _anneal(self, obs: Observation, rng: np.random.Generator):
        """Annealed particle filter: layers weight by exp(-beta_m D / sigma^2) with beta_m rising
        to 1, each resampled and diffused with a spread shrinking by ``apf_alpha`` (Deutscher et
        al. 2000)."""
        f = self.config.filter
        w, _ = normalised_weights(self.log_w)
        X = self._diffuse(self.particles[systematic_resample(w, rng)], rng)
        d = self._distance(X, obs)
        for layer in range(1, f.apf_layers):
            beta = layer / f.apf_layers
            w, _ = normalised_weights(self._log_likelihood(d) * beta)
            X = self._diffuse(X[systematic_resample(w, rng)], rng, scale=f.apf_alpha**layer, predict=False)
            d = self._distance(X, obs)
        return X, d

    @staticmethod
    def _weighted_mean(X: np.ndarray, w: np.ndarray) -> np.ndarray:
        mean = w @ X
        # Angles: the circular mean, so that +pi and -pi average to pi, not 0.
        ang = np.arange(3, N_DOF)
        mean[ang] = np.arctan2(w @ np.sin(X[:, ang]), w @ np.cos(X[:, ang]))
        return mean

    def _push(self, est: np.ndarray) -> None:
        self.history = (self.history + [est.copy()])[-2:]

    def _result(self, frame, est, d, t0, n_points, ess, reinit, lost) -> FrameResult:
        joints = forward_kinematics(est, self.body).joints
        return FrameResult(frame=frame, pose=est.copy(), joints=joints, distance=d,
                           seconds=time.perf_counter() - t0, n_points=n_points, ess=ess,
                           reinitialised=reinit, lost=lost)

    # -- a whole sequence ---------------------------------------------------------------------
    def run(self, sequence, out_dir=None, start: int = 0, stop: int | None = None,
            init_from_ground_truth: bool = False, progress: bool = False, front_end=None) -> "TrackResult":
        """Track ``sequence`` (a :class:`hybridtrack.sequence.Sequence`, or an iterable of
        ``(frame_index, Observation)``). With ``out_dir``, each frame is written as it finishes
        (``frames.jsonl``) and the outputs are completed at the end, or on an interruption."""
        from .pipeline import FrontEnd, TrackWriter

        writer = TrackWriter(out_dir, self) if out_dir is not None else None
        results: list[FrameResult] = []
        complete = False
        truth = None
        try:
            if hasattr(sequence, "read_frame"):
                fe = front_end or FrontEnd(sequence, self.config.silhouettes, self.config.hull)
                gt = sequence.ground_truth
                items = fe.observations(start, stop)
            else:
                fe, gt, items = None, None, iter(sequence)
            total = (min(stop or sequence.n_frames, sequence.n_frames) - start) if fe is not None else None
            bar = _Progress(total, enabled=progress)
            for frame, obs, front_seconds in _with_front_time(items):
                if init_from_ground_truth and self.particles is None:
                    truth = _truth_pose(gt, frame)
                r = self.step(obs, frame, truth=truth)
                r.timings["front_end"] = front_seconds
                r.seconds += front_seconds
                results.append(r)
                if writer:
                    writer.write(r)
                bar.update(r)
            bar.close()
            complete = True
        except BaseException:
            complete = False
            raise
        finally:
            if writer:
                writer.close(results, sequence if fe is not None else None, complete=complete)
        return TrackResult(results)


def _with_front_time(items):
    """Yield ``(frame, obs, seconds)`` from ``(frame, obs)`` or ``(frame, obs, seconds)``."""
    for item in items:
        if len(item) == 3:
            yield item
        else:
            yield item[0], item[1], 0.0


def _truth_pose(gt, frame):
    if gt is None or getattr(gt, "poses", None) is None:
        raise InputDataError("--init-from-ground-truth needs ground_truth.npz with 'poses' (T, 25)")
    frames = list(np.asarray(gt.frames).astype(int))
    return np.asarray(gt.poses)[frames.index(int(frame)) if int(frame) in frames else 0]


class _Progress:
    """A one-line progress bar on stderr when it is a terminal."""

    def __init__(self, total, enabled: bool):
        self.total, self.n, self.t0 = total, 0, time.perf_counter()
        self.enabled = enabled and sys.stderr.isatty()

    def update(self, r: FrameResult) -> None:
        self.n += 1
        if not self.enabled:
            return
        rate = self.n / max(time.perf_counter() - self.t0, 1e-9)
        if self.total:
            done = int(30 * self.n / self.total)
            bar = "#" * done + "." * (30 - done)
            sys.stderr.write(f"\r[{bar}] {self.n}/{self.total} frames, {rate:.1f} fps, D={r.distance:.1f}  ")
        else:
            sys.stderr.write(f"\r{self.n} frames, {rate:.1f} fps, D={r.distance:.1f}  ")
        sys.stderr.flush()

    def close(self) -> None:
        if self.enabled:
            sys.stderr.write("\n")


class TrackResult:
    """The frames of a run, with array views of them."""

    def __init__(self, frames: list[FrameResult]):
        self.frames = frames

    def __len__(self) -> int:
        return len(self.frames)

    @property
    def poses(self) -> np.ndarray:
        return np.array([r.pose for r in self.frames]).reshape(-1, N_DOF)

    @property
    def joints(self) -> np.ndarray:
        return np.array([r.joints for r in self.frames]).reshape(-1, len(JOINT_NAMES), 3)

    @property
    def frame_ids(self) -> np.ndarray:
        return np.array([r.frame for r in self.frames], dtype=int)

    @property
    def distance(self) -> np.ndarray:
        return np.array([r.distance for r in self.frames])

    @property
    def seconds(self) -> np.ndarray:
        return np.array([r.seconds for r in self.frames])

    def to_arrays(self) -> dict:
        return {
            "joints": self.joints, "joint_names": np.array(JOINT_NAMES), "pose": self.poses,
            "dof_names": np.array(DOF_NAMES), "frames": self.frame_ids, "distance": self.distance,
            "seconds": self.seconds,
            "reinitialised": np.array([r.reinitialised for r in self.frames], dtype=bool),
            "n_points": np.array([r.n_points for r in self.frames], dtype=int),
        }


__all__ = ["METHODS", "FilterConfig", "TrackerConfig", "Observation", "FrameResult", "Tracker", "TrackResult",
           "systematic_resample", "normalised_weights"]
