"""The tracker's optional per-frame step: its estimate refined to the frame's masks in image space.

The filter fits the model to the visual hull, whose ghost volume (few views) and losses (a limb
the masks lost in one view) the masks themselves do not share. :func:`refine_to_masks` searches
the pose whose projected model (the Rust kernel ``_core.MaskScorer``, rust/src/silhouette.rs: the
silhouette of :func:`hybridtrack.overlay.model_silhouette`, up to a pixel along the outline)
overlaps the frame's masks best,

    J(x) = (1 - b) / C sum_c IoU(S_c(x), M_c) + b min_c IoU(S_c(x), M_c)

over the cameras ``c`` whose mask is not empty (``b``: ``MaskRefineConfig.balance``; the mean
alone lets a pose give up one view for a little more in the others, which a calibration error or
one view's bad mask makes common), within the joint limits and bounds around the
filter's estimate; :meth:`hybridtrack.tracker.Tracker.step` feeds the result back (it becomes
the MAP particle and the estimate the next frame starts from). Kept apart from
:mod:`hybridtrack.silhouette_fit` (the bench's body fit and post-filter), which reaches up to the
pipeline through :mod:`hybridtrack.calibrate`: this module sits below the filter.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .body import BodyDimensions
from .errors import InputDataError

def _swap_legs(pose: np.ndarray) -> np.ndarray:
    """The pose with the two legs' angles exchanged (the abduction and twist mirrored)."""
    from .body import DOF_INDEX

    out = pose.copy()
    for a, sign in (("hip_rx", 1.0), ("hip_ry", -1.0), ("hip_rz", -1.0), ("knee_rx", 1.0)):
        r, l = DOF_INDEX["r_" + a], DOF_INDEX["l_" + a]
        out[r], out[l] = sign * pose[l], sign * pose[r]
    return out


#: ``MaskRefineConfig.mode``: off, on, or on only where the masks come from a background
#: estimated from the take (real footage without an empty plate; see the README, "Real footage").
REFINE_MODES = ("off", "on", "auto")


@dataclass(frozen=True)
class MaskRefineConfig:
    """The tracker's optional per-frame step (:meth:`hybridtrack.tracker.Tracker.step`): the
    filter's estimate refined to the frame's masks by :func:`refine_to_masks`, and fed back (it
    becomes the estimate the next frame starts from).

    ``mode``: one of :data:`REFINE_MODES`; ``"auto"`` (the default): on where the background was
    estimated from the take (real footage without an empty plate: there it lifts the projected
    model's IoU; on the renders' 7-camera studio it cost 0.3-0.5 mm of joint error on walking and
    punches, while with 3-4 cameras it helped: README, "Real footage"). :func:`hybridtrack.pipeline.track`
    decides; a tracker given masks refines unless ``"off"``. ``steps``: the pattern search's step sizes, joint
    angles in radians (the translation's is ``translation_mm`` times that, mm); at most
    ``max_iterations`` iterations per step. ``max_angle`` / ``max_translation``: how far an entry
    may move from the filter's estimate (radians / mm), within the joint limits as well.
    ``hypotheses``: the legs-swapped estimate and the previous frame's limbs tried as starts.
    ``threads``: the kernel's workers (0 = the tracker's). ``balance``: the weight ``b`` in [0, 1]
    of the worst view's IoU in the objective (the module's ``J``; 0: the views' mean alone) in
    the loop; ``after_smoother_balance``: the same after the smoother. Both 0 by default: on
    renders without a plate (ground truth) 0.5 in the loop drove the filter off (3 cameras 31 -> 57
    mm), and after the smoother it lost most of the pass's gain (3 / 4 cameras 33.2 / 36.5 mm
    against 30.8 / 25.4 with the mean); on the real take 0.5 after the smoother put every view at
    >= 0.7 on 97-100 % of the frames with seed 0, 29-36 % with seeds 1 and 2 (README, "Stable across runs"). ``after_smoother``: the written track
    (the fixed-lag smoother's, which pulls the refined poses back towards each other) refined to
    the masks once more by :func:`refine_track_to_masks` (:func:`hybridtrack.pipeline.track`),
    the filter's own estimates and the neighbouring frames' limbs as starts.
    """

    mode: str = "auto"
    steps: tuple = (0.15, 0.05, 0.02)
    max_iterations: int = 8
    translation_mm: float = 250.0
    max_angle: float = 0.8
    max_translation: float = 150.0
    hypotheses: bool = True
    threads: int = 0
    after_smoother: bool = True
    balance: float = 0.0
    after_smoother_balance: float = 0.0

    def __post_init__(self) -> None:
        if self.mode not in REFINE_MODES:
            raise InputDataError(f"MaskRefineConfig: mode must be one of {REFINE_MODES}, got {self.mode!r}")
        if not self.steps or any(not (0 < s < 1) for s in self.steps):
            raise InputDataError("MaskRefineConfig: steps must be radians in (0, 1)")
        if not (isinstance(self.max_iterations, (int, np.integer)) and self.max_iterations >= 1):
            raise InputDataError(f"MaskRefineConfig: max_iterations must be a whole number >= 1, got {self.max_iterations!r}")
        for name in ("balance", "after_smoother_balance"):
            if not (0.0 <= getattr(self, name) <= 1.0):
                raise InputDataError(f"MaskRefineConfig: {name} must be in [0, 1], got {getattr(self, name)!r}")
        if not (self.max_angle > 0 and self.max_translation > 0 and self.translation_mm > 0):
            raise InputDataError("MaskRefineConfig: max_angle, max_translation and translation_mm must be > 0")


#: ``MaskChoiceConfig.mode``: off, on, or on only where the frame has few views (``max_views``).
CHOICE_MODES = ("off", "on", "auto")


@dataclass(frozen=True)
class MaskChoiceConfig:
    """The hybrid filter's choice among its particles by the masks, in the frames where it
    sampled (:meth:`hybridtrack.tracker.Tracker.step`, :func:`choose_by_masks`): with few
    cameras the visual hull has ghost volume that a wrong pose fits as well as the true one (the
    same D), but a pose in a ghost leaves true mask pixels uncovered, so the projected model's
    IoU against the masks can tell them apart.

    ``mode``: one of :data:`CHOICE_MODES`; ``"auto"`` (the default): on where the frame's masks
    have at most ``max_views`` non-empty views (3: on the robustness bench it paid with 3 cameras,
    not with 4; README, robustness section, item 23); :func:`hybridtrack.pipeline.track` then
    keeps the take's masks for it. ``tolerance``: the candidates are the particles whose D is at
    most ``1 + tolerance`` times the lowest; of them the one with the highest mean IoU is the
    estimate (the weights, and so the particle set, are unchanged). ``refine``: then
    :func:`refine_to_masks` from the ``refine`` best candidates by IoU, each a start, the highest
    refined IoU kept (0: none). ``each_frame``: where it applies, every frame's estimate is also
    refined to the masks (:func:`refine_to_masks` with the tracker's ``refine_masks`` settings, as
    ``refine_masks.mode="on"`` does on every take). ``threads``: the kernel's workers (0 = the
    tracker's)."""

    mode: str = "auto"
    max_views: int = 3
    tolerance: float = 0.1
    refine: int = 0
    each_frame: bool = True
    #: Where it applies, the previous frame's whole estimate is one more start of the refinement.
    previous_start: bool = True
    threads: int = 0

    def __post_init__(self) -> None:
        if self.mode not in CHOICE_MODES:
            raise InputDataError(f"MaskChoiceConfig: mode must be one of {CHOICE_MODES}, got {self.mode!r}")
        if not self.tolerance >= 0 or self.refine < 0 or self.max_views < 1:
            raise InputDataError("MaskChoiceConfig: tolerance and refine must be >= 0, max_views >= 1")

    def applies(self, frame_masks: "FrameMasks") -> bool:
        """Whether the choice runs on a frame with these masks."""
        return self.mode == "on" or (self.mode == "auto" and int(frame_masks.used.sum()) <= self.max_views)

    def refines(self, frame_masks: "FrameMasks") -> bool:
        """Whether that frame's estimate is refined to its masks (``each_frame``)."""
        return self.each_frame and self.applies(frame_masks)

    def wanted(self, n_cameras: int) -> bool:
        """Whether a take with ``n_cameras`` cameras needs its masks kept for the choice."""
        return self.mode == "on" or (self.mode == "auto" and n_cameras <= self.max_views)


class FrameMasks:
    """One frame's masks ready for the kernel (``hybridtrack._core.MaskScorer``): ``masks``
    (camera name -> mask, non-zero = in, at ``scales[name]`` of the camera's image size, e.g. a
    :class:`hybridtrack.overlay.MaskStore`'s), for the cameras of ``rig``. Views whose mask is
    empty are kept but left out of the mean (:meth:`score`)."""

    def __init__(self, rig, masks: dict, scales: dict | None = None):
        from . import _core

        names = [n for n in masks if masks[n] is not None]
        if not names:
            raise InputDataError("mask refinement: no masks for this frame")
        cams = [rig[n] for n in names]
        arrays, sc = [], []
        for n, cam in zip(names, cams):
            m = np.asarray(masks[n])
            if m.ndim != 2:
                raise InputDataError(f"mask refinement: camera {n!r}'s mask has shape {m.shape}, expected (h, w)")
            if cam.size is None:
                raise InputDataError(f"mask refinement: camera {n!r} has no image size")
            s = float(scales[n]) if scales and n in scales else m.shape[0] / cam.size[1]
            arrays.append(np.ascontiguousarray(m > 0, dtype=np.uint8))
            sc.append(s)
        self.names = tuple(names)
        self.scorer = _core.MaskScorer(np.stack([c.K for c in cams]), np.stack([c.dist for c in cams]),
                                       np.stack([c.R for c in cams]), np.stack([c.T for c in cams]),
                                       np.asarray(sc, dtype=np.float64), arrays)
        self.used = np.asarray(self.scorer.areas) > 0

    def iou(self, poses, body: BodyDimensions, threads: int = 1, base=None) -> np.ndarray:
        """IoU ``(P, V)`` of the model at ``poses (P, 25)`` with each view's mask; ``base (25,)``:
        a pose whose parts most of them share, drawn once (the same numbers, faster)."""
        P = np.ascontiguousarray(np.asarray(poses, dtype=np.float64).reshape(-1, 25))
        b = None if base is None else np.ascontiguousarray(base, dtype=np.float64)
        return self.scorer.iou(P, body.to_array(), threads, b)

    def score(self, poses, body: BodyDimensions, threads: int = 1, base=None, balance: float = 0.0) -> np.ndarray:
        """The module's ``J`` for one frame, ``(P,)``: the mean IoU over the views with a non-empty
        mask, and with ``balance`` b > 0, ``(1 - b) mean + b min`` over them."""
        if not self.used.any():
            return np.zeros(len(np.asarray(poses).reshape(-1, 25)))
        v = self.iou(poses, body, threads, base)[:, self.used]
        return v.mean(axis=1) if not balance else (1.0 - balance) * v.mean(axis=1) + balance * v.min(axis=1)


def mask_source(store, rig):
    """A function ``frame -> FrameMasks | None`` over a :class:`hybridtrack.overlay.MaskStore`
    (``None`` where the frame has no masks), as :func:`hybridtrack.pipeline.track` takes it."""

    def masks_for(frame: int):
        ms = {c.name: store.get(int(frame), c.name) for c in rig}
        ms = {n: m for n, m in ms.items() if m is not None}
        if not ms:
            return None
        return FrameMasks(rig, ms, {n: store.scale(n) for n in ms})

    return masks_for


def refine_to_masks(x0, frame_masks: FrameMasks, body: BodyDimensions, limits=None,
                    config: MaskRefineConfig | None = None, previous=None, threads: int = 1,
                    shared_base: bool = True, extra_starts=()) -> tuple[np.ndarray, dict]:
    """The pose ``x0 (25,)`` refined to one frame's masks: a pattern search that maximises the
    module's ``J`` (the mean IoU over the views), within the joint ``limits`` and ``config``'s
    bounds around ``x0``. Each iteration scores every entry's ``+-step`` candidates in one call
    of the kernel (50 poses), then takes the better of the best single move and all improving
    moves at once; the step shrinks through ``config.steps`` when nothing improves.
    ``previous``: the last frame's pose, whose limbs are tried as a start (with
    ``config.hypotheses``, as is the legs-swapped ``x0``). Returns ``(pose, info)``, ``info``
    with ``iou_before``, ``iou_after`` (``J``, with ``config.balance``) and ``evaluations``. ``shared_base``: the candidates' unchanged
    parts are drawn once per iteration (the kernel's ``base``; the same result, ~2.5x less CPU;
    False only to measure that)."""
    from .body import JointLimits

    c = config or MaskRefineConfig()
    lim = limits or JointLimits()
    x0 = np.asarray(x0, dtype=np.float64)
    if x0.shape != (25,) or not np.all(np.isfinite(x0)):
        raise InputDataError(f"mask refinement: the pose must be 25 finite numbers, got shape {x0.shape}")
    is_t = np.zeros(25, bool)
    is_t[:3] = True
    reach = np.where(is_t, c.max_translation, c.max_angle)
    lo = np.maximum(np.asarray(lim.lower), x0 - reach)
    hi = np.minimum(np.asarray(lim.upper), x0 + reach)
    x0c = np.clip(x0, lo, hi)
    starts = [x0c]
    if c.hypotheses:
        starts.append(np.clip(_swap_legs(x0), lo, hi))
        if previous is not None and np.all(np.isfinite(previous)):
            starts.append(np.clip(np.concatenate([x0[:6], np.asarray(previous)[6:]]), lo, hi))
    # Further starts (``extra_starts``: poses (25,), e.g. the previous frame's whole estimate).
    starts += [np.clip(np.asarray(x, dtype=np.float64), lo, hi) for x in extra_starts if np.all(np.isfinite(x))]
    s0 = frame_masks.score(np.stack(starts), body, threads, balance=c.balance)
    n_eval = len(starts)
    before = float(s0[0])
    k = int(np.argmax(s0))
    best_x, best = (starts[k], float(s0[k])) if s0[k] > before + 1e-6 else (x0c, before)
    eye = np.eye(25)
    for step in c.steps:
        d = step * np.where(is_t, c.translation_mm, 1.0)
        for _ in range(c.max_iterations):
            cand = np.concatenate([best_x + eye * d, best_x - eye * d])
            cand = np.clip(cand, lo, hi)
            v = frame_masks.score(cand, body, threads, base=best_x if shared_base else None, balance=c.balance)
            n_eval += len(cand)
            gain = v - best
            # per entry, its better direction
            up, down = gain[:25], gain[25:]
            direction = np.where(up >= down, 1, -1)
            g = np.maximum(up, down)
            improving = g > 1e-6
            if not improving.any():
                break
            single = int(np.argmax(gain))
            moves = [cand[single]]
            if improving.sum() > 1:
                combined = best_x.copy()
                idx = np.nonzero(improving)[0]
                combined[idx] = np.where(direction[idx] > 0, cand[idx, idx], cand[25 + idx, idx])
                moves.append(combined)
            vm = frame_masks.score(np.stack(moves), body, threads, balance=c.balance) if len(moves) > 1 else np.array([v[single]])
            n_eval += len(moves) if len(moves) > 1 else 0
            j = int(np.argmax(vm))
            best_x, best = moves[j], float(vm[j])
    return best_x, {"iou_before": before, "iou_after": best, "evaluations": n_eval}


def choose_by_masks(X, d, frame_masks: FrameMasks, body: BodyDimensions, config: MaskChoiceConfig,
                    limits=None, refine_config: MaskRefineConfig | None = None,
                    threads: int = 1) -> tuple[np.ndarray, int, dict]:
    """Of the particles ``X (N, 25)`` with D ``d (N,)``, the one to be the frame's estimate by
    :class:`MaskChoiceConfig`: those with D within ``1 + tolerance`` of the lowest, the highest
    mean IoU against ``frame_masks`` (ties: the lower D); with ``config.refine``, refined to the
    masks (:func:`refine_to_masks`) from that many of the best. Returns ``(pose (25,), its row in
    X or -1 if refined, info)``, ``info`` with the candidates' ``iou`` and the chosen ``iou_after``."""
    X = np.asarray(X, dtype=np.float64)
    d = np.asarray(d, dtype=np.float64)
    cand = np.nonzero(d <= (1.0 + config.tolerance) * d.min())[0]
    iou = frame_masks.score(X[cand], body, threads)
    order = cand[np.lexsort((d[cand], -iou))]
    k = int(order[0])
    best, best_iou = X[k], float(iou[np.searchsorted(cand, k)])
    info = {"candidates": len(cand), "iou": iou, "iou_after": best_iou}
    if config.refine:
        rc = refine_config or MaskRefineConfig()
        for j in order[: config.refine]:
            x, r = refine_to_masks(X[j], frame_masks, body, limits, rc, threads=threads)
            if r["iou_after"] > info["iou_after"]:
                best, info["iou_after"], k = x, r["iou_after"], -1
    return best, k, info



#: The limbs' pose entries (right arm, left arm, right leg, left leg): what a neighbouring
#: frame's pose lends as a start, one limb at a time.
LIMB_SLICES = (slice(6, 10), slice(10, 14), slice(14, 18), slice(18, 22))


def _donor_starts(x: np.ndarray, donor: np.ndarray) -> list:
    """``x`` with every limb and the head from ``donor`` (its own root), and with each limb alone from it."""
    out = [np.concatenate([x[:6], donor[6:]])]
    for sl in LIMB_SLICES:
        y = x.copy()
        y[sl] = donor[sl]
        out.append(y)
    return out


def refine_track_to_masks(poses, masks_for, frames, body: BodyDimensions, limits=None,
                          config: MaskRefineConfig | None = None, alternatives=(), threads: int = 1):
    """A whole track ``poses (T, 25)`` (frames ``frames``) refined to its masks, frame by frame
    with the neighbours' help: ``masks_for(frame) -> FrameMasks | None`` (:func:`mask_source`).

    Forward: each frame starts from the best-scoring of its own pose, the ``alternatives``'
    (tracks ``(T, 25)`` of the same frames, e.g. the filter's own estimates before a smoother)
    and the previous frame's refined limbs (all at once, and each limb alone, on the frame's own
    root), and is refined by :func:`refine_to_masks` from there (the previous refined pose as its
    ``previous``). Backward: the next frame's refined limbs are tried the same way, and a start
    that scores better than the frame's refined pose is refined and kept if it ends better. So a
    frame whose filter took the wrong branch (a leg on the other side, an arm folded) takes its
    neighbour's, and no frame ends below its best start. Frames without masks or pose are kept.
    Returns ``(poses (T, 25), info)``, ``info``: ``iou_before`` / ``iou_after`` per frame (NaN
    without masks), ``changed`` (frames whose pose moved), ``evaluations``."""
    c = config or MaskRefineConfig()
    X = np.array(poses, dtype=np.float64).reshape(-1, 25)
    alts = [np.asarray(a, dtype=np.float64).reshape(-1, 25) for a in alternatives]
    if any(len(a) != len(X) for a in alts):
        raise InputDataError("refine_track_to_masks: every alternative track must have the track's frames")
    frames = [int(f) for f in frames]
    if len(frames) != len(X):
        raise InputDataError(f"refine_track_to_masks: {len(frames)} frames for {len(X)} poses")
    T = len(X)
    out = X.copy()
    before = np.full(T, np.nan)
    after = np.full(T, np.nan)
    fm = [None] * T
    n_eval = 0
    ok = np.isfinite(X).all(axis=1)
    for t in range(T):
        if not ok[t]:
            continue
        m = masks_for(frames[t])
        if m is None or not m.used.any():
            continue
        fm[t] = m
        starts = [X[t]] + [a[t] for a in alts if np.isfinite(a[t]).all()]
        prev = out[t - 1] if t > 0 and fm[t - 1] is not None else None
        if prev is not None:
            starts += _donor_starts(X[t], prev)
        s = m.score(np.stack(starts), body, threads, balance=c.balance)
        n_eval += len(starts)
        before[t] = s[0]
        x, info = refine_to_masks(starts[int(np.argmax(s))], m, body, limits, c, previous=prev, threads=threads)
        n_eval += info["evaluations"]
        out[t], after[t] = x, info["iou_after"]
    for t in range(T - 2, -1, -1):
        if fm[t] is None or fm[t + 1] is None:
            continue
        starts = _donor_starts(out[t], out[t + 1])
        s = fm[t].score(np.stack(starts), body, threads, balance=c.balance)
        n_eval += len(starts)
        k = int(np.argmax(s))
        if s[k] > after[t] + 1e-6:
            x, info = refine_to_masks(starts[k], fm[t], body, limits, c, previous=out[t + 1], threads=threads)
            n_eval += info["evaluations"]
            if info["iou_after"] > after[t]:
                out[t], after[t] = x, info["iou_after"]
    changed = int(np.sum(np.any(np.abs(out - X) > 1e-12, axis=1)))
    return out, {"iou_before": before, "iou_after": after, "changed": changed, "evaluations": n_eval}


__all__ = ["CHOICE_MODES", "FrameMasks", "LIMB_SLICES", "MaskChoiceConfig", "MaskRefineConfig", "REFINE_MODES",
           "choose_by_masks", "mask_source", "refine_to_masks", "refine_track_to_masks"]
