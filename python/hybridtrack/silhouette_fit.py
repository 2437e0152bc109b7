"""The body's size fitted in image space: the factors whose projected model best overlaps the masks.

A visual hull from few views is fatter than the person (the ghost volume between the views'
cones), so a body estimated from the hull's points fills that volume (on the Pose2Sim demo,
four views: stature x1.23-1.34, girth x1.33). The masks themselves do not have that bias: each
is the person's outline in one view. :func:`fit_body_to_masks` takes a track's poses and the
masks of ``K`` frames and searches the body's size factors that maximise the mean IoU of the
projected model (:func:`hybridtrack.overlay.model_silhouette`) against the masks over those
frames and cameras:

    J(f) = 1 / (K C) sum_{t, c} IoU(S_c(pose_t, body(f)), M_{t, c})

with ``f`` the factors of :data:`FIT_FACTORS`: ``scale`` (stature: every length and radius, via
:func:`hybridtrack.calibrate.body_from_factors`), then a radius multiplier per group
(``torso``: the torso's two semi-axes; ``arms``; ``legs``; ``head``). The poses stay fixed, so a
change of stature moves the joints of a pose tracked with another body: fit, then track again
with the fitted body (the bench does). The search is a coordinate descent on a log grid that
halves its step when no factor improves (``J`` is piecewise constant in the pixels; gradients
do not exist). Cost: ``K x C`` model renderings per evaluation, at the masks' resolution.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import cv2
import numpy as np

from .body import BodyDimensions
from .errors import InputDataError
from .mask_refine import _swap_legs
from .overlay import model_silhouette

#: The fitted factors, in the order the search visits them.
FIT_FACTORS = ("scale", "torso", "arms", "legs", "head")
#: Radius indices (into :attr:`BodyDimensions.radii`) of each radius group.
_GROUPS = {"torso": (0,), "arms": (1, 2, 3, 4), "legs": (5, 6, 7, 8), "head": (9,)}


@dataclass(frozen=True)
class SilhouetteFitConfig:
    """Parameters of :func:`fit_body_to_masks`.

    ``frames``: how many of the track's frames are used (spread evenly over it). ``bounds``:
    each factor's range (ratios). ``step``: the first step of the search, in log ratio
    (0.08 = 8 %); ``min_step``: it stops below this; ``max_rounds``: at most this many sweeps.
    """

    frames: int = 12
    bounds: dict = field(default_factory=lambda: {"scale": (0.85, 1.25), "torso": (0.6, 1.8), "arms": (0.6, 2.0),
                                                    "legs": (0.6, 2.0), "head": (0.7, 1.5)})
    step: float = 0.08
    min_step: float = 0.01
    max_rounds: int = 12

    def __post_init__(self) -> None:
        if not (isinstance(self.frames, (int, np.integer)) and self.frames >= 1):
            raise InputDataError(f"SilhouetteFitConfig: frames must be a whole number >= 1, got {self.frames!r}")
        if not (0 < self.min_step <= self.step < 1):
            raise InputDataError("SilhouetteFitConfig: need 0 < min_step <= step < 1")
        for k in FIT_FACTORS:
            lo, hi = self.bounds.get(k, (None, None))
            if lo is None or not (0 < lo <= 1 <= hi):
                raise InputDataError(f"SilhouetteFitConfig: bounds[{k!r}] must be (lo, hi) with 0 < lo <= 1 <= hi")


@dataclass
class SilhouetteFit:
    """The result: ``body``, its ``factors``, the mean IoU before and after over the fit's
    frames (``iou_before``, ``iou_after``), the ``frames`` used and ``evaluations`` made."""

    body: BodyDimensions
    factors: dict
    iou_before: float
    iou_after: float
    frames: list
    evaluations: int

    @property
    def message(self) -> str:
        f = ", ".join(f"{k} x{v:.3f}" for k, v in self.factors.items())
        return (f"body fitted to the masks of {len(self.frames)} frames: {f}; mean IoU {self.iou_before:.3f} -> "
                f"{self.iou_after:.3f}")

    def to_dict(self) -> dict:
        return {"message": self.message, "factors": dict(self.factors), "iou_before": self.iou_before,
                "iou_after": self.iou_after, "frames": list(self.frames), "evaluations": self.evaluations}


def body_with_factors(reference: BodyDimensions, factors: dict) -> BodyDimensions:
    """``reference`` scaled by ``factors["scale"]`` (:func:`hybridtrack.calibrate.body_from_factors`)
    and its radius groups multiplied by ``factors["torso" | "arms" | "legs" | "head"]`` (missing = 1)."""
    from .calibrate import body_from_factors

    body = body_from_factors(reference, {"scale": float(factors.get("scale", 1.0))})
    radii = list(body.radii)
    for g, idx in _GROUPS.items():
        for i in idx:
            radii[i] *= float(factors.get(g, 1.0))
    return replace(body, radii=tuple(radii), torso_radius_y=body.torso_radius_y * float(factors.get("torso", 1.0)))


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    union = np.count_nonzero(a | b)
    return float(np.count_nonzero(a & b) / union) if union else float("nan")


def mean_model_iou(poses, masks: list[dict], rig, body: BodyDimensions) -> float:
    """Eq. J of the module: the mean over frames ``t`` and the cameras of ``masks[t]``
    (``name -> uint8 mask``, any resolution) of the IoU of the model at ``poses[t]`` with the mask."""
    vals = []
    for pose, ms in zip(poses, masks):
        for name, m in ms.items():
            cam = rig[name]
            s = m.shape[0] / cam.size[1]
            model = model_silhouette(pose, cam, body, s)
            if model.shape != m.shape:
                model = cv2.resize(model, (m.shape[1], m.shape[0]), interpolation=cv2.INTER_NEAREST)
            v = _iou(model > 0, m > 0)
            if np.isfinite(v):
                vals.append(v)
    if not vals:
        raise InputDataError("silhouette fit: no frame with a finite pose and a non-empty mask")
    return float(np.mean(vals))


def fit_body_to_masks(poses, masks: list[dict], rig, reference: BodyDimensions,
                      config: SilhouetteFitConfig | None = None) -> SilhouetteFit:
    """Fit :data:`FIT_FACTORS` of ``reference`` so the model at ``poses (T, 25)`` overlaps
    ``masks`` (a list of ``T`` dicts ``camera name -> mask``) best (the module's ``J``), on
    ``config.frames`` of the frames with a finite pose, spread evenly."""
    c = config or SilhouetteFitConfig()
    poses = np.asarray(poses, dtype=np.float64)
    if poses.ndim != 2 or len(poses) != len(masks):
        raise InputDataError(f"silhouette fit: {len(masks)} mask sets for poses of shape {poses.shape}")
    ok = [t for t in range(len(poses)) if np.all(np.isfinite(poses[t])) and masks[t]]
    if not ok:
        raise InputDataError("silhouette fit: no frame with a finite pose and masks")
    pick = [ok[int(round(k))] for k in np.linspace(0, len(ok) - 1, min(c.frames, len(ok)))]
    pick = sorted(set(pick))
    P = poses[pick]
    M = [{n: np.asarray(m) > 0 for n, m in masks[t].items()} for t in pick]
    M = [{n: m.astype(np.uint8) * np.uint8(255) for n, m in ms.items()} for ms in M]
    f = {k: 1.0 for k in FIT_FACTORS}
    n_eval = 0

    def score(fac):
        nonlocal n_eval
        n_eval += 1
        return mean_model_iou(P, M, rig, body_with_factors(reference, fac))

    best = before = score(f)
    step = c.step
    rounds = 0
    while step >= c.min_step and rounds < c.max_rounds:
        rounds += 1
        improved = False
        for k in FIT_FACTORS:
            lo, hi = c.bounds[k]
            for direction in (1.0, -1.0):
                moved = False
                while True:
                    v = float(np.clip(f[k] * np.exp(direction * step), lo, hi))
                    if v == f[k]:
                        break
                    trial = {**f, k: v}
                    s = score(trial)
                    if s > best + 1e-6:
                        f, best, moved, improved = trial, s, True, True
                    else:
                        break
                if moved:
                    break
        if not improved:
            step /= 2.0
    return SilhouetteFit(body_with_factors(reference, f), {k: round(v, 4) for k, v in f.items()}, before, best,
                         [int(t) for t in pick], n_eval)


def disagreement(model: np.ndarray, mask: np.ndarray, near: float = 0.02) -> dict:
    """Where a model silhouette and a mask (same shape, non-zero = in) disagree: ``iou``;
    ``missed`` the mask's pixels outside the model, as a fraction of the mask, split into
    ``missed_near`` (within ``near`` of the image height of the model: the model too thin or a
    little off) and the rest (``missed_far``: a part the model does not have there, e.g. a limb
    elsewhere, or a false region of the mask); ``extra`` the model's pixels outside the mask, as a
    fraction of the model, split likewise by the distance to the mask (``extra_far``: a model
    part where the mask has nothing, e.g. a part the mask lost, or a misplaced limb)."""
    a, b = np.asarray(model) > 0, np.asarray(mask) > 0
    if a.shape != b.shape:
        raise InputDataError(f"disagreement: shapes {a.shape} and {b.shape}")
    r = max(1, int(round(near * a.shape[0])))
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
    a_grown = cv2.dilate(a.view(np.uint8), k).view(bool)
    b_grown = cv2.dilate(b.view(np.uint8), k).view(bool)
    na, nb = max(1, np.count_nonzero(a)), max(1, np.count_nonzero(b))
    missed, extra = b & ~a, a & ~b
    return {"iou": _iou(a, b), "missed": np.count_nonzero(missed) / nb,
            "missed_near": np.count_nonzero(missed & a_grown) / nb, "missed_far": np.count_nonzero(missed & ~a_grown) / nb,
            "extra": np.count_nonzero(extra) / na, "extra_near": np.count_nonzero(extra & b_grown) / na,
            "extra_far": np.count_nonzero(extra & ~b_grown) / na}



@dataclass(frozen=True)
class PoseRefineConfig:
    """Parameters of :func:`refine_poses_to_masks`.

    ``steps``: the coordinate search's step per round, joint angles in radians (the translation's
    step is ``translation_mm`` times that, in mm per radian of step); at most ``max_sweeps``
    sweeps over the 25 entries per step. ``max_angle`` /
    ``max_translation``: how far an entry may move from the tracked pose (radians / mm): the
    refinement corrects the filter's estimate, it does not search anew. ``hypotheses``: before
    the search, the pose with the legs swapped and the previous frame's refined limbs are tried
    as starts (the filter's legs crossed over, or one frame late).
    """

    steps: tuple = (0.15, 0.05)
    max_sweeps: int = 3
    translation_mm: float = 250.0
    max_angle: float = 0.8
    max_translation: float = 150.0
    hypotheses: bool = True

    def __post_init__(self) -> None:
        if not self.steps or any(not (0 < s < 1) for s in self.steps):
            raise InputDataError("PoseRefineConfig: steps must be radians in (0, 1)")
        if not (self.max_angle > 0 and self.max_translation > 0 and self.translation_mm > 0):
            raise InputDataError("PoseRefineConfig: max_angle, max_translation and translation_mm must be > 0")


def refine_poses_to_masks(poses, masks: list[dict], rig, body: BodyDimensions, limits=None,
                          config: PoseRefineConfig | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each tracked pose ``poses (T, 25)`` refined to its frame's masks (``masks[t]``: camera
    name -> mask): a coordinate search on the 25 entries that maximises the frame's mean IoU
    over its cameras (the module's ``J`` for one frame), within the joint ``limits``
    (:class:`hybridtrack.body.JointLimits`, default) and ``config``'s bounds around the tracked
    pose. A post-filter in image space: the filter's hull likelihood does not see a limb the
    hull lost, the masks' outline does. Returns ``(refined (T, 25), iou_before (T,),
    iou_after (T,))``; a frame without a finite pose or masks stays as it is (IoU ``nan``)."""
    from .body import JointLimits

    c = config or PoseRefineConfig()
    lim = limits or JointLimits()
    lo, hi = np.asarray(lim.lower), np.asarray(lim.upper)
    poses = np.asarray(poses, dtype=np.float64)
    if poses.ndim != 2 or len(poses) != len(masks):
        raise InputDataError(f"pose refinement: {len(masks)} mask sets for poses of shape {poses.shape}")
    out = poses.copy()
    before = np.full(len(poses), np.nan)
    after = np.full(len(poses), np.nan)
    is_t = np.zeros(poses.shape[1], bool)
    is_t[:3] = True
    prev = None
    for t in range(len(poses)):
        ms = {n: (np.asarray(m) > 0).astype(np.uint8) * np.uint8(255) for n, m in masks[t].items()}
        if not ms or not np.all(np.isfinite(poses[t])):
            prev = None
            continue
        x0 = poses[t]
        reach = np.where(is_t, c.max_translation, c.max_angle)
        lo_t, hi_t = np.maximum(lo, x0 - reach), np.minimum(hi, x0 + reach)

        def score(x):
            return mean_model_iou(x[None], [ms], rig, body)

        best_x, best = x0.copy(), score(x0)
        before[t] = best
        if c.hypotheses:
            starts = [_swap_legs(x0)]
            if prev is not None:
                starts.append(np.concatenate([x0[:6], prev[6:]]))
            for x in starts:
                x = np.clip(x, lo_t, hi_t)
                v = score(x)
                if v > best + 1e-6:
                    best_x, best = x, v
        for step in c.steps:
            improved, sweeps = True, 0
            while improved and sweeps < c.max_sweeps:
                improved, sweeps = False, sweeps + 1
                for k in range(len(x0)):
                    d = step * (c.translation_mm if is_t[k] else 1.0)
                    for sgn in (1.0, -1.0):
                        v_k = float(np.clip(best_x[k] + sgn * d, lo_t[k], hi_t[k]))
                        if v_k == best_x[k]:
                            continue
                        x = best_x.copy()
                        x[k] = v_k
                        v = score(x)
                        if v > best + 1e-6:
                            best_x, best, improved = x, v, True
                            break
        # (a frame's search: at most len(steps) * max_sweeps * 50 evaluations of 4 renders)
        out[t], after[t], prev = best_x, best, best_x
    return out, before, after


__all__ = ["FIT_FACTORS", "SilhouetteFit", "SilhouetteFitConfig", "body_with_factors", "disagreement", "fit_body_to_masks",
           "mean_model_iou", "PoseRefineConfig", "refine_poses_to_masks"]
