"""How each method moves its particles from one frame to the next: one class per method behind
one small protocol, each with its own typed config. The filter (:class:`hybridtrack.tracker.Tracker`)
selects, calls :meth:`Proposal.propose`, weighs and estimates; a new method is a new class here
(registered in :data:`PROPOSALS` to be reachable by name), not a new branch in the filter.

All methods share the likelihood (Eq. 29) and the self-initialisation:

* ``hybrid``: the paper's modified particle filter (Section V-A): a new region from the HMM
  transitions (step 3a), projection into that region's subspace (Eq. 27), a sample
  ``z ~ N(z_{t-1}, Lambda)`` (step 3c), the new pose (Eq. 28, or its departure),
  force/moment refinement (step 4). 40 particles by default. Particle 0 is the last estimate
  refined as ``icp`` would; the others are sampled only in frames where its D rises above the
  recent frames' (the gate of :class:`HybridConfig`).
* ``icp``: one particle, refinement only, each frame starting from the last estimate.
* ``pf``: a particle filter in the full 25-D space, Gaussian diffusion, no refinement, 1000
  particles by default.
* ``apf``: an annealed particle filter (Deutscher et al. 2000), layers of re-weighting with a
  sharpening exponent and shrinking diffusion, no refinement.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Protocol

import numpy as np

from .body import N_DOF
from .frames import Observation
from .model import TrackingModel
from .errors import InputDataError
from .weights import Weights


class Proposal(Protocol):
    """One method's move of the particle set by a frame.

    ``n_particles``: the particles it runs with; ``resamples``: whether the filter selects the
    particles by weight (the paper's step 2) before :meth:`propose`; ``needs_prior``: whether it
    samples from the motion prior."""

    n_particles: int
    resamples: bool
    needs_prior: bool

    def propose(self, X: np.ndarray, s: np.ndarray, history: list[np.ndarray], obs: Observation,
                rng: np.random.Generator, model: TrackingModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """From the (selected) particles ``X (N, 25)`` in regions ``s (N,)``, the last two
        estimates ``history`` and this frame's observation: the new particles ``(N, 25)``,
        their D ``(N,)`` and their regions ``(N,)``.

        A proposal that remembers anything between frames also has ``reset()`` (a new track),
        ``state() -> dict[str, ndarray]`` and ``restore(state)`` (see :func:`proposal_state`)."""
        ...


def proposal_state(proposal) -> dict[str, np.ndarray]:
    """What ``proposal`` remembers between frames (``{}`` for a memoryless one)."""
    return proposal.state() if hasattr(proposal, "state") else {}


def restore_proposal(proposal, state: dict[str, np.ndarray]) -> None:
    """Put back :func:`proposal_state`'s ``state`` (nothing for a memoryless proposal)."""
    if hasattr(proposal, "restore"):
        proposal.restore(state)


@dataclass(frozen=True)
class HybridConfig:
    """``subspace_scale`` multiplies Lambda of step 3c. ``keep_residual``: step 3d adds the
    sampled change to the particle (``x_t = x_{t-1} + P (z_t - z_{t-1})``) instead of replacing
    the articulation by its reconstruction from the subspace (Eq. 28, ``False``), which would
    throw away, every frame, everything the region's m directions do not hold.
    ``keep_previous``: particle 0 continues the last estimate unperturbed."""

    # A quarter of each region's spread per frame: the region's whole Lambda is the spread of the
    # region, not a frame's change. With keep_residual, on real jogging / boxing: RMSE 18.9 / 18.7
    # mm, against 19.9 / 19.0 for the paper's Eq. 28 with the whole Lambda.
    subspace_scale: float = 0.25
    keep_residual: bool = True
    keep_previous: bool = True
    #: With ``keep_previous``: particle 0 (the last estimate, predicted) is refined first, with
    #: icp's iterations, so the filter always holds what refinement alone gives (the robustness
    #: bench: the hybrid filter no longer trails icp by 1-2 mm on easy motion); ``None``: refined
    #: with the others, as the paper's particles.
    anchor_iterations: int | None = 30
    #: With ``anchor_iterations``: sample only when the refined particle 0's D exceeds ``gate``
    #: times the median D of the last ``gate_window`` frames' estimates (refinement alone is then
    #: failing); otherwise particle 0 alone is the frame's estimate and particle set. ``None``:
    #: sample every frame (the paper). 1.1: see the README's robustness section.
    gate: float | None = 1.1
    gate_window: int = 15
    #: With the gate open: refine only the first ``stage`` sampled particles, and the rest only
    #: if the best of those fits clearly better than particle 0 (D below ``stage_gain`` times its
    #: D): a frame where sampling finds nothing better costs ``stage`` refinements, not N - 1.
    #: ``None``: refine all (the particles and their random numbers are the same either way).
    stage: int | None = None
    stage_gain: float = 0.97
    #: Also sample when particle 0's D exceeds this many mm^2, however the recent frames fit: a
    #: track that starts wrong (or stays wrong) has a steady D, which the relative gate never sees.
    gate_distance: float | None = 600.0
    #: With the gate open, this many of the sampled particles are hypotheses about particle 0's
    #: prediction (:func:`limb_resets`): its legs swapped, its arms swapped (left/right), a limb
    #: mirrored from the other side, and one limb (shoulder + elbow or hip + knee) at a time set
    #: to a region centre's (a limb the
    #: refinement cannot move out of a wrong basin: beside the torso, inside another limb's hull).
    limb_resets: int = 8
    #: The limb hypotheses' D counts this fraction higher (a prior against limb jumps: with the
    #: occluder masks estimated from the take, a leg hypothesis fitted the carved hull better
    #: than the true leg and stuck: walking 19.0 mm without resets, 29.4 with resets and no
    #: penalty, 29.4 at 0.05, 19.2 at 0.1).
    reset_penalty: float = 0.1
    #: Whether the limb resets start with the two whole swaps (legs, arms). Off: on the bench
    #: (kicks and jogging on 3 cameras, 2 seeds) they cost the slots of two region-centre limbs
    #: and did no better (kicks 51.8 against 45.8 mm with 8 resets, 46.1 with 12).
    swaps: bool = False
    #: Rounds of :func:`limb_search` on the global search's best pose at every (re-)initialisation.
    limb_search: int = 2
    #: Coarse to fine (as the global search, :mod:`hybridtrack.init`): the limb search's candidates
    #: are first refined with the global search's coarse stage (its iterations, against every
    #: few hull points) and only the ``search_keep`` lowest D go on to the full refinement.
    #: ``None``: every candidate refined fully.
    search_keep: int | None = 8
    #: With the gate open, the sampled particles likewise: refined for ``coarse_iterations``
    #: against every ``coarse_stride``-th hull point (a smaller stride where that would leave
    #: under 250 points), the ``coarse_keep`` lowest D refined fully; the frame's particle set is
    #: particle 0 and those. ``None``, or fewer than twice ``coarse_keep`` sampled particles:
    #: every sampled particle refined fully.
    coarse_keep: int | None = 12
    coarse_iterations: int = 5
    coarse_stride: int = 4
    #: With the gate opened by the relative test alone (particle 0's D under ``gate_distance``:
    #: refinement is not lost, only fitting a little worse than lately), sample only this many
    #: particles (particle 0 included; ``None``: all ``n_particles``).
    relative_particles: int | None = 16
    #: With the gate opened by the relative test alone, this many limb hypotheses (``None``:
    #: ``limb_resets``).
    relative_resets: int | None = 0
    #: Whether :attr:`limb_search` also runs at a re-initialisation (a lost track's global search
    #: around its estimate), not only at the first. Off: on the robustness bench's kicks on 3
    #: cameras (3 seeds) 29.5 +- 0.2 mm against 33.6 +- 0.3 with it, no other cell worse (see the
    #: README's robustness section): on 3 views the hull's ghost volumes let a limb moved to a
    #: region centre fit as well as the right one, and a re-initialisation is where the track has
    #: just been found wrong, so the search's limb jumps are coin tosses there.
    reinit_limb_search: bool = False
    #: The limb search's result (all its rounds) replaces the start only if its D is below ``1 -
    #: search_margin`` times the start's: accepted on evidence, not on any drop. On the robustness
    #: bench's 3-camera takes the search lowered D by 5 % on jogging with wrong limbs (a limb in a
    #: ghost volume) and by 14 % on the kicks with right ones; 0: any drop (see the README's
    #: robustness section, item 20).
    search_margin: float = 0.1

    def __post_init__(self) -> None:
        if self.stage is not None and not self.stage >= 1:
            raise InputDataError(f"HybridConfig: stage must be None or >= 1, got {self.stage}")
        if self.limb_resets < 0 or self.limb_search < 0 or not self.reset_penalty >= 0:
            raise InputDataError(f"HybridConfig: limb_resets, limb_search and reset_penalty must be >= 0, got "
                                 f"{self.limb_resets}, {self.limb_search}, {self.reset_penalty}")
        if self.relative_resets is not None and self.relative_resets < 0:
            raise InputDataError(f"HybridConfig: relative_resets must be None or >= 0, got {self.relative_resets}")
        for name in ("coarse_keep", "search_keep", "relative_particles"):
            if getattr(self, name) is not None and not getattr(self, name) >= 1:
                raise InputDataError(f"HybridConfig: {name} must be None or >= 1, got {getattr(self, name)}")
        if self.coarse_iterations < 1 or self.coarse_stride < 1:
            raise InputDataError(f"HybridConfig: coarse_iterations and coarse_stride must be >= 1, got "
                                 f"{self.coarse_iterations}, {self.coarse_stride}")
        if not 0 < self.stage_gain <= 1:
            raise InputDataError(f"HybridConfig: stage_gain must lie in (0, 1], got {self.stage_gain}")
        if self.gate is not None and not self.gate > 0:
            raise InputDataError(f"HybridConfig: gate must be > 0, got {self.gate}")
        if self.anchor_iterations is not None and self.anchor_iterations < 1:
            raise InputDataError(f"HybridConfig: anchor_iterations must be >= 1, got {self.anchor_iterations}")
        if self.gate_window < 1:
            raise InputDataError(f"HybridConfig: gate_window must be >= 1, got {self.gate_window}")
        if not 0 <= self.search_margin < 1:
            raise InputDataError(f"HybridConfig: search_margin must lie in [0, 1), got {self.search_margin}")


@dataclass(frozen=True)
class IcpConfig:
    """``iterations``: refinement iterations per frame."""

    iterations: int = 30


@dataclass(frozen=True)
class DiffusionConfig:
    """Gaussian diffusion of the full-space baselines: ``sigma_translation`` (mm) on x, y, z and
    ``sigma_angle`` (rad) on every angle."""

    sigma_translation: float = 15.0
    sigma_angle: float = 0.06


@dataclass(frozen=True)
class AnnealingConfig:
    """The annealed filter's ``layers`` and the factor ``alpha`` its diffusion shrinks by per
    layer, with its ``diffusion``."""

    layers: int = 5
    alpha: float = 0.5
    diffusion: DiffusionConfig = DiffusionConfig()


class _Anchored:
    """What hybrid and its ablations share: the selected set brought back to ``n_particles``
    (after a frame that kept only particle 0), particle 0 continuing the last estimate, and the
    gate that samples only when refinement alone fails (:class:`HybridConfig`)."""

    config: HybridConfig
    n_particles: int

    @property
    def anchored(self) -> bool:
        """Whether particle 0 of every frame's set is the refined last estimate."""
        return self.config.keep_previous and self.config.anchor_iterations is not None

    def reset(self) -> None:
        """Forget the recent estimates' D (a new track)."""
        self._recent: list[float] = []

    def state(self) -> dict[str, np.ndarray]:
        """What the proposal remembers between frames (the gate's recent D), as arrays: saved
        with the filter's state (:mod:`hybridtrack.checkpoint`) so that a resumed run is identical."""
        return {"recent_d": np.asarray(self._recent, dtype=np.float64)}

    def restore(self, state: dict[str, np.ndarray]) -> None:
        """Put back what :meth:`state` returned."""
        self._recent = [float(v) for v in np.asarray(state["recent_d"], dtype=np.float64)]

    def _sample(self, X, s, history, rng, model) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def improve_start(self, x: np.ndarray, d: float, refine_fn, prior, coarse_fn=None,
                      reinit: bool = False) -> tuple[np.ndarray, float]:
        """The initialisation's best pose ``x (25,)`` (D ``d``) after ``config.limb_search``
        rounds of :func:`limb_search`; ``coarse_fn(poses (K, 25)) -> (poses, D)``: the cheap
        refinement of the coarse stage (used with ``config.search_keep``). ``reinit``: a lost
        track's re-initialisation, searched only with ``config.reinit_limb_search``."""
        c = self.config
        if not c.limb_search or (reinit and not c.reinit_limb_search):
            return x, d
        keep = c.search_keep if coarse_fn is not None else None
        y, dy = limb_search(x, d, refine_fn, prior, c.limb_search, coarse_fn=coarse_fn, keep=keep)
        # Accepted on evidence: the rounds together must lower D by search_margin of the start's.
        return (y, dy) if dy < (1.0 - c.search_margin) * d else (x, d)

    def _refine_sampled(self, Xs, pen, obs, model) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Refinement of the sampled particles ``Xs (K, 25)`` (``pen (K,)``: each one's factor
        on D): all of them, or coarse to fine (``config.coarse_keep``). Returns the refined
        poses, their D times ``pen`` and their rows in ``Xs``."""
        c = self.config
        if c.coarse_keep is None or 2 * c.coarse_keep > len(Xs):
            # No coarse stage where it would not halve the full refinements.
            Xr, dr = model.refine(Xs, obs)
            return Xr, dr * pen, np.arange(len(Xs))
        stride = max(1, min(c.coarse_stride, len(obs.points) // 250))
        coarse = Observation(obs.points[::stride], obs.normals[::stride])
        Xc, dc = model.refine(Xs, coarse, c.coarse_iterations)
        rows = np.argsort(dc * pen, kind="stable")[:c.coarse_keep]
        # The full refinement continues from the coarse stage's poses.
        Xr, dr = model.refine(Xc[rows], obs)
        return Xr, dr * pen[rows], rows

    def propose(self, X, s, history, obs, rng, model):
        c, n = self.config, self.n_particles
        if len(X) < n:
            # The last frame kept particle 0 alone: its copies start the sampling.
            idx = np.arange(n) % len(X)
            X, s = X[idx], s[idx]
        if c.anchor_iterations is None or not c.keep_previous:
            Xn, s = self._sample(X, s, history, rng, model)
            if c.keep_previous:
                # Departure from the paper: particle 0 continues the last estimate unperturbed.
                Xn[0] = model.dynamics.predict(history[-1][None, :], history, rng, noise=False)[0]
                s[0] = model.assign(Xn[:1])[0]
            # Step 4: refinement.
            X, d = model.refine(model.limits.clamp(Xn), obs)
            return X, d, s
        # Particle 0: refinement alone from the predicted last estimate (what icp does).
        x_pred = model.dynamics.predict(history[-1][None, :], history, rng, noise=False)
        x0, d0 = model.refine(model.limits.clamp(x_pred), obs, c.anchor_iterations)
        recent = self._recent[-c.gate_window:]
        steady = c.gate_distance is None or d0[0] <= c.gate_distance
        if c.gate is not None and recent and steady and d0[0] <= c.gate * float(np.median(recent)):
            # Refinement alone explains the frame as well as the recent ones: no sampling. Its
            # region (-1: not yet known) is assigned only when a later frame samples from it.
            self._recent = recent + [float(d0[0])]
            return x0, d0, np.full(1, -1, dtype=int)
        if c.relative_particles is not None and steady:
            # Opened by the relative test alone: a smaller set, every few rows of the selected
            # (resampled, so ordered by parent) particles.
            rows = np.unique(np.linspace(0, len(X) - 1, min(c.relative_particles, len(X))).astype(int))
            X, s = X[rows], s[rows]
        if (s < 0).any():
            # Particles of frames that did not sample: their regions now (the same poses, so the
            # same regions as assigning them then).
            unknown = s < 0
            s = s.copy()
            s[unknown] = model.assign(X[unknown])
        Xn, s = self._sample(X, s, history, rng, model)
        n_resets = c.limb_resets if c.relative_resets is None or not steady else c.relative_resets
        if n_resets and model.prior is not None:
            Xn = limb_resets(Xn, x_pred[0], min(n_resets, len(Xn) - 1), model.prior, rng, c.swaps)
        # Step 4: refinement of the sampled particles (in stages: see HybridConfig.stage).
        Xs = model.limits.clamp(Xn[1:])
        n_resets = min(n_resets, len(Xs)) if n_resets and model.prior is not None else 0
        if c.coarse_keep is not None:
            # A whole limb moved must earn it (below): the hypotheses' D counts reset_penalty higher.
            pen = np.ones(len(Xs))
            pen[:n_resets] += c.reset_penalty
            Xr, dr, rows = self._refine_sampled(Xs, pen, obs, model)
            X, d = np.vstack([x0, Xr]), np.r_[d0, dr]
            s = np.r_[model.assign(x0)[:1], s[1:][rows]]
            self._recent = recent + [float(d.min())]
            return X, d, s
        k = len(Xs) if c.stage is None else min(c.stage, len(Xs))
        Xr, dr = model.refine(Xs[:k], obs)
        if k < len(Xs) and dr.min() < c.stage_gain * d0[0]:
            Xr2, dr2 = model.refine(Xs[k:], obs)
            Xr, dr = np.vstack([Xr, Xr2]), np.r_[dr, dr2]
        X, d = np.vstack([x0, Xr]), np.r_[d0, dr]
        if n_resets and c.reset_penalty and model.prior is not None:
            # A whole limb moved must earn it: the hypotheses' D counts reset_penalty higher (a
            # prior against limb jumps), so a hypothesis wins only where it fits clearly better.
            k = min(n_resets, len(X) - 1)
            d = d.copy()
            d[1:1 + k] *= 1.0 + c.reset_penalty
        s = s[:len(X)].copy()
        s[0] = model.assign(x0)[0]
        self._recent = recent + [float(d.min())]
        return X, d, s


#: DoF indices of each limb (shoulder x, y, z + elbow; hip x, y, z + knee), and its other side.
LIMBS = {"r_arm": (6, 7, 8, 9), "l_arm": (10, 11, 12, 13), "r_leg": (14, 15, 16, 17), "l_leg": (18, 19, 20, 21)}
_OTHER_SIDE = {"r_arm": "l_arm", "l_arm": "r_arm", "r_leg": "l_leg", "l_leg": "r_leg"}
# Mirroring through the body's sagittal plane (x = 0 of the torso frame): rx and the elbow or
# knee stay, ry and rz change sign.
_MIRROR = np.array([1.0, -1.0, -1.0, 1.0])


def swapped(x: np.ndarray, pair: str) -> np.ndarray:
    """The pose ``x (25,)`` with its legs (``pair="legs"``) or arms (``"arms"``) exchanged,
    each mirrored onto the other side: the left/right confusion a cylinder model's hull allows."""
    a, b = ("r_leg", "l_leg") if pair == "legs" else ("r_arm", "l_arm")
    y = x.copy()
    y[list(LIMBS[a])] = x[list(LIMBS[b])] * _MIRROR
    y[list(LIMBS[b])] = x[list(LIMBS[a])] * _MIRROR
    return y


def limb_resets(X: np.ndarray, x: np.ndarray, k: int, prior, rng: np.random.Generator, swaps: bool = True) -> np.ndarray:
    """``X (N, 25)`` with rows 1..k replaced by hypotheses about the pose ``x (25,)``: its legs
    swapped, its arms swapped (:func:`swapped`; with ``swaps``), each limb in turn set to the other side's
    mirrored, then one limb at a time set to a random region centre's angles
    (:meth:`VQPCAPrior.typical_poses`)."""
    out = X.copy()
    names = list(LIMBS)
    centres = prior.typical_poses(len(prior.centers_))
    first = 2 if swaps else 0
    for j in range(k):
        if j < first:
            y = swapped(x, ("legs", "arms")[j])
        elif j < first + len(names):
            # One limb set to the other side's, mirrored (both legs or both arms alike).
            limb = names[j - first]
            y = x.copy()
            y[list(LIMBS[limb])] = x[list(LIMBS[_OTHER_SIDE[limb]])] * _MIRROR
        else:
            limb = names[(j - first) % len(names)]
            y = x.copy()
            y[list(LIMBS[limb])] = centres[int(rng.integers(len(centres))), list(LIMBS[limb])]
        out[1 + j] = y
    return out


def limb_search(x: np.ndarray, d: float, refine_fn, prior, rounds: int = 1, coarse_fn=None,
                keep: int | None = None) -> tuple[np.ndarray, float]:
    """Coordinate search over limbs from the pose ``x (25,)`` of D ``d``: every limb in turn set
    to the other side's mirrored, to every region centre's and to the rest pose's angles (the
    rest of ``x`` kept), all four limbs at rest at once, the legs and the arms swapped,
    all candidates refined by ``refine_fn(poses (K, 25)) -> (poses, D)``; the best replaces ``x``
    if its D is lower. ``rounds`` passes. With ``coarse_fn`` (the same signature, a cheaper
    refinement) and ``keep``: every candidate goes through ``coarse_fn`` first and only the
    ``keep`` lowest D through ``refine_fn``. Returns ``(pose (25,), D)``."""
    centres = prior.typical_poses(len(prior.centers_)) if prior is not None else np.zeros((0, N_DOF))
    # The rest pose's limbs too (arms hanging, legs straight: a typical start the training
    # take may lack).
    centres = np.vstack([centres, np.zeros((1, N_DOF))])
    for _ in range(rounds):
        rest = x.copy()
        rest[6:22] = 0.0
        cands = [rest, swapped(x, "legs"), swapped(x, "arms")]
        for limb, dofs in LIMBS.items():
            y = x.copy()
            y[list(dofs)] = x[list(LIMBS[_OTHER_SIDE[limb]])] * _MIRROR
            cands.append(y)
            for c in centres:
                y = x.copy()
                y[list(dofs)] = c[list(dofs)]
                cands.append(y)
        cands = np.asarray(cands)
        if coarse_fn is not None and keep is not None and keep < len(cands):
            Xc, dc = coarse_fn(cands)
            cands = Xc[np.argsort(dc, kind="stable")[:keep]]
        Xr, dr = refine_fn(cands)
        b = int(np.argmin(dr))
        if not dr[b] < d:
            break
        x, d = Xr[b].copy(), float(dr[b])
    return x, d


class HybridProposal(_Anchored):
    """The paper's steps 3a-4: sample in the prior's subspaces, then refine."""

    name: ClassVar[str] = "hybrid"
    default_particles: ClassVar[int] = 40
    resamples = True
    needs_prior = True

    def __init__(self, config: HybridConfig = HybridConfig(), n_particles: int | None = None):
        self.config, self.n_particles = config, n_particles or self.default_particles
        self.reset()

    def _sample(self, X, s, history, rng, model):
        prior, c = model.prior, self.config
        # Eq. 22: the region first, then the pose given it.
        # Step 3a (Eq. 24): a new region from the transition probabilities a_{s.}.
        s = prior.sample_regions(s, rng)
        # Eqs. 25 and 27: z_{t-1} = P^T (x_{t-1} - r)
        z_prev = prior.project(X, s)
        # Step 3c (Eq. 23, the images play no part): z_t ~ N(z_{t-1}, Lambda)
        z = prior.sample_subspace(z_prev, s, rng, scale=c.subspace_scale)
        if c.keep_residual:
            # Departure from Eq. 28: x_t = x_{t-1} + P (z_t - z_{t-1}), the particle keeps what
            # lies outside the subspace (a 3-D subspace of 21 angles holds new poses only to 4-14
            # degrees per angle), so the refinement starts from the last fit, not from its shadow.
            Xn = prior.displace(X, s, z - z_prev)
        else:
            # Eqs. 26 and 28: x_t = r + sum_j z_j e_j
            Xn = prior.reconstruct(z, s, template=X)
        return model.dynamics.predict(Xn, history, rng), s


class IcpProposal:
    """Refinement alone, from the last estimate moved by the global dynamics."""

    name: ClassVar[str] = "icp"
    default_particles: ClassVar[int] = 1
    resamples = False
    needs_prior = False

    def __init__(self, config: IcpConfig = IcpConfig(), n_particles: int | None = None):
        # One particle whatever is asked: refinement from one start is deterministic.
        self.config, self.n_particles = config, 1

    def propose(self, X, s, history, obs, rng, model):
        X = model.dynamics.predict(history[-1][None, :], history, rng, noise=False)
        X, d = model.refine(model.limits.clamp(X), obs, self.config.iterations)
        return X, d, s


def diffuse(X: np.ndarray, history, rng: np.random.Generator, model: TrackingModel, config: DiffusionConfig,
            scale: float = 1.0, predict: bool = True) -> np.ndarray:
    """Gaussian diffusion of ``X (N, 25)`` in the full space, after the global prediction
    (``predict``), clamped to the joint limits."""
    if predict:
        X = model.dynamics.predict(X, history, rng, noise=False)
    sig = np.r_[[config.sigma_translation] * 3, [config.sigma_angle] * (N_DOF - 3)] * scale
    return model.limits.clamp(X + rng.normal(size=X.shape) * sig)


class DiffusionProposal:
    """The full-space particle filter: diffusion, no refinement."""

    name: ClassVar[str] = "pf"
    default_particles: ClassVar[int] = 1000
    resamples = True
    needs_prior = False

    def __init__(self, config: DiffusionConfig = DiffusionConfig(), n_particles: int | None = None):
        self.config, self.n_particles = config, n_particles or self.default_particles

    def propose(self, X, s, history, obs, rng, model):
        X = diffuse(X, history, rng, model, self.config)
        return X, model.distance(X, obs), s


class AnnealedProposal:
    """Annealed particle filter: layers weight by ``exp(-beta_m D / sigma^2)`` with beta_m
    rising to 1, each resampled and diffused with a spread shrinking by ``alpha`` (Deutscher et
    al. 2000)."""

    name: ClassVar[str] = "apf"
    default_particles: ClassVar[int] = 200
    resamples = True
    needs_prior = False

    def __init__(self, config: AnnealingConfig = AnnealingConfig(), n_particles: int | None = None):
        self.config, self.n_particles = config, n_particles or self.default_particles

    def propose(self, X, s, history, obs, rng, model):
        c = self.config
        X = diffuse(X, history, rng, model, c.diffusion)
        d = model.distance(X, obs)
        for layer in range(1, c.layers):
            beta = layer / c.layers
            w = Weights(model.log_likelihood(d) * beta)
            X = diffuse(X[w.resample(rng)], history, rng, model, c.diffusion, scale=c.alpha**layer, predict=False)
            d = model.distance(X, obs)
        return X, d, s


class DiffusedRefineProposal(_Anchored):
    """Ablation of hybrid without the prior's subspaces: the selected particles diffused in the
    full space (``pf``'s Gaussian, after the global prediction), then refined; particle 0 and
    the gate as in hybrid (``config``). Not a ``--method``: the robustness bench's "hybrid
    without subspace sampling"."""

    name: ClassVar[str] = "hybrid-diffused"
    default_particles: ClassVar[int] = 40
    resamples = True
    needs_prior = False

    def __init__(self, config: HybridConfig = HybridConfig(), n_particles: int | None = None,
                 diffusion: DiffusionConfig = DiffusionConfig()):
        self.config, self.n_particles, self.diffusion = config, n_particles or self.default_particles, diffusion
        self.reset()

    def _sample(self, X, s, history, rng, model):
        return diffuse(X, history, rng, model, self.diffusion), model.assign(X)


#: The methods by name (``--method``), in the order the CLI lists them.
PROPOSALS: dict[str, type] = {cls.name: cls for cls in (HybridProposal, IcpProposal, DiffusionProposal, AnnealedProposal)}

__all__ = ["Proposal", "HybridConfig", "IcpConfig", "DiffusionConfig", "AnnealingConfig", "HybridProposal",
           "IcpProposal", "DiffusionProposal", "AnnealedProposal", "DiffusedRefineProposal", "PROPOSALS", "diffuse",
           "proposal_state", "restore_proposal", "limb_resets", "limb_search", "swapped", "LIMBS"]
