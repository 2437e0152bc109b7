"""The particle filter (paper Section V-A) that runs every method.

Design (after the ``particles`` library): the *model* (:class:`hybridtrack.model.TrackingModel`:
motion prior, global dynamics, likelihood, refinement) is separate from the *filter*, and each
method is a proposal (:mod:`hybridtrack.proposals`). :meth:`Tracker.step` advances one frame:
select, propose, weigh, estimate, and returns that frame's result with its diagnostics. The
filter knows frames, not files: :func:`hybridtrack.pipeline.track` runs it over a sequence and
writes the outputs.

Departure from the paper (one line each, where it happens): one particle of the hybrid filter
continues the last estimate itself (``keep_previous``), refined first as refinement alone would
(``anchor_iterations``), and the others are sampled only when its D says refinement alone is
failing (``gate``; see :class:`hybridtrack.proposals.HybridConfig`); and a lost track (D or the
effective sample size collapsing) is re-initialised by the global search of
:mod:`hybridtrack.init`, whose pose replaces the track only if it fits better.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np

from .body import JOINT_NAMES, N_DOF, BodyDimensions, JointLimits, forward_kinematics
from .errors import InputDataError
from .frames import FrameResult, Observation
from .geometry import LikelihoodConfig
from .init import InitConfig, global_search
from .model import DynamicsConfig, GlobalDynamics, TrackingModel
from .proposals import (
    PROPOSALS,
    AnnealedProposal,
    AnnealingConfig,
    DiffusionConfig,
    DiffusionProposal,
    HybridConfig,
    HybridProposal,
    IcpConfig,
    IcpProposal,
    Proposal,
    proposal_state,
    restore_proposal,
)
from .smoothing import SmootherConfig
from .weights import Weights

METHODS = tuple(PROPOSALS)
DEFAULT_PARTICLES = {name: cls.default_particles for name, cls in PROPOSALS.items()}


@dataclass(frozen=True)
class FilterConfig:
    """The filter's settings, flat (as saved in ``summary.json`` and set from the command line);
    :meth:`proposal` and :meth:`dynamics` turn them into each part's own typed config.

    ``method``: a name in :data:`hybridtrack.proposals.PROPOSALS`. ``estimate``: the MAP
    particle or the weighted mean. ``translation_sigma``, ``heading_sigma``,
    ``velocity_damping``: :class:`hybridtrack.model.DynamicsConfig`. ``subspace_scale``,
    ``keep_residual``, ``keep_previous``, ``anchor_iterations``, ``gate``, ``gate_window``, ``stage``,
    ``stage_gain``, ``gate_distance``, ``limb_resets``, ``reset_penalty``, ``swaps``,
    ``limb_search``, ``search_keep``, ``coarse_keep``, ``coarse_iterations``, ``coarse_stride``,
    ``relative_particles``, ``relative_resets``, ``reinit_limb_search``, ``search_margin``:
    :class:`hybridtrack.proposals.HybridConfig`.
    ``pf_sigma_*``: :class:`hybridtrack.proposals.DiffusionConfig` of the full-space baselines;
    ``apf_layers``, ``apf_alpha``: :class:`hybridtrack.proposals.AnnealingConfig`;
    ``icp_iterations``: :class:`hybridtrack.proposals.IcpConfig`. ``lost_distance`` (mm^2): a
    best D above this and above ``lost_ratio`` times the D of the last initialisation (0, the
    default: off; the robustness bench found re-initialisations rescue drifting tracks on three
    cameras, where no pose fits better than ~600 mm^2) for ``lost_frames`` frames in a row,
    or an effective sample size below ``lost_ess`` of the particles, marks the track lost and
    re-initialises it; with ``reinit_if_better`` the global search's pose replaces the track
    only if its D is lower (else the track goes on: a search is not a better answer by itself).
    ``fps``, ``rate_adapt``: the take's frame rate and what :func:`hybridtrack.rate.adapt_to_rate`
    scales where it differs from the prior's training rate.
    """

    method: str = "hybrid"
    n_particles: int | None = None
    estimate: str = "map"
    subspace_scale: float = HybridConfig.subspace_scale
    keep_residual: bool = HybridConfig.keep_residual
    translation_sigma: float = DynamicsConfig.translation_sigma
    heading_sigma: float = DynamicsConfig.heading_sigma
    velocity_damping: float = DynamicsConfig.velocity_damping
    keep_previous: bool = HybridConfig.keep_previous
    anchor_iterations: int | None = HybridConfig.anchor_iterations
    gate: float | None = HybridConfig.gate
    gate_window: int = HybridConfig.gate_window
    stage: int | None = HybridConfig.stage
    stage_gain: float = HybridConfig.stage_gain
    gate_distance: float | None = HybridConfig.gate_distance
    limb_resets: int = HybridConfig.limb_resets
    reset_penalty: float = HybridConfig.reset_penalty
    swaps: bool = HybridConfig.swaps
    limb_search: int = HybridConfig.limb_search
    search_keep: int | None = HybridConfig.search_keep
    coarse_keep: int | None = HybridConfig.coarse_keep
    coarse_iterations: int = HybridConfig.coarse_iterations
    coarse_stride: int = HybridConfig.coarse_stride
    relative_particles: int | None = HybridConfig.relative_particles
    relative_resets: int | None = HybridConfig.relative_resets
    reinit_limb_search: bool = HybridConfig.reinit_limb_search
    search_margin: float = HybridConfig.search_margin
    pf_sigma_translation: float = DiffusionConfig.sigma_translation
    pf_sigma_angle: float = DiffusionConfig.sigma_angle
    apf_layers: int = AnnealingConfig.layers
    apf_alpha: float = AnnealingConfig.alpha
    lost_distance: float = 600.0
    lost_ess: float = 0.0
    lost_frames: int = 3
    lost_ratio: float = 0.0
    reinit_if_better: bool = True
    icp_iterations: int = IcpConfig.iterations
    #: With ``estimate="map"`` and a proposal whose particle 0 is the refined last estimate
    #: (hybrid's ``keep_previous`` with ``anchor_iterations``): the estimate leaves particle 0 only
    #: for a particle whose D is below ``1 - anchor_margin`` times particle 0's (hysteresis; the
    #: weights are unchanged, and lost-track detection and a re-initialisation judge the
    #: estimate's D). 0: the lowest D. 0.04: see the README's robustness section, item 20.
    anchor_margin: float = 0.04
    #: The take's frame rate (Hz; ``None``: the prior's). Where it differs from the prior's
    #: training rate (``VQPCAPrior.fps``), the parts named in ``rate_adapt`` are scaled to one
    #: tracked frame's worth of prior steps (:func:`hybridtrack.rate.adapt_to_rate`; ``"off"``:
    #: none). See the README's robustness section, item 23.
    fps: float | None = None
    rate_adapt: str = "transitions,spread,dynamics"

    def __post_init__(self) -> None:
        if self.method not in PROPOSALS:
            raise InputDataError(f"method must be one of {tuple(PROPOSALS)}, got {self.method!r}")
        if self.estimate not in ("map", "mean"):
            raise InputDataError(f"estimate must be 'map' or 'mean', got {self.estimate!r}")
        if self.n_particles is not None and self.n_particles < 1:
            raise InputDataError(f"n_particles must be >= 1, got {self.n_particles}")
        if not 0 <= self.anchor_margin < 1:
            raise InputDataError(f"anchor_margin must lie in [0, 1), got {self.anchor_margin}")
        if self.fps is not None and not (np.isfinite(self.fps) and self.fps > 0):
            raise InputDataError(f"fps must be None or a positive number of frames per second, got {self.fps}")
        from .rate import parse_parts

        parse_parts(self.rate_adapt)

    @property
    def particles(self) -> int:
        return self.proposal().n_particles

    def dynamics(self) -> DynamicsConfig:
        return DynamicsConfig(self.translation_sigma, self.heading_sigma, self.velocity_damping)

    def proposal(self) -> Proposal:
        """The proposal of :attr:`method`, with its config taken from these settings."""
        diffusion = DiffusionConfig(self.pf_sigma_translation, self.pf_sigma_angle)
        configs = {
            HybridProposal: lambda: HybridConfig(self.subspace_scale, self.keep_residual, self.keep_previous,
                                                 self.anchor_iterations, self.gate, self.gate_window,
                                                 self.stage, self.stage_gain, self.gate_distance,
                                                 self.limb_resets, self.reset_penalty, self.swaps,
                                                 self.limb_search, self.search_keep, self.coarse_keep,
                                                 self.coarse_iterations, self.coarse_stride,
                                                 self.relative_particles, self.relative_resets,
                                                 self.reinit_limb_search, self.search_margin),
            IcpProposal: lambda: IcpConfig(self.icp_iterations),
            DiffusionProposal: lambda: diffusion,
            AnnealedProposal: lambda: AnnealingConfig(self.apf_layers, self.apf_alpha, diffusion),
        }
        cls = PROPOSALS[self.method]
        # A method registered elsewhere brings its own defaults.
        return cls(configs[cls](), self.n_particles) if cls in configs else cls(n_particles=self.n_particles)


def _default_refine():
    from .refine import RefineConfig

    # The tracker's refinement pulls each joint back to its sampled pose (see RefineConfig):
    # the prior's sample is kept where the hull says little (forearms beside the torso).
    return RefineConfig(stiffness=5.0)


def _default_silhouettes():
    # Imported here, not above: OpenCV loads only when a front end needs it.
    from .silhouettes import SilhouetteConfig

    return SilhouetteConfig()


def _default_mask_refine():
    from .mask_refine import MaskRefineConfig

    return MaskRefineConfig()


def _default_mask_choice():
    from .mask_refine import MaskChoiceConfig

    return MaskChoiceConfig()


def _default_hull():
    from .hull import HullConfig

    # 150 contour points per view (~900 hull points): on real jogging the joint RMSE is the same
    # as with 300 (20.4 against 20.5 mm) at 60% of the refinement time.
    return HullConfig(points_per_view=150)


@dataclass(frozen=True)
class TrackerConfig:
    """Everything that decides a run, saved with every result so it can be repeated: one typed
    config per subsystem (silhouettes, hull, likelihood, refinement, filter, initialisation, and
    the smoother of what the filter reports, which :func:`hybridtrack.pipeline.track` runs)."""

    filter: FilterConfig = field(default_factory=FilterConfig)
    refine: object = field(default_factory=_default_refine)
    likelihood: LikelihoodConfig = field(default_factory=LikelihoodConfig)
    init: InitConfig = field(default_factory=InitConfig)
    silhouettes: object = field(default_factory=_default_silhouettes)
    hull: object = field(default_factory=_default_hull)
    smoother: SmootherConfig = field(default_factory=SmootherConfig)
    #: The estimate refined to the frame's masks (hybridtrack.mask_refine.MaskRefineConfig).
    refine_masks: object = field(default_factory=_default_mask_refine)
    #: The sampled frames' estimate chosen by the masks (hybridtrack.mask_refine.MaskChoiceConfig).
    mask_choice: object = field(default_factory=_default_mask_choice)
    threads: int = 0
    seed: int = 0
    #: The body's surface model, ``"cylinders"`` or ``"rounded"`` (hybridtrack.body.BODY_MODELS);
    #: None keeps the body's own (a body file's, else the paper's cylinders).
    body_model: str | None = None

    def to_dict(self) -> dict:
        return {k: dataclasses.asdict(v) if dataclasses.is_dataclass(v) else v for k, v in
                ((f.name, getattr(self, f.name)) for f in dataclasses.fields(self))}

    @classmethod
    def from_dict(cls, d: dict) -> "TrackerConfig":
        """The config of :meth:`to_dict` (e.g. ``summary.json``'s ``"config"``), so a run can be
        repeated; settings a file lacks keep their defaults, unknown ones are refused."""
        base = cls()
        unknown = set(d) - {f.name for f in dataclasses.fields(cls)}
        if unknown:
            raise InputDataError(f"tracker config: unknown settings {sorted(unknown)}")
        changes = {}
        for name, value in d.items():
            current = getattr(base, name)
            if dataclasses.is_dataclass(current) and isinstance(value, dict):
                known = {f.name: getattr(current, f.name) for f in dataclasses.fields(current)}
                extra = set(value) - set(known)
                if extra:
                    raise InputDataError(f"tracker config: unknown {name} settings {sorted(extra)}")
                # JSON has no tuples: a list where the default is a tuple goes back to one.
                value = {k: tuple(v) if isinstance(v, list) and isinstance(known[k], tuple) else v
                         for k, v in value.items()}
                value = dataclasses.replace(current, **value)
            changes[name] = value
        return dataclasses.replace(base, **changes)


class Tracker:
    """Tracks one person, one frame per :meth:`step`.

    ``prior``: a fitted :class:`hybridtrack.prior.VQPCAPrior` (required for ``hybrid``; used by
    every method to initialise). ``body``: dimensions (default: the prior's, else adult defaults).
    ``proposal``: a :class:`hybridtrack.proposals.Proposal` to run instead of the config's method.

    State: ``particles (N, 25)``, their ``regions (N,)`` and :class:`hybridtrack.weights.Weights`
    ``weights``, and ``history``, the last two estimates.
    """

    def __init__(self, config: TrackerConfig | None = None, prior=None, body: BodyDimensions | None = None,
                 limits: JointLimits | None = None, proposal: Proposal | None = None):
        from .rate import adapt_to_rate

        self.config = config or TrackerConfig()
        self.prior = prior
        self.body = body or getattr(prior, "body", None) or BodyDimensions()
        if self.config.body_model is not None:
            self.body = self.body.with_model(self.config.body_model)
        self.limits = limits or JointLimits()
        # The take's frame rate against the prior's (FilterConfig.fps, rate_adapt): the settings
        # and prior one tracked frame needs; self.config stays as given.
        run, prior, self.rate = adapt_to_rate(self.config, prior)
        self.proposal = proposal or run.filter.proposal()
        self.model = TrackingModel(self.body, self.limits, prior, run.likelihood, run.refine,
                                   GlobalDynamics(run.filter.dynamics()), self.config.threads)
        # The (re-)initialisation's search is not a frame-to-frame step: it refines with the
        # configured stiffness whatever the rate.
        self._start_model = self.model if run.refine == self.config.refine else TrackingModel(
            self.body, self.limits, prior, run.likelihood, self.config.refine, self.model.dynamics, self.config.threads)
        if self.proposal.needs_prior and prior is None:
            raise InputDataError(f"the {getattr(self.proposal, 'name', 'chosen')} method needs a motion prior "
                                 "(train one with 'hybridtrack train')")
        self.reset()

    def _start_at(self, stiffness):
        """The start-up's model with the refinement's stiffness set to ``stiffness`` (None: the
        configured refinement's, whatever the rate)."""
        refine_cfg = self.config.refine
        if stiffness is None or getattr(refine_cfg, "stiffness", None) in (None, stiffness):
            return self._start_model
        cache = self.__dict__.setdefault("_start_models", {})
        if stiffness not in cache:
            m = self._start_model
            cache[stiffness] = TrackingModel(m.body, m.limits, m.prior, m.likelihood,
                                             dataclasses.replace(refine_cfg, stiffness=float(stiffness)),
                                             m.dynamics, m.threads)
        return cache[stiffness]

    # -- state -------------------------------------------------------------------------------
    def reset(self) -> None:
        self.particles: np.ndarray | None = None  # (N, 25)
        self.regions: np.ndarray | None = None    # (N,)
        self.weights: Weights | None = None       # (N,)
        self.history: list[np.ndarray] = []       # the last two estimates
        self._bad_frames = 0
        self._frame = 0
        self._d_init = 0.0  # D of the last initialisation's best pose

    # -- initialisation ----------------------------------------------------------------------
    def initialise(self, obs: Observation, around=None, truth=None) -> np.ndarray:
        """Seed the particles from a global search (or from ``truth``, a ``(25,)`` pose);
        returns D of each particle."""
        n = self.proposal.n_particles
        if truth is not None:
            best = self.limits.clamp(np.asarray(truth, dtype=np.float64))[None, :]
            d = self.model.distance(best, obs)
        else:
            ic = self.config.init
            it = ic.iterations
            # The start-up's stiffness per stage (InitConfig.stiffness, limb_stiffness,
            # stiffness_coarse_only; README robustness item 25).
            search_k = ic.stiffness
            limb_k = ic.limb_stiffness if ic.limb_stiffness is not None else ic.stiffness
            full_search = self._start_at(None if ic.stiffness_coarse_only else search_k)
            coarse_search = self._start_at(search_k)
            full_limb = self._start_at(None if ic.stiffness_coarse_only else limb_k)
            coarse_limb = self._start_at(limb_k)

            def refine_fn(X):
                return full_search.refine(self.limits.clamp(X), obs, it)

            def coarse_fn(X, p, q, k):
                return coarse_search.refine(X, Observation(p, q), k)

            best, d = global_search(obs.points, obs.normals, self.body, self.limits, self.prior, refine_fn,
                                    ic, around=around, keep=min(n, 8), coarse_fn=coarse_fn)
            if hasattr(self.proposal, "improve_start"):
                # The hybrid filter searches the best pose's limbs too (HybridConfig.limb_search),
                # coarse to fine as the global search; at a re-initialisation (``around``) only
                # with HybridConfig.reinit_limb_search.
                stride = max(1, min(ic.coarse_stride, len(obs.points) // ic.coarse_min_points))

                def limb_refine(X):
                    return full_limb.refine(self.limits.clamp(X), obs, it)

                def limb_coarse(X):
                    return coarse_limb.refine(self.limits.clamp(X), Observation(obs.points[::stride],
                                                                                 obs.normals[::stride]),
                                              ic.coarse_iterations)

                best[0], d[0] = self.proposal.improve_start(best[0], float(d[0]), limb_refine, self.prior,
                                                            coarse_fn=limb_coarse, reinit=around is not None)
        if hasattr(self.proposal, "reset"):
            self.proposal.reset()  # a new track: the proposal forgets the old one
        reps = int(np.ceil(n / len(best)))
        self.particles = np.repeat(best, reps, axis=0)[:n].copy()
        d = np.repeat(np.asarray(d, dtype=np.float64), reps)[:n].copy()
        self.weights = Weights(self.model.log_likelihood(d))
        self.regions = self.model.assign(self.particles)
        self.history = [best[0].copy()]
        self._d_init = float(np.min(d))
        return d

    # -- one frame -----------------------------------------------------------------------------
    def step(self, obs: Observation, frame: int | None = None, truth=None, masks=None) -> FrameResult:
        """Advance one frame with ``obs`` (hull points and normals). ``truth``: a ``(25,)`` pose
        used only to initialise (``--init-from-ground-truth``). ``masks``: the frame's
        :class:`hybridtrack.mask_refine.FrameMasks`; unless ``config.refine_masks.mode`` is
        ``"off"``, the estimate is then refined to them and becomes the MAP particle and the
        estimate the next frame starts from (departure from the paper: image-space refinement).

        The recursion of Eq. 20: the particles of the last frame are selected by weight, moved by
        the proposal, and weighted by the likelihood alone, since the proposal is the motion
        model itself (Eq. 21, factorised as region then pose by Eq. 22)."""
        t0 = time.perf_counter()
        frame = self._frame if frame is None else frame
        self._frame = frame + 1
        rng = np.random.default_rng([self.config.seed, frame])
        if len(obs.points) == 0:
            return self._unseen(frame, rng, t0)
        if self.particles is None:
            d = self.initialise(obs, truth=truth)
            reinit = True
        else:
            # Step 2: selection by weight.
            X, s = self._select(rng)
            # Steps 3-4: the proposal (sampling, and refinement where the method refines).
            X, d, s = self.proposal.propose(X, s, self.history, obs, rng, self.model)
            self.particles, self.regions = X, s
            reinit = False
        # Step 5, Eqs. 20-21: the proposal is the motion model, so the weight is the likelihood
        # alone, omega ~ p(I | x) (Eq. 29).
        self.weights = Weights(self.model.log_likelihood(d))
        ess = self.weights.ess
        est, d_est = self._estimate(d, obs)
        if masks is not None and len(self.particles) > 1 and self.config.mask_choice.applies(masks):
            est, d_est = self._choose_by_masks(est, d_est, d, obs, masks)
        lost = self._is_lost(d_est, ess) and not reinit
        if lost:
            kept = (self.particles, self.regions, self.weights, self.history, self._d_init,
                    proposal_state(self.proposal))
            d = self.initialise(obs, around=est)
            best = int(np.argmin(d))
            self._bad_frames = 0
            if self.config.filter.reinit_if_better and not d[best] < d_est:
                # The search found no better fit than the track's own: the track goes on.
                self.particles, self.regions, self.weights, self.history, self._d_init, memory = kept
                restore_proposal(self.proposal, memory)
            else:
                reinit = True
                est, d_est = self.particles[best], float(d[best])
        seconds = None
        if masks is not None and (self.config.refine_masks.mode != "off" or self.config.mask_choice.refines(masks)):
            est, d_est, seconds = self._refine_to_masks(est, d_est, obs, masks, reinit)
        if self.regions is None or len(self.regions) != len(self.particles):
            self.regions = self.model.assign(self.particles)
        self._push(est)
        result = self._result(frame, est, d_est, t0, len(obs.points), ess, reinit, lost)
        if seconds is not None:
            result.timings["mask_refine"] = seconds
        return result

    def _choose_by_masks(self, est, d_est, d, obs, masks):
        """A sampled frame's estimate chosen among the particles by the masks
        (:func:`hybridtrack.mask_refine.choose_by_masks`); the weights are unchanged."""
        from .mask_refine import choose_by_masks

        c = self.config.mask_choice
        x, k, _ = choose_by_masks(self.particles, d, masks, self.body, c, self.limits, self.config.refine_masks,
                                  threads=c.threads or self.config.threads)
        if k >= 0:
            return self.particles[k], float(d[k])
        return x, float(self.model.distance(x[None, :], obs)[0])

    def _refine_to_masks(self, est, d_est, obs, masks, reinit):
        """The estimate refined to the frame's masks (:func:`hybridtrack.mask_refine.refine_to_masks`,
        the previous frame's limbs as one start unless the track was just initialised); a better
        fit replaces the heaviest particle (the MAP one). Returns ``(estimate, its D, wall seconds)``."""
        from .mask_refine import refine_to_masks

        t0 = time.perf_counter()
        c = self.config.refine_masks
        prev = self.history[-1] if self.history and not reinit else None
        mc = self.config.mask_choice
        extra = [prev] if prev is not None and mc.previous_start and mc.applies(masks) else []
        x, info = refine_to_masks(est, masks, self.body, self.limits, c, previous=prev,
                                  threads=c.threads or self.config.threads, extra_starts=extra)
        if info["iou_after"] > info["iou_before"]:
            self.particles[int(np.argmax(self.weights.w))] = x
            est, d_est = x, float(self.model.distance(x[None, :], obs)[0])
        return est, d_est, time.perf_counter() - t0

    def _select(self, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """The particles ``(N, 25)`` and regions ``(N,)`` the proposal starts from: drawn by
        weight (systematic resampling) when it resamples, else as they are."""
        X, s = self.particles, self.regions
        if self.proposal.resamples:
            idx = self.weights.resample(rng)
            X, s = X[idx], s[idx]
        return X, s

    def _estimate(self, d: np.ndarray, obs: Observation) -> tuple[np.ndarray, float]:
        """The frame's pose ``(25,)`` and its D: the MAP particle or the weighted mean."""
        best = int(np.argmin(d))
        if self.config.filter.estimate == "map":
            m = self.config.filter.anchor_margin
            if m and best and getattr(self.proposal, "anchored", False) and not d[best] < (1.0 - m) * d[0]:
                # Hysteresis: particle 0 (refinement alone) stays the estimate unless beaten clearly.
                best = 0
            return self.particles[best], float(d[best])
        est = weighted_mean(self.particles, self.weights.w)
        return est, float(self.model.distance(est[None, :], obs)[0])

    def _is_lost(self, d_est: float, ess: float) -> bool:
        """Lost-track detection: D stays high for ``lost_frames`` frames, or the weights collapse."""
        f = self.config.filter
        n = len(self.particles)
        bad = d_est > max(f.lost_distance, f.lost_ratio * self._d_init) or (n > 1 and ess < f.lost_ess * n)
        self._bad_frames = self._bad_frames + 1 if bad else 0
        return self._bad_frames >= f.lost_frames

    def _unseen(self, frame: int, rng: np.random.Generator, t0: float) -> FrameResult:
        """A frame without hull points (an empty silhouette)."""
        if self.particles is None:
            # Nobody seen yet: no estimate for this frame (NaN); the track starts when the
            # person appears.
            nan = np.full(N_DOF, np.nan)
            return FrameResult(frame=frame, pose=nan, joints=np.full((len(JOINT_NAMES), 3), np.nan),
                               distance=float("nan"), seconds=time.perf_counter() - t0, n_points=0,
                               ess=float("nan"), lost=True)
        # Nothing seen: predict and carry on.
        est = self.model.dynamics.predict(self.history[-1][None, :], self.history, rng, noise=False)[0]
        self._push(est)
        return self._result(frame, est, float("nan"), t0, 0, float("nan"), False, True)

    def _push(self, est: np.ndarray) -> None:
        self.history = (self.history + [est.copy()])[-2:]

    def _result(self, frame, est, d, t0, n_points, ess, reinit, lost) -> FrameResult:
        joints = forward_kinematics(est, self.body).joints
        return FrameResult(frame=frame, pose=est.copy(), joints=joints, distance=d,
                           seconds=time.perf_counter() - t0, n_points=n_points, ess=ess,
                           reinitialised=reinit, lost=lost)


def weighted_mean(X: np.ndarray, w: np.ndarray) -> np.ndarray:
    """The weighted mean pose of ``X (N, 25)`` with weights ``w (N,)``."""
    mean = w @ X
    # Angles: the circular mean, so that +pi and -pi average to pi, not 0.
    ang = np.arange(3, N_DOF)
    mean[ang] = np.arctan2(w @ np.sin(X[:, ang]), w @ np.cos(X[:, ang]))
    return mean


__all__ = ["METHODS", "DEFAULT_PARTICLES", "FilterConfig", "TrackerConfig", "Tracker", "weighted_mean"]
