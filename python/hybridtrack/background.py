"""The empty scene estimated from the take itself, for sequences recorded without one.

Real recordings seldom start before the person walks in: there is no ``background/`` folder.
The background is then estimated per camera from the sequence's own frames, per pixel:

1. ``K`` frames sampled evenly over the take (at most ``max_frames``), reduced to at most
   ``vote_height`` pixels high (a quarter of the demo's 1920).
2. ``method="mode"`` (the default): the pixel's **densest value**. For each sampled value
   ``v_t`` count the frames within ``tol`` of it, ``n_t = #{s : d(v_s, v_t) <= tol}`` (``d``
   the luma-weighted mean absolute channel difference; ``tol = max(tolerance, noise_k *
   sigma)``, ``sigma`` the median distance between consecutive frames, the camera's noise); the
   plate is the mean of the values within ``tol`` of the ``v_t`` with the largest ``n_t``. The
   empty scene is one sharp cluster (the same value whenever it is uncovered, up to noise) while
   the person's values at that pixel spread over skin, clothes and shading, so the background
   can win even where the person covers the pixel in most frames. ``method="median"``: the
   plain per-pixel temporal median, which bakes the person in wherever he stays more than half
   of the take. Measured on a noise-free render (3 views, 160 x 120, 60 frames, on the pixels
   the person covers in up to half of the frames): walking, the mode's plate is off by 0.3 grey
   levels where the median's is off by 3.6 in the worst view; boxing on the spot, 5.6-9.8
   against 7.8-13.8; on the Pose2Sim demo the median's plates hold a
   ghost of the torso in every view, the mode's only where he never moves away (his standing
   foot, his hips).
3. The person's pixels left out: each sampled frame's pixels farther than ``threshold_k * tol``
   from that first plate, dilated by ``margin`` of the image height (at least 2 pixels), are
   masked; the plate is re-estimated at full resolution as the mean of the frames' remaining
   pixels. A pixel masked in every frame keeps the first plate's value
   (:attr:`BackgroundEstimate.unseen_fraction` says how many).
4. "Cleaned" frames, the sampled frames with the person's regions replaced by the plate, stand
   in for the empty-scene recording: :class:`~hybridtrack.silhouettes.BackgroundModel` learns
   its per-pixel mixtures from them, so it sees the scene's real flicker and compression noise
   and never the person. A bystander who stands still is part of the densest value, hence of
   the background.
5. Known person regions (``exclude``, e.g. the projected model of a first track, dilated:
   :func:`person_regions_from_track`): a person who stays in one place for most of the take is
   the densest value there, and the plate holds a ghost of him (on the Pose2Sim demo his torso
   and shorts, in all four views: the same 3-D place, so the views' agreement cannot tell it
   from him). Given where he is in each sampled frame, those pixels are left out of the vote
   and of step 3, and the cleaned frames replace them; pixels covered in every sampled frame are
   inpainted from around them (a guess at the scene that at least differs from the person).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import cv2
import numpy as np

from .errors import SequenceError

_METHODS = ("mode", "median")


class BackgroundEstimateError(SequenceError):
    """The take cannot give its own background (too few frames, or frames that cannot be read)."""


@dataclass(frozen=True)
class BackgroundEstimateConfig:
    """Parameters of :func:`estimate_background`.

    ``method``: ``"mode"`` (densest value per pixel) or ``"median"``. ``max_frames``: frames
    sampled evenly over the take (more cost time linearly, the mode's counting quadratically:
    60 frames at 272 x 480 take about 1 s).
    ``min_frames``: a shorter take raises :class:`BackgroundEstimateError` (a person who moves
    cannot uncover the scene in a handful of frames). ``vote_height``: the per-pixel vote's
    image height (the re-estimate in step 3 is at full resolution). ``tolerance``:
    grey levels (the luma-weighted mean of the channels' absolute differences) for "the same
    value"; with ``tolerance_from_noise`` at least ``noise_k`` times the camera's noise (the
    median distance between consecutive frames). ``threshold_k``: step 3's threshold for "the
    person", in tolerances; the cleaned frames replace only pixels at least ``clean_min`` grey
    levels off as well (measured on the Pose2Sim demo: replacing everything above 3.75 there made
    its flickering walkway "still" to the subtractor, and large false blobs followed), and only
    in the frame's large regions (``region_min_area`` of the image), closed by a disc of
    ``region_close`` of the image height and filled, so clothes that match the scene inside the
    person's outline are replaced too and specks are not. ``margin``: dilation of the person's
    pixels in step 3, as a fraction of the image height (the boundary's blur and the vote's
    coarse resolution).
    ``clean_frames``: how many cleaned frames :meth:`BackgroundEstimate.frames` gives.
    """

    method: str = "mode"
    max_frames: int = 60
    min_frames: int = 10
    vote_height: int = 480
    tolerance: float = 2.5
    tolerance_from_noise: bool = True
    noise_k: float = 2.5
    threshold_k: float = 1.5
    clean_min: float = 8.0
    region_min_area: float = 0.001
    region_close: float = 0.03
    margin: float = 0.004
    clean_frames: int = 20

    def __post_init__(self) -> None:
        from .errors import InputDataError

        def bad(msg):
            raise InputDataError(f"BackgroundEstimateConfig: {msg}")

        if self.method not in _METHODS:
            bad(f"method must be one of {_METHODS}, got {self.method!r}")
        for name in ("max_frames", "min_frames", "clean_frames", "vote_height"):
            v = getattr(self, name)
            if not (isinstance(v, (int, np.integer)) and v >= 0):
                bad(f"{name} must be a whole number >= 0, got {v!r}")
        if self.min_frames < 2 or self.max_frames < self.min_frames:
            bad(f"need 2 <= min_frames <= max_frames, got {self.min_frames}, {self.max_frames}")
        if self.clean_frames < 1:
            bad("clean_frames must be >= 1")
        if self.vote_height < 16:
            bad(f"vote_height must be >= 16 pixels, got {self.vote_height}")
        if not (0.0 <= self.margin < 0.1):
            bad(f"margin must lie in [0, 0.1) of the image height, got {self.margin}")
        if not (self.tolerance > 0 and self.noise_k > 0):
            bad("tolerance and noise_k must be > 0")


def sample_indices(n_frames: int, max_frames: int) -> np.ndarray:
    """``min(n_frames, max_frames)`` frame indices spread evenly over ``0 .. n_frames - 1``."""
    k = min(n_frames, max_frames)
    return np.unique(np.round(np.linspace(0, n_frames - 1, k)).astype(int))


def _reduce(img: np.ndarray, scale: float) -> np.ndarray:
    if scale == 1.0:
        return img
    h, w = img.shape[:2]
    return cv2.resize(img, (max(1, int(round(w * scale))), max(1, int(round(h * scale)))), interpolation=cv2.INTER_AREA)


def plate_median(stack: np.ndarray) -> np.ndarray:
    """Per-pixel temporal median of ``stack (K, h, w, 3)`` uint8 -> (h, w, 3) float32."""
    return np.median(stack, axis=0).astype(np.float32)


def _distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Colour distance of two BGR uint8 images, (h, w) uint8: the channels' absolute differences
    weighted like luma (0.114 B + 0.587 G + 0.299 R), i.e. about their mean."""
    return cv2.cvtColor(cv2.absdiff(a, b), cv2.COLOR_BGR2GRAY)


def plate_mode(stack: np.ndarray, tolerance: float, valid: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The densest value of each pixel of ``stack (K, h, w, 3)`` BGR uint8 (only the samples
    where ``valid (K, h, w)`` bool, when given, vote and count; a pixel valid in no frame gets
    the vote of all its samples).

    ``n_t = #{s : d(v_s, v_t) <= tolerance}`` with ``d`` the luma-weighted mean absolute channel
    difference (:func:`_distance`); returns the mean of the values within ``tolerance`` of the
    ``v_t`` with the largest ``n_t`` ((h, w, 3) float32) and that count's fraction of ``K``
    ((h, w) float32, the plate's support). ``K (K - 1) / 2`` image differences.
    """
    K = len(stack)
    if K > 65535:
        raise ValueError("plate_mode: at most 65535 frames")
    tol = float(tolerance)
    if valid is not None:
        valid = np.asarray(valid, bool) | ~np.asarray(valid, bool).any(axis=0)[None]
    counts = np.ones((K,) + stack.shape[1:3], np.uint16)  # each value is near itself
    for t in range(K):
        for s in range(t + 1, K):
            near = _distance(stack[t], stack[s]) <= tol
            if valid is not None:
                near &= valid[t] & valid[s]
            near = near.view(np.uint8)
            counts[t] += near
            counts[s] += near
    if valid is not None:
        counts = np.where(valid, counts, 0).astype(np.uint16)
    arg = counts.argmax(axis=0)
    best = np.take_along_axis(counts, arg[None], axis=0)[0]
    centre = np.ascontiguousarray(np.take_along_axis(stack, arg[None, :, :, None], axis=0)[0])
    total = np.zeros(stack.shape[1:], np.float32)
    n = np.zeros(stack.shape[1:3], np.float32)
    for s in range(K):
        near = _distance(stack[s], centre) <= tol
        if valid is not None:
            near &= valid[s]
        total[near] += stack[s][near]
        n += near
    return total / np.maximum(n, 1.0)[..., None], (best / K).astype(np.float32)


@dataclass
class CameraBackground:
    """One camera's estimate: ``plate (h, w, 3)`` float32 BGR at full resolution; ``seen (h, w)``
    how many sampled frames showed each pixel uncovered; ``sigma`` the camera's noise (grey
    levels); ``threshold`` step 3's; ``indices`` the sampled frames; ``person_low`` their person
    masks at the vote's resolution, (K, h', w') bool."""

    name: str
    plate: np.ndarray
    seen: np.ndarray
    sigma: float
    threshold: float
    indices: np.ndarray
    person_low: np.ndarray
    support: np.ndarray

    @property
    def unseen_fraction(self) -> float:
        """Fraction of pixels that no sampled frame showed uncovered."""
        return float(np.mean(self.seen == 0))


class _CleanFrames(Mapping):
    """``name -> list of cleaned frames``, built when asked for (one camera in memory at a time)."""

    def __init__(self, estimate: "BackgroundEstimate", read):
        self._estimate = estimate
        self._read = read

    def __getitem__(self, name):
        return self._estimate.clean_frames(name, self._read)

    def __iter__(self):
        return iter(self._estimate.cameras)

    def __len__(self):
        return len(self._estimate.cameras)


@dataclass
class BackgroundEstimate:
    """The estimated background of every camera; ``n_frames`` frames sampled per camera."""

    cameras: dict[str, CameraBackground]
    n_frames: int
    config: BackgroundEstimateConfig = field(default_factory=BackgroundEstimateConfig)

    def plate(self, name: str) -> np.ndarray:
        """Camera ``name``'s plate as a BGR uint8 image (h, w, 3)."""
        return np.clip(np.rint(self.cameras[name].plate), 0, 255).astype(np.uint8)

    @property
    def unseen_fraction(self) -> dict[str, float]:
        return {n: c.unseen_fraction for n, c in self.cameras.items()}

    def _person_full(self, cb: CameraBackground, k: int, shape) -> np.ndarray:
        h, w = shape[:2]
        grown = _grow(cb.person_low[k:k + 1], max(2.0, self.config.margin * cb.person_low.shape[1]))[0]
        return cv2.resize(grown.view(np.uint8), (w, h), interpolation=cv2.INTER_NEAREST).view(bool)

    def clean_frames(self, name: str, read) -> list[np.ndarray]:
        """Up to ``config.clean_frames`` of camera ``name``'s sampled frames, read with
        ``read(index, name) -> BGR uint8``, their person's pixels replaced by the plate."""
        cb = self.cameras[name]
        plate = self.plate(name)
        picks = sample_indices(len(cb.indices), self.config.clean_frames)
        out = []
        for k in picks:
            img = read(int(cb.indices[k]), name).copy()
            person = self._person_full(cb, int(k), img.shape)
            img[person] = plate[person]
            out.append(img)
        return out

    def frames(self, read) -> Mapping:
        """A lazy ``name -> cleaned frames`` mapping for :meth:`BackgroundModel.fit`."""
        return _CleanFrames(self, read)


def _person_regions(mask: np.ndarray, min_area: float, close: float) -> np.ndarray:
    """The person's regions in one frame's difference ``mask (h, w)`` bool: its components of at
    least ``min_area`` of the image, closed by a disc of ``close`` of the image height and with
    their holes filled (clothes that match the scene, inside the outline, are the person's
    too); specks (flicker, compression) are left out."""
    m = mask.view(np.uint8) * np.uint8(255)
    h, w = m.shape
    d = 2 * int(round(close * h / 2)) + 1
    if d >= 3:
        m = cv2.morphologyEx(m, cv2.MORPH_CLOSE, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (d, d)))
    contours, _ = cv2.findContours(m, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    big = [c for c in contours if cv2.contourArea(c) >= min_area * h * w]
    out = np.zeros_like(m)
    cv2.drawContours(out, big, -1, 255, thickness=cv2.FILLED)
    return out > 0


def _grow(masks: np.ndarray, radius_px: float) -> np.ndarray:
    """``masks (K, h, w)`` bool, each dilated by a disc of ``radius_px``."""
    d = 2 * int(round(radius_px)) + 1
    if d < 3:
        return masks
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (d, d))
    return np.stack([cv2.dilate(m.view(np.uint8), k).view(bool) for m in masks])


def _vote(name: str, read, n_frames: int, c: BackgroundEstimateConfig) -> dict:
    """Steps 1-2 for camera ``name``: the sampled frames at the vote's resolution and the first
    plate. Returns the state :func:`_finish` needs."""
    if n_frames < c.min_frames:
        raise BackgroundEstimateError(
            f"camera {name!r}: cannot estimate the background from {n_frames} frames (at least {c.min_frames} "
            "are needed, with the person moving); record the empty scene into background/ or give masks/")
    idx = sample_indices(n_frames, c.max_frames)
    first = read(int(idx[0]), name)
    scale = min(1.0, c.vote_height / first.shape[0])
    low = np.stack([_reduce(first, scale)] + [_reduce(read(int(i), name), scale) for i in idx[1:]])
    # The camera's noise: the median distance between consecutive sampled frames (most pixels
    # are the static scene in both), and the tolerance of "the same value" from it.
    step = np.median(np.stack([_distance(low[k], low[k + 1]) for k in range(len(low) - 1)]))
    sigma = float(max(step, 0.5))
    tol = max(c.tolerance, c.noise_k * sigma) if c.tolerance_from_noise else c.tolerance
    # Step 2: the first plate.
    if c.method == "mode":
        plate_low, support = plate_mode(low, tol)
    else:
        plate_low = plate_median(low)
        support = None
    return {"idx": idx, "first": first, "low": low, "sigma": sigma, "tol": tol, "plate_low": plate_low,
            "support": support}


def _residuals(low: np.ndarray, plate_low: np.ndarray) -> np.ndarray:
    ref = np.clip(np.rint(plate_low), 0, 255).astype(np.uint8)
    return np.stack([_distance(f, ref) for f in low])


def _finish(name: str, read, v: dict, c: BackgroundEstimateConfig, exclude: np.ndarray | None = None) -> CameraBackground:
    """Step 3 for camera ``name`` from :func:`_vote`'s state ``v``. ``exclude (K, h', w')`` bool:
    where the person is known to be in each sampled frame (the multi-view support, step 5),
    left out of the plate in addition to the pixels far from it."""
    idx, first, low, tol = v["idx"], v["first"], v["low"], v["tol"]
    plate_low, support = v["plate_low"], v["support"]
    resid = _residuals(low, plate_low)
    if support is None:
        support = np.mean(resid <= tol, axis=0).astype(np.float32)
    # Step 3: the person's pixels (farther than the threshold from the plate) and the plate again
    # from the frames' other pixels.
    threshold = c.threshold_k * tol
    person = resid > threshold
    if exclude is not None:
        person = person | exclude
    grown = _grow(person, max(2.0, c.margin * low.shape[1]))
    # The cleaned frames replace only what is surely the person (at least clean_min grey levels
    # off): pixels that flicker or catch reflections must keep their own values there, or the
    # subtractor learns them as still and flags them later.
    far = resid > max(threshold, c.clean_min)
    if exclude is not None:
        far &= exclude
    person_low = np.stack([_person_regions(m, c.region_min_area, c.region_close) for m in far])
    if exclude is not None:
        person_low &= exclude
    # The plate again, at full resolution, from the frames' pixels away from the person.
    h, w = first.shape[:2]
    total = np.zeros((h, w, 3), np.float32)
    seen = np.zeros((h, w), np.float32)
    for k, i in enumerate(idx):
        img = first if k == 0 else read(int(i), name)
        free = cv2.resize((~grown[k]).view(np.uint8), (w, h), interpolation=cv2.INTER_NEAREST).astype(np.float32)
        total += img * free[..., None]
        seen += free
    fallback = cv2.resize(plate_low, (w, h), interpolation=cv2.INTER_LINEAR)
    plate = np.where(seen[..., None] > 0, total / np.maximum(seen, 1.0)[..., None], fallback).astype(np.float32)
    seen = seen.astype(np.int32)
    return CameraBackground(name, plate, seen, v["sigma"], threshold, idx, person_low, support)


def estimate_camera(name: str, read, n_frames: int, config: BackgroundEstimateConfig | None = None) -> CameraBackground:
    """Estimate camera ``name``'s background from frames ``read(i, name) -> BGR uint8``,
    ``i < n_frames`` (steps 1-3 of the module's description)."""
    c = config or BackgroundEstimateConfig()
    return _finish(name, read, _vote(name, read, n_frames, c), c)


def _replot(v: dict, exclude: np.ndarray, c: BackgroundEstimateConfig) -> dict:
    """The first plate again with ``exclude`` (K, h', w') left out of the vote."""
    v = dict(v)
    if c.method == "mode":
        plate, support = plate_mode(v["low"], v["tol"], valid=~exclude)
    else:
        stack = np.where(exclude[..., None], np.nan, v["low"].astype(np.float32))
        with np.errstate(all="ignore"):
            import warnings

            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                plate = np.nanmedian(stack, axis=0)
        plate = np.where(np.isfinite(plate), plate, v["plate_low"]).astype(np.float32)
        support = None
    # Pixels the person covers in every sampled frame: no frame shows their background, and the
    # first vote's value there is the person's. Inpainted from around (Telea) instead: a guess at
    # the scene that at least differs from the person.
    never = exclude.all(axis=0)
    plate = np.where(never[..., None], v["plate_low"], plate)
    if never.any():
        u8 = np.clip(np.rint(plate), 0, 255).astype(np.uint8)
        plate = cv2.inpaint(u8, never.view(np.uint8), 5, cv2.INPAINT_TELEA).astype(np.float32)
    v["plate_low"] = plate.astype(np.float32)
    v["never"] = never
    v["support"] = support
    return v


def estimate_frames(names, read, n_frames: int, config: BackgroundEstimateConfig | None = None,
                    where: str = "the take", exclude=None) -> BackgroundEstimate:
    """Estimate the background of cameras ``names`` from frames ``read(i, name) -> BGR uint8``,
    ``i < n_frames``; raises :class:`BackgroundEstimateError` naming ``where`` when too short.
    ``exclude(i, name) -> mask or None`` (non-zero = the person, any resolution): step 5, the
    person's known regions in frame ``i``, left out of the vote."""
    c = config or BackgroundEstimateConfig()
    if n_frames < c.min_frames:
        raise BackgroundEstimateError(
            f"{where}: has no background/ and only {n_frames} frames; estimating the empty scene from the take needs "
            f"at least {c.min_frames} frames with the person moving. Record the empty scene into background/<camera>/ "
            "or give silhouettes in masks/")
    votes = {name: _vote(name, read, n_frames, c) for name in names}
    known = {name: None for name in names}
    if exclude is not None:
        for name, v in votes.items():
            h, w = v["low"].shape[1:3]
            stack = np.zeros((len(v["idx"]), h, w), bool)
            for k, i in enumerate(v["idx"]):
                m = exclude(int(i), name)
                if m is not None:
                    stack[k] = cv2.resize(np.where(np.asarray(m) > 0, np.uint8(255), np.uint8(0)), (w, h),
                                          interpolation=cv2.INTER_AREA) > 0
            known[name] = stack
            votes[name] = _replot(v, stack, c)
    cams = {name: _finish(name, read, votes[name], c, known[name]) for name in names}
    k = len(next(iter(cams.values())).indices)
    return BackgroundEstimate(cams, k, c)


def estimate_background(sequence, config: BackgroundEstimateConfig | None = None) -> BackgroundEstimate:
    """Estimate every camera's background from ``sequence``'s own frames (a
    :class:`~hybridtrack.sequence.Sequence`); raises :class:`BackgroundEstimateError` naming the
    sequence when it is too short."""

    def read(i, name):
        return sequence.read_camera(i, name)[0]

    return estimate_frames(sequence.camera_names, read, int(sequence.n_frames), config,
                           str(getattr(sequence, "folder", "the sequence")))


def fit_from_take(names, read, n_frames: int, silhouettes=None, config: BackgroundEstimateConfig | None = None,
                  where: str = "the take", exclude=None):
    """``(BackgroundModel, BackgroundEstimate)``: the background estimated from the frames
    ``read(i, name)``, ``i < n_frames``, and a :class:`~hybridtrack.silhouettes.BackgroundModel`
    (``silhouettes``: its SilhouetteConfig) learnt from the estimate's cleaned frames."""
    from .silhouettes import BackgroundModel

    est = estimate_frames(list(names), read, n_frames, config, where, exclude)
    model = BackgroundModel(silhouettes).fit(list(names), est.frames(read))
    return model, est


def person_regions_from_track(track: dict, rig, body=None, margin: float = 0.02):
    """``exclude`` for :func:`estimate_frames` from a first track: ``(i, name) -> uint8 mask``,
    the model's silhouette at frame ``i``'s estimate (:func:`hybridtrack.overlay.model_silhouette`,
    at a quarter of the camera's resolution) dilated by ``margin`` of the image height (the
    model is thinner than the person, and off by a few centimetres); ``None`` for a frame
    without an estimate. ``track``: ``frames (T,)`` and ``pose (T, 25)``."""
    from .overlay import model_silhouette

    frames = [int(f) for f in np.asarray(track["frames"])]
    poses = np.asarray(track["pose"], dtype=np.float64)
    where = {f: k for k, f in enumerate(frames)}

    def exclude(i, name):
        k = where.get(int(i))
        if k is None or not np.all(np.isfinite(poses[k])):
            return None
        m = model_silhouette(poses[k], rig[name], body, 0.25)
        d = 2 * int(round(margin * m.shape[0] / 2)) + 1
        return cv2.dilate(m, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (d, d))) if d >= 3 else m

    return exclude


BACKGROUND_MODES = ("auto", "plate", "estimate")


def background_for(sequence, silhouettes=None, mode: str = "auto", config: BackgroundEstimateConfig | None = None,
                   echo=None):
    """The :class:`~hybridtrack.silhouettes.BackgroundModel` of ``sequence``:
    ``(model, estimate or None)``.

    ``mode="plate"``: learnt from ``background/`` (the empty scene; an error when it is missing);
    ``"estimate"``: estimated from the take (:func:`fit_from_take`) even when ``background/``
    exists; ``"auto"`` (default): the plate when ``background/`` exists, else the estimate. When
    estimated, ``echo`` (e.g. ``print``) gets a message saying so and from how many frames.
    """
    from .errors import InputDataError
    from .silhouettes import BackgroundModel

    if mode not in BACKGROUND_MODES:
        raise InputDataError(f"background must be one of {BACKGROUND_MODES}, got {mode!r}")
    has_plate = bool(getattr(sequence, "has_background", True))
    if mode == "plate" or (mode == "auto" and has_plate):
        backgrounds = {name: sequence.background(name) for name in sequence.camera_names}
        return BackgroundModel.fit(sequence.camera_names, backgrounds, silhouettes), None

    def read(i, name):
        return sequence.read_camera(i, name)[0]

    where = str(getattr(sequence, "folder", "the sequence"))
    model, est = fit_from_take(sequence.camera_names, read, int(sequence.n_frames), silhouettes, config, where)
    if echo is not None:
        unseen = max(est.unseen_fraction.values())
        echo(f"{where}: {'no background/ folder: ' if not has_plate else ''}the background was estimated from the take, "
             f"{est.n_frames} of its {sequence.n_frames} frames per camera (per-pixel {est.config.method}; "
             f"{100 * unseen:.1f} % of the pixels off it in every sampled frame: where the person stayed, or flicker)")
    return model, est


__all__ = ["BACKGROUND_MODES", "BackgroundEstimate", "background_for", "BackgroundEstimateConfig", "BackgroundEstimateError", "CameraBackground",
           "estimate_background", "estimate_camera", "estimate_frames", "fit_from_take", "person_regions_from_track", "plate_median", "plate_mode", "sample_indices"]
