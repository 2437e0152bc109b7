"""Shape from the person (issue 11): the body's dimensions estimated from the hull jointly with
the poses of a few frames, under anthropometric priors.

The unknowns are factors ``f`` (eight by default) of a reference body (by default the population
skeleton of :mod:`hybridtrack.population` at the model's stature; or the training skeleton's,
from the model file: ``CalibrateConfig.prior_skeleton``, :func:`prior_reference`), not its 38
numbers: D alone does not identify a cylinder body's shape (fitting ten free shape numbers to
the hull cut D by 2.7x but distorted the body: limbs 1.4x thicker, the torso 1.7x deeper), so
the estimate keeps the reference's proportions and lets them move only as people differ:

* ``scale``: the stature, every length and radius (proportions co-vary with stature);
* ``torso``, ``legs``, ``arms``: the segments' lengths relative to the stature;
* ``shoulders``, ``hips``: the widths between the shoulder and the hip joints;
* ``shoulder_height``: where the shoulder joints sit on the torso;
* ``girth``: every radius relative to the stature;

and six more, searched only when ``CalibrateConfig.free`` names them (they lower D but not the
joint error, bench/bench_shape.py): ``head`` (its length), ``shanks`` and ``forearms`` (the
distal segment's share of the leg and arm), ``shoulder_forward``, ``hip_forward`` and
``hip_height`` (where the shoulder and hip joints sit, in mm: offsets, not ratios).

Each factor has a log-normal prior centred on the reference (1) with the spread of that
proportion among adults (:data:`PRIOR_SD`), and stays within three spreads of it (the priors'
range). The objective over the factors and the poses ``x_k`` of K frames is

    J(f, x) = (1/K) sum_k D(x_k; f) + lambda * sum_j (log f_j / sd_j)^2

(D of Eq 30, a mean over a frame's scene points, mm^2). It is lowered by alternating: the stature by a 1-D search with
the poses refined at each trial, then all factors by L-BFGS-B with the poses held, then the
poses refined again (:func:`hybridtrack.refine.refine`). A factor the hull barely constrains
(the data's curvature along it below a tenth of the prior's) is put back to its prior:
identifiability, checked. The estimate is accepted only when it lowers the data term (D and
the hull's top and floor; ``CalibrateConfig.accept_on="d"``: D alone) over the K frames and
lies inside the priors' range; otherwise (or when too few frames have a usable hull) the
reference body is kept, with a message saying why.

Then the girth of an accepted estimate is taken from the hull's *contact points*, not from D
(``CalibrateConfig.contact_quantile``): a visual hull is the body plus the volume no camera
carves away, so D, a mean over every point, makes the body too thick (1.09-1.28x on seven
views, 1.34-1.58x on four in bench/bench_shape.py); where a contour touches the body the hull
is its surface, so the girth is scaled until the 10th percentile of the points' signed
distances to the model is zero. That raises D (the ghost volume is no longer fitted) and lowers
the joint error (bench/results/shape.md), so ``d_after`` is the final body's D and the
acceptance test uses ``d_fit``, the D-fitted body's.

Last, a fixed **bias correction** (``CalibrateConfig.bias_correction="arms"``, the default;
None: off): the cylinders' arms come out ~4.6 % long on people (D wants them longer: the model has
no hands' volume and no tapering), so the upper arms and forearms are divided by the ratio
estimate / true that bench/bias_correction.py measured on renders of the population's own actors
(:mod:`hybridtrack._bias_table`), never fitted to the take. Only the cylinder model has a table;
``BodyEstimate.bias`` (``body.json``'s ``estimate.bias_correction``) records what was applied.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from .body import BodyDimensions, JointLimits
from .errors import InputDataError

#: The shape factors, in order.
FACTORS = ("scale", "torso", "head", "legs", "shanks", "arms", "forearms", "shoulders", "shoulder_height",
           "shoulder_forward", "hips", "hip_height", "hip_forward", "girth")
#: Factors that are offsets in mm (added, in the torso frame, after the stature's scaling); all
#: others are ratios (multiplied).
OFFSETS = frozenset({"shoulder_forward", "hip_height", "hip_forward"})
#: Prior spread: the standard deviation of the log ratio, or of the offset in mm. Stature varies
#: by ~7 % among adults of one sex and far more across ages (a child of 1.3 m is 0.76 of a 1.7 m
#: adult, a tall man of 1.95 m 1.15): 0.2, and the hull sees it plainly. Segment lengths relative
#: to stature vary by 3-5 % among people (thigh, shank, upper arm, forearm; torso and head ~6-8 %).
#: Where a skeleton puts its joint centres varies more than bodies do: shoulder joints sit 10 to
#: 23 cm from the midline in common mocap skeletons (0.2), their height on the torso by ~5 %, and
#: 0-60 mm before or behind the spine's line (25 mm); hip joints 7-11 cm from the midline (0.15),
#: 0-100 mm below the pelvis joint and 0-40 mm before it (25 and 20 mm). Girth relative to stature
#: by ~25 % (body mass index 18 to 35).
PRIOR_SD = {"scale": 0.2, "torso": 0.07, "head": 0.08, "legs": 0.04, "shanks": 0.04, "arms": 0.05, "forearms": 0.05,
            "shoulders": 0.2, "shoulder_height": 0.05, "shoulder_forward": 25.0, "hips": 0.15, "hip_height": 25.0,
            "hip_forward": 20.0, "girth": 0.25}


def neutral_value(name: str) -> float:
    """The prior's centre of a factor: 1 for a ratio, 0 mm for an offset."""
    return 0.0 if name in OFFSETS else 1.0


def prior_range(name: str, sd: dict | None = None) -> tuple[float, float]:
    """The priors' range of a factor: three spreads (``sd``, default :data:`PRIOR_SD`) either
    side of its centre."""
    sd = (PRIOR_SD if sd is None else sd)[name]
    return (-3 * sd, 3 * sd) if name in OFFSETS else (math.exp(-3 * sd), math.exp(3 * sd))


def _to_u(name: str, value: float) -> float:
    """A factor in the search's coordinates (log ratio, or the offset in mm)."""
    return float(value) if name in OFFSETS else math.log(value)


def _from_u(name: str, u: float) -> float:
    return float(u) if name in OFFSETS else math.exp(u)


#: The references the body estimate's priors can centre on (``CalibrateConfig.prior_skeleton``).
PRIOR_SKELETONS = ("population", "model")


def prior_sds(config: "CalibrateConfig | None" = None) -> dict:
    """The factors' prior spreads under ``config.prior_sd``."""
    if config is not None and config.prior_sd == "population":
        from .population import population_prior_sd

        return population_prior_sd(PRIOR_SD)
    return dict(PRIOR_SD)


def prior_reference(model_body: BodyDimensions, config: "CalibrateConfig | None" = None) -> BodyDimensions:
    """The body the estimate starts from and its priors centre on: ``model_body`` (the model's
    skeleton, ``config.prior_skeleton="model"``) or the population skeleton
    (:func:`hybridtrack.population.population_body`) at ``model_body``'s stature and with its
    surface model (``"population"``)."""
    if config is None or config.prior_skeleton == "model":
        return model_body
    from .population import population_body, stature

    return population_body(stature(model_body), model_body.model)


#: ``CalibrateConfig.bias_correction``: None, or "arms" (the upper arms and forearms shortened by
#: the cylinder model's bias learned on renders of the population's own actors,
#: :mod:`hybridtrack._bias_table`, written by bench/bias_correction.py).
BIAS_CORRECTIONS = (None, "arms")


def correct_bias(body: BodyDimensions, kind: str | None = "arms") -> tuple[BodyDimensions, dict]:
    """``body`` with the shipped bias correction ``kind`` taken out (the table's log ratios
    estimate / true divided out of the segments' lengths), and the log ratios used. A body model
    the table has no entry for (the correction was learned on cylinders only) is returned as
    it is, with ``{}``."""
    from . import _bias_table

    if kind is None or body.model not in _bias_table.BIAS:
        return body, {}
    b = _bias_table.BIAS[body.model]
    L = list(body.lengths)
    for name, parts in (("upper_arm", (1, 3)), ("forearm", (2, 4))):
        for k in parts:
            L[k] *= math.exp(-b[name])
    return replace(body, lengths=tuple(L)), dict(b)


@dataclass(frozen=True)
class CalibrateConfig:
    """``n_frames``: K, the frames used, spread evenly over the first ``span`` frames given.
    ``prior_weight``: lambda (mm^2 per point per squared prior spread). ``rounds``: alternations
    of shape and poses. ``min_points``: a frame with fewer hull points is not used; fewer than
    ``min_frames`` usable frames: the reference body is kept. ``identifiable``: a factor whose
    data curvature is below this fraction of its prior's is reset to the prior. ``free``: the
    factors searched (the others stay at their prior's centre); the default was chosen by joint
    error in bench/bench_shape.py, not by D. ``contact_quantile``: the girth is then set so that
    this quantile of the hull points' signed distances to the model is zero (the hull's contact
    points, not its mean, give the girth; None: the girth D found). ``accept_on``: the estimate is
    accepted when it lowers ``"data"``, D plus the hull's top and floor term (the default), or
    ``"d"``, D alone (a body far from the reference, a child's, refined from a track with the
    reference's, may keep a higher D in the poses' local minimum although its size is plainly
    the hull's). ``prior_skeleton``: the reference the priors centre on, ``"population"`` (the
    mean normalised skeleton of several mocap actors, :mod:`hybridtrack.population`, at the
    model's stature) or ``"model"`` (the model's own skeleton, one training actor's): see
    :func:`prior_reference`. ``prior_sd``: the factors' spreads, ``"literature"``
    (:data:`PRIOR_SD`) or ``"population"`` (widened to the population's spread where larger)."""

    n_frames: int = 6
    span: int = 120
    prior_weight: float = 5.0
    rounds: int = 2
    scale_grid: tuple[float, ...] = tuple(np.round(np.exp(np.linspace(-0.48, 0.48, 9)), 4))
    min_points: int = 200
    min_frames: int = 3
    identifiable: float = 0.1
    stature_sd: float = 15.0
    max_points: int = 300
    max_iter: int = 12
    contact_quantile: float | None = 0.1
    accept_on: str = "data"
    free: tuple[str, ...] = ("scale", "torso", "legs", "arms", "shoulders", "shoulder_height", "hips", "girth")
    prior_skeleton: str = "population"
    prior_sd: str = "literature"
    bias_correction: str | None = "arms"

    def __post_init__(self) -> None:
        if self.bias_correction not in BIAS_CORRECTIONS:
            raise InputDataError(f"CalibrateConfig.bias_correction must be one of {BIAS_CORRECTIONS}, "
                                 f"got {self.bias_correction!r}")
        if self.prior_skeleton not in PRIOR_SKELETONS:
            raise InputDataError(f"CalibrateConfig.prior_skeleton must be one of {', '.join(PRIOR_SKELETONS)}, "
                                 f"got {self.prior_skeleton!r}")
        if self.prior_sd not in ("literature", "population"):
            raise InputDataError(f"CalibrateConfig.prior_sd must be 'literature' or 'population', got {self.prior_sd!r}")
        unknown = [k for k in self.free if k not in FACTORS]
        if unknown or "scale" not in self.free:
            raise InputDataError(f"CalibrateConfig.free must name factors of {FACTORS}, 'scale' among them; got {self.free!r}")
        if not (isinstance(self.n_frames, int) and self.n_frames >= 1):
            raise InputDataError(f"CalibrateConfig.n_frames must be a whole number >= 1, got {self.n_frames!r}")
        if self.accept_on not in ("data", "d"):
            raise InputDataError(f"CalibrateConfig.accept_on must be 'data' or 'd', got {self.accept_on!r}")
        if self.contact_quantile is not None and not 0.0 < self.contact_quantile < 1.0:
            raise InputDataError(f"CalibrateConfig.contact_quantile must be in (0, 1) or None, got {self.contact_quantile!r}")
        if not (math.isfinite(self.prior_weight) and self.prior_weight > 0):
            raise InputDataError(f"CalibrateConfig.prior_weight must be positive, got {self.prior_weight!r}")


@dataclass
class BodyEstimate:
    """What :func:`estimate_body` found: the ``body`` to track with (the estimate if
    ``accepted``, else the reference), the ``factors``, which were ``identified`` by the hull,
    D per point over the K frames before (reference body) and after, the frames used, the
    ``message`` for the user and the ``seconds`` it took."""

    body: BodyDimensions
    accepted: bool
    factors: dict
    identified: dict
    d_before: float
    d_after: float
    frames: list
    message: str
    seconds: float
    reference: BodyDimensions = field(repr=False, default=None)
    #: The girth's change by the hull's contact points (1: none), and D per point of the body D
    #: fitted before it (the acceptance test's).
    contact: float = 1.0
    d_fit: float = float("nan")
    #: Which reference the priors centred on (``CalibrateConfig.prior_skeleton``) and spreads.
    prior_skeleton: str = "model"
    prior_sd: str = "literature"
    bias: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"accepted": self.accepted, "factors": self.factors, "identified": self.identified,
                "d_per_point_before": self.d_before, "d_per_point_after": self.d_after, "frames": self.frames,
                "message": self.message, "seconds": round(self.seconds, 3), "contact_girth": round(self.contact, 4),
                "d_per_point_fit": self.d_fit, "prior_skeleton": self.prior_skeleton, "prior_sd": self.prior_sd,
                "bias_correction": self.bias}


def body_from_factors(reference: BodyDimensions, f: dict) -> BodyDimensions:
    """The reference body changed by the factors ``f`` (missing ones at their prior's centre)."""
    g = {k: float(f.get(k, neutral_value(k))) for k in FACTORS}
    s = g["scale"]
    lengths = list(reference.lengths)
    lengths[0] *= s * g["torso"]
    lengths[9] *= s * g["head"]
    for k in (1, 3):
        lengths[k] *= s * g["arms"]
    for k in (2, 4):
        lengths[k] *= s * g["arms"] * g["forearms"]
    for k in (5, 7):
        lengths[k] *= s * g["legs"]
    for k in (6, 8):
        lengths[k] *= s * g["legs"] * g["shanks"]
    radii = [r * s * g["girth"] for r in reference.radii]

    def shoulder(v):
        return (v[0] * s * g["shoulders"], v[1] * s + g["shoulder_forward"],
                v[2] * s * g["torso"] * g["shoulder_height"])

    def hip(v):
        return (v[0] * s * g["hips"], v[1] * s + g["hip_forward"], v[2] * s - g["hip_height"])

    n = reference.neck
    return replace(reference, lengths=tuple(lengths), radii=tuple(radii),
                   torso_radius_y=reference.torso_radius_y * s * g["girth"],
                   r_shoulder=shoulder(reference.r_shoulder), l_shoulder=shoulder(reference.l_shoulder),
                   r_hip=hip(reference.r_hip), l_hip=hip(reference.l_hip),
                   neck=(n[0] * s, n[1] * s, n[2] * s * g["torso"]),
                   hand_length=reference.hand_length * s * g["arms"],
                   foot_height=reference.foot_height * s * g["legs"])


def estimate_body(observations, poses, reference: BodyDimensions, *, config: CalibrateConfig | None = None,
                  refine_config=None, likelihood=None, limits: JointLimits | None = None, threads: int = 0) -> BodyEstimate:
    """Estimate the body from ``observations`` (a list of ``(points (S, 3), normals (S, 3))``)
    and starting ``poses (T, 25)`` of the same frames (e.g. a track with ``reference``). Uses K
    frames spread over the first ``config.span``. The priors centre on ``reference`` (make it
    with :func:`prior_reference`; ``BodyEstimate.prior_skeleton`` says whether it is the
    population's) with the spreads of ``config.prior_sd``. See the module docstring."""
    from scipy.optimize import minimize

    from .geometry import LikelihoodConfig, distance_term, nearest_points
    from .refine import RefineConfig, refine

    t0 = time.perf_counter()
    config = config or CalibrateConfig()
    likelihood = likelihood or LikelihoodConfig()
    refine_config = refine_config or RefineConfig(stiffness=5.0)
    limits = limits or JointLimits()
    SD = prior_sds(config)
    # What the priors centre on, as it is (``reference``), not as the config would choose it.
    from .population import population_body, stature

    skeleton = "population" if reference == population_body(stature(reference), reference.model) else "model"
    kept = "the model's body" if skeleton == "model" else "the population body"
    tags = {"prior_skeleton": skeleton, "prior_sd": config.prior_sd}
    poses = np.asarray(poses, dtype=np.float64)
    if len(observations) != len(poses):
        raise InputDataError(f"estimate_body: {len(observations)} observations but {len(poses)} poses")
    T = min(len(observations), config.span)
    candidates = np.unique(np.linspace(0, T - 1, config.n_frames).round().astype(int)) if T else np.array([], int)
    frames = [int(t) for t in candidates if len(observations[t][0]) >= config.min_points and np.all(np.isfinite(poses[t]))]
    neutral = {k: neutral_value(k) for k in FACTORS}

    def fallback(msg: str, d=float("nan")) -> BodyEstimate:
        return BodyEstimate(reference, False, neutral, {k: False for k in FACTORS}, d, d, frames,
                            msg, time.perf_counter() - t0, reference, **tags)

    if len(frames) < config.min_frames:
        return fallback(f"body estimation skipped: only {len(frames)} of the first {T} frames have a hull of "
                        f">= {config.min_points} points (need {config.min_frames}); keeping {kept}")
    # At most max_points per frame (every k-th, in order): D's mean barely changes and the
    # search over the factors, which evaluates D a thousand times, takes a third of the time.
    obs = []
    for t in frames:
        p, n = (np.asarray(a, dtype=np.float64) for a in observations[t])
        k = max(1, int(math.ceil(len(p) / config.max_points)))
        obs.append((np.ascontiguousarray(p[::k]), np.ascontiguousarray(n[::k])))
    X0 = poses[frames].copy()

    def hull_term(X, body) -> float:
        # Eq. 30 (a mean over each frame's scene points), averaged over the K frames.
        return sum(float(distance_term(x, p, n, body=body, config=likelihood)) for x, (p, n) in zip(X, obs)) / len(obs)

    from .body import JOINT_INDEX, forward_kinematics

    # The stature as the hull shows it: each frame's top (the crown, seen in every view's contour)
    # against the model's head top, and the floor against the model's lower sole.
    tops = np.array([np.percentile(p[:, 2], 99.5) for p, _ in obs])
    floor_z = float(np.percentile(np.concatenate([p[:, 2] for p, _ in obs]), 0.5))
    ankles = [JOINT_INDEX["r_ankle"], JOINT_INDEX["l_ankle"]]

    def stature_term(X, body) -> float:
        j = forward_kinematics(X, body).joints
        top = j[:, JOINT_INDEX["head"], 2]
        sole = j[:, ankles, 2].min(axis=1) - body.foot_height
        r = np.concatenate([tops - top, floor_z - sole]) / config.stature_sd
        return config.prior_weight * float(np.mean(r**2))

    def data(X, body) -> float:
        return hull_term(X, body) + stature_term(X, body)

    def prior_term(f: dict) -> float:
        return config.prior_weight * sum((_to_u(k, f[k]) / SD[k]) ** 2 for k in FACTORS)

    def refit(X, body):
        return np.array([refine(x, p, n, body=body, limits=limits, config=refine_config, likelihood=likelihood).poses
                         for x, (p, n) in zip(X, obs)])

    X_ref = refit(X0, reference)
    d_before = hull_term(X_ref, reference)
    data_before = data(X_ref, reference)
    # Floor: where the lowest scene points are, so that a rescaled body stands on it.
    floor = float(np.percentile(np.concatenate([p[:, 2] for p, _ in obs]), 1.0))

    def rescaled(X, ratio):
        Y = X.copy()
        Y[:, 2] = floor + (Y[:, 2] - floor) * ratio
        return Y

    # 1. The stature: a 1-D search, the poses refined at every trial size.
    best = (data(X_ref, reference) + 0.0, 1.0, X_ref)
    for s in config.scale_grid:
        lo, hi = prior_range("scale", SD)
        if not lo <= s <= hi or s == 1.0:
            continue
        f = dict(neutral, scale=float(s))
        X = refit(rescaled(X_ref, s), body_from_factors(reference, f))
        j = data(X, body_from_factors(reference, f)) + prior_term(f)
        if j < best[0]:
            best = (j, float(s), X)
    # ... and halfway to each neighbour of the best.
    step = math.log(config.scale_grid[1] / config.scale_grid[0]) / 2 if len(config.scale_grid) > 1 else 0.0
    for s in (best[1] * math.exp(-step), best[1] * math.exp(step)):
        if not prior_range("scale", SD)[0] <= s <= prior_range("scale", SD)[1]:
            continue
        f = dict(neutral, scale=float(s))
        X = refit(rescaled(best[2], s / best[1]), body_from_factors(reference, f))
        j = data(X, body_from_factors(reference, f)) + prior_term(f)
        if j < best[0]:
            best = (j, float(s), X)
    f = dict(neutral, scale=best[1])
    X = best[2]
    # 2. All free factors with the poses held, then the poses again; a few rounds.
    names = [k for k in FACTORS if k in config.free]
    # The search runs in the prior's whitened coordinates (each factor's log ratio or offset over
    # its spread), so that mm offsets and ratios are steps of one scale.
    sd = np.array([SD[k] for k in names])
    bounds = [tuple(_to_u(k, b) / SD[k] for b in prior_range(k, SD)) for k in names]
    for _ in range(config.rounds):
        def J(v, X=X):
            g = dict(f, **{k: _from_u(k, x) for k, x in zip(names, v * sd)})
            return data(X, body_from_factors(reference, g)) + prior_term(g)

        v0 = np.array([_to_u(k, f[k]) for k in names]) / sd
        res = minimize(J, v0, method="L-BFGS-B", bounds=bounds, options={"maxiter": config.max_iter, "eps": 0.05})
        f = dict(f, **{k: _from_u(k, x) for k, x in zip(names, res.x * sd)})
        X = refit(X, body_from_factors(reference, f))
    # 3. Identifiability: the data's curvature along each factor (its search coordinate) against
    # the prior's.
    identified = {k: False for k in FACTORS}
    body = body_from_factors(reference, f)
    d0 = data(X, body)
    for k in names:
        h = 0.02 * (SD[k] / 0.05 if k in OFFSETS else 1.0)
        up, dn = dict(f), dict(f)
        up[k] = _from_u(k, _to_u(k, f[k]) + h)
        dn[k] = _from_u(k, _to_u(k, f[k]) - h)
        curv = (data(X, body_from_factors(reference, up)) - 2 * d0 + data(X, body_from_factors(reference, dn))) / h**2
        identified[k] = bool(curv >= config.identifiable * 2 * config.prior_weight / SD[k] ** 2)
    if not all(identified[k] for k in names):
        f = {k: (f[k] if identified[k] else neutral_value(k)) for k in FACTORS}
        body = body_from_factors(reference, f)
        X = refit(X, body)
    d_after = hull_term(X, body)
    inside = all(prior_range(k, SD)[0] - 1e-9 * abs(prior_range(k, SD)[0]) - 1e-9 <= f[k] <= prior_range(k, SD)[1] * (1 + 1e-9) + 1e-9
                 for k in FACTORS)
    factors = {k: round(f[k], 4) for k in FACTORS}
    if not inside:
        return BodyEstimate(reference, False, factors, identified, d_before, d_after, frames,
                            f"body estimate rejected: it leaves the priors' range; keeping {kept}",
                            time.perf_counter() - t0, reference, d_fit=d_after, **tags)
    # The D-fitted body's (the contact girth comes after).
    data_after = data(X, body)
    if config.accept_on == "d" and not d_after < d_before:
        return BodyEstimate(reference, False, factors, identified, d_before, d_after, frames,
                            f"body estimate rejected: it does not lower D ({d_after:.1f} >= {d_before:.1f} mm^2 per point); "
                            f"keeping {kept}", time.perf_counter() - t0, reference, d_fit=d_after, **tags)
    if config.accept_on == "data" and not data_after < data_before:
        return BodyEstimate(reference, False, factors, identified, d_before, d_after, frames,
                            f"body estimate rejected: it does not lower D with the hull's top and floor ({data_after:.1f} >= "
                            f"{data_before:.1f} mm^2 per point); keeping {kept}", time.perf_counter() - t0,
                            reference, d_fit=d_after, **tags)
    d_fit = d_after
    contact = 1.0
    if config.contact_quantile is not None and "girth" in names and identified["girth"]:
        # 4. The girth from the hull's contact points. A hull is the body plus what no camera
        # could carve away (between the legs, beside the torso, and more with fewer views: on
        # four views the girth D found was 1.3-1.6x), so D, a mean over every point, finds the
        # body too thick; where a camera's contour touches the body the hull *is* the surface.
        # The girth is scaled so that the contact_quantile-th signed distance of each part's
        # points (limbs and torso; < 0 inside) is zero: each part's radius r asks (r + q) / r,
        # and the points' count weighs the parts.
        ratios, counts = [], []
        for x, (p, _) in zip(X, obs):
            near = nearest_points(x, p, body)
            signed = np.where(near.inside, -near.distance, near.distance)
            for part in range(9):
                sd_part = signed[near.part == part]
                if len(sd_part) >= 10:
                    r = body.radii[part]
                    ratios.append(max(r + float(np.quantile(sd_part, config.contact_quantile)), 0.25 * r) / r)
                    counts.append(len(sd_part))
        if ratios:
            lo, hi = prior_range("girth", SD)
            g = min(max(f["girth"] * float(np.average(ratios, weights=counts)), lo), hi)
            # D rises (the ghost volume is no longer fitted): judged by joint error, and
            # accepted on the fit above (bench/bench_shape.py).
            contact = g / f["girth"]
            f = dict(f, girth=g)
            factors = {k: round(f[k], 4) for k in FACTORS}
            body = body_from_factors(reference, f)
            X = refit(X, body)
            d_after = hull_term(X, body)
    corrected, bias_used = correct_bias(body, config.bias_correction)
    if bias_used:
        # 5. The model's surface bias (the cylinders' arms come out long on people, whose hands
        # and tapered limbs they do not have): a fixed correction, learned held out
        # (bench/bias_correction.py), not fitted here; D rises a little, judged by joint error.
        body = corrected
        X = refit(X, body)
        d_after = hull_term(X, body)
    unseen = [k for k in names if not identified[k]]
    msg = (f"body estimated from {len(frames)} frames: stature x{f['scale']:.3f}, girth x{f['girth']:.3f}"
           + (f" ({contact:.2f} of D's, from the hull's contact points)" if contact != 1.0 else "")
           + f", D per point {d_before:.1f} -> {d_fit:.1f} mm^2 (with the hull's top and floor {data_before:.1f} -> "
             f"{data_after:.1f})"
           + (f"; kept at the prior (not seen by the hull): {', '.join(unseen)}" if unseen else "")
           + (f"; arms x{math.exp(-bias_used['upper_arm']):.3f} / x{math.exp(-bias_used['forearm']):.3f} "
              f"(the {body.model} model's bias correction)" if bias_used else ""))
    return BodyEstimate(body, True, factors, identified, d_before, d_after, frames, msg, time.perf_counter() - t0,
                        reference, contact, d_fit, bias=bias_used, **tags)


__all__ = ["BIAS_CORRECTIONS", "correct_bias", "FACTORS", "OFFSETS", "PRIOR_SD", "PRIOR_SKELETONS", "prior_sds", "prior_reference", "neutral_value", "prior_range", "CalibrateConfig", "BodyEstimate", "body_from_factors", "estimate_body"]


def calibrate_sequence(sequence, model, *, frames: tuple[int, int | None] | None = None, threads: int = 0,
                       seed: int = 0, config: CalibrateConfig | None = None, body_model: str | None = None) -> BodyEstimate:
    """Estimate the body of the person in ``sequence`` (a folder or a
    :class:`hybridtrack.sequence.Sequence`) with the motion prior ``model`` (a path or a prior)
    and the body's surface ``body_model`` (None: the prior's body's, the paper's cylinders):
    the frames ``frames = (A, B)``, at most ``config.span`` of them (default: the first), are tracked with the
    reference body (:func:`prior_reference`: the prior's body, or the population skeleton at its
    stature), self-initialised, and :func:`estimate_body` runs on that track."""
    import dataclasses
    from pathlib import Path

    from .errors import ModelFileError
    from .pipeline import FrontEnd, track
    from .prior import VQPCAPrior
    from .sequence import Sequence
    from .tracker import Tracker, TrackerConfig

    config = config or CalibrateConfig()
    seq = sequence if hasattr(sequence, "read_frame") else Sequence.open(sequence)
    if hasattr(model, "assign"):
        prior = model
    else:
        if not Path(model).exists():
            raise ModelFileError(f"{model}: model file not found (make one with 'hybridtrack train MOTION --out {model}')")
        prior = VQPCAPrior.load(model)
    reference = prior.body if getattr(prior, "body", None) is not None else BodyDimensions()
    if body_model is not None:
        reference = reference.with_model(body_model)
    # The population skeleton at the model's stature (config.prior_skeleton="population"): the
    # start track and the priors' centre.
    reference = prior_reference(reference, config)
    start, stop = frames if frames is not None else (0, None)
    stop = min(seq.n_frames, start + config.span, seq.n_frames if stop is None else stop)
    if not 0 <= start < stop:
        raise InputDataError(f"calibrate: frames {start}:{stop} are outside the sequence's 0:{seq.n_frames}")
    base = TrackerConfig()
    tracker = Tracker(dataclasses.replace(base, filter=dataclasses.replace(base.filter, method="hybrid"), threads=threads,
                                          seed=seed), prior=prior, body=reference)
    fe = FrontEnd(seq, tracker.config.silhouettes, tracker.config.hull)
    items = [(i, obs) for i, obs, _ in fe.observations(start, stop)]
    result, _ = track(items, tracker)
    observations = [(obs.points, obs.normals) for _, obs in items]
    return estimate_body(observations, result.poses, reference, config=config, threads=threads)


def save_body(estimate: BodyEstimate, path) -> None:
    """Write ``estimate.body`` as a body file (``track --body`` reads it), with the estimate's
    report under ``"estimate"``."""
    import json
    from pathlib import Path

    d = estimate.body.to_dict()
    d["estimate"] = estimate.to_dict()
    Path(path).write_text(json.dumps(d, indent=2))


def load_estimate(path) -> BodyEstimate | None:
    """The estimate :func:`save_body` wrote to ``path`` (its body, and its report if it has one);
    None when the file holds no estimate's report."""
    import json
    from pathlib import Path

    body = BodyDimensions.load(path)
    try:
        report = json.loads(Path(path).read_text()).get("estimate")
    except (OSError, ValueError, AttributeError):
        report = None
    if not isinstance(report, dict):
        return None
    try:
        return BodyEstimate(body, bool(report["accepted"]), dict(report["factors"]), dict(report["identified"]),
                            float(report["d_per_point_before"]), float(report["d_per_point_after"]),
                            list(report["frames"]), str(report["message"]), float(report["seconds"]), None,
                            prior_skeleton=str(report.get("prior_skeleton", "model")),
                            prior_sd=str(report.get("prior_sd", "literature")),
                            bias=dict(report["bias_correction"]) if isinstance(report.get("bias_correction"), dict) else {})
    except (KeyError, TypeError, ValueError):
        return None


__all__ += ["calibrate_sequence", "save_body", "load_estimate"]
