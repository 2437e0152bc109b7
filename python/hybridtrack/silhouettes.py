"""Silhouettes by background subtraction (paper Section III).

Per camera, a per-pixel Gaussian mixture of the empty scene (Stauffer-Grimson, OpenCV's MOG2;
or OpenCV's KNN subtractor) is learned from background frames. A frame is then segmented with
``learningRate = 0`` so that the person is never absorbed into the background; pixels the
subtractor marks as shadows (value 127: darker, same chromaticity) count as background; the mask
is cleaned by a morphological opening (specks) and closing (gaps), holes smaller than
``max_hole_area_px`` are filled (real holes, e.g. between an arm and the torso, are kept), and
only the person's connected components are kept.

For speed the chain runs at half resolution by default (``SilhouetteConfig.scale``): the clean
mask is upsampled by bilinear interpolation of its 0/255 values, thresholded at the middle, and
the pixels along its boundary are decided again at full resolution (a per-pixel Gaussian of the
background frames with MOG2's foreground and shadow tests, then "does the person cover at least
half of this pixel", from the local person colour). ``bench/bench_hull.py`` gives the time per
frame and the IoU against true masks at both resolutions; :class:`SilhouetteConfig` quotes them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Mapping, Sequence

import cv2
import numpy as np

from . import _core
from .cameras import Rig
from .errors import InputDataError, SequenceError

_METHODS = ("mog2", "knn")
_KEEP = ("person", "largest", "all")


@dataclass(frozen=True)
class SilhouetteConfig:
    """Parameters of :class:`BackgroundModel`.

    ``method``: ``"mog2"`` (Gaussian mixture) or ``"knn"``. ``history``: frames of background
    memory. ``n_mixtures``: Gaussians per pixel (MOG2; 3 suffices for a static scene and runs
    twice as fast as OpenCV's default 5). ``var_threshold``: MOG2's squared Mahalanobis distance for "foreground" (OpenCV's
    ``varThreshold``); ``knn_dist2_threshold``: KNN's squared distance (``dist2Threshold``).
    ``shadows``: shadow suppression on/off; ``shadow_threshold``: how much darker a shadow may be
    (OpenCV's ``tau``, 0.5 = down to half the brightness). ``scale``: processing resolution (1 =
    full, 0.5 = half; the default, see below). ``open_px`` / ``close_px``: diameters of the
    elliptical opening and closing kernels, in full-resolution pixels (0 = skip; a kernel under 3
    pixels at the processing resolution is skipped, so at ``scale = 0.5`` the defaults only act at
    full resolution: on the bench's walking body a 3 x 3 closing at half resolution fills the gaps
    between the legs and lowers the worst IoU from 0.987 to 0.934). ``max_hole_area_px``: holes up to this area are
    filled (full-resolution pixels). ``min_component_area_px``: smaller components are dropped.
    ``keep``: ``"person"`` keeps the largest component and every component at least
    ``min_component_fraction`` of its area (a limb cut off by a segmentation gap), ``"largest"``
    only the largest, ``"all"`` every component above ``min_component_area_px``.
    ``refine_boundary`` (with ``scale < 1``): the pixels within ``band_px`` of the upsampled
    boundary are decided again at full resolution by a per-pixel Gaussian of the background
    frames, with the same foreground and shadow tests as MOG2's (``BackgroundModel._refine``).
    ``mixed_pixels``: there, a pixel that mixes the person's colour with the background's (lens
    blur, antialiasing) is the person's only if the person covers at least half of it.

    Defaults measured on the renderer's sequences (hybridtrack.synth, 7 views x 3 frames of a
    walking body, against its true masks; mean / worst IoU): noise "low" 0.984 / 0.955,
    "default" 0.970 / 0.946, "high" 0.854 / 0.802. The same chain at full resolution with
    OpenCV's ``varThreshold`` of 16 gives 0.90 / 0.84 at "default": skin in front of a beige wall
    passes MOG2's shadow test (darker, same chromaticity), which a lower ``var_threshold`` (9)
    counters, and mixed boundary pixels add a one-pixel outline.

    Why half resolution by default: on bench/bench_hull.py's scene it is ~3x faster than full
    resolution and, with the boundary refinement, as accurate or more (mean IoU 0.994 against
    0.990 at full resolution without morphology; tests/test_silhouettes.py: 0.996 against 0.990).
    """

    method: str = "mog2"
    history: int = 200
    n_mixtures: int = 3
    var_threshold: float = 9.0
    knn_dist2_threshold: float = 400.0
    shadows: bool = True
    shadow_threshold: float = 0.5
    scale: float = 0.5
    open_px: int = 3
    close_px: int = 3
    max_hole_area_px: int = 300
    min_component_area_px: int = 200
    min_component_fraction: float = 0.05
    keep: str = "person"
    refine_boundary: bool = True
    band_px: int = 1
    mixed_pixels: bool = True
    #: Where MOG2 runs: ``"rust"`` (the core's, rust/src/segment/mog2.rs: the same masks as
    #: OpenCV's bit for bit on the tests' scenes and the bench's walk, a third of its CPU time,
    #: no threads of its own, the GIL released) or ``"opencv"``
    #: (``cv2.createBackgroundSubtractorMOG2``, the tested reference). KNN is OpenCV's either way.
    #: With ``"rust"`` the boundary refinement is the core's too (rust/src/segment/band.rs, the
    #: same masks bit for bit as the NumPy reference ``BackgroundModel._refine_numpy``).
    backend: str = "rust"

    def __post_init__(self) -> None:
        def bad(msg):
            raise InputDataError(f"SilhouetteConfig: {msg}")

        if self.method not in _METHODS:
            bad(f"method must be one of {_METHODS}, got {self.method!r}")
        if self.backend not in ("rust", "opencv"):
            bad(f"backend must be 'rust' or 'opencv', got {self.backend!r}")
        if self.keep not in _KEEP:
            bad(f"keep must be one of {_KEEP}, got {self.keep!r}")
        if not (isinstance(self.history, (int, np.integer)) and self.history >= 1):
            bad(f"history must be a whole number >= 1, got {self.history!r}")
        if not (isinstance(self.n_mixtures, (int, np.integer)) and 1 <= self.n_mixtures <= 8):
            bad(f"n_mixtures must be a whole number in [1, 8], got {self.n_mixtures!r}")
        if not (self.var_threshold > 0 and self.knn_dist2_threshold > 0):
            bad("var_threshold and knn_dist2_threshold must be > 0")
        if not (0.0 < self.shadow_threshold < 1.0):
            bad(f"shadow_threshold must lie in (0, 1), got {self.shadow_threshold}")
        if not (0.1 <= self.scale <= 1.0):
            bad(f"scale must lie in [0.1, 1], got {self.scale}")
        for name in ("open_px", "close_px", "max_hole_area_px", "min_component_area_px"):
            v = getattr(self, name)
            if not (isinstance(v, (int, np.integer)) and v >= 0):
                bad(f"{name} must be a whole number >= 0, got {v!r}")
        if not (isinstance(self.band_px, (int, np.integer)) and 1 <= self.band_px <= 8):
            bad(f"band_px must be a whole number in [1, 8], got {self.band_px!r}")
        if not (0.0 <= self.min_component_fraction <= 1.0):
            bad(f"min_component_fraction must lie in [0, 1], got {self.min_component_fraction}")


def _kernel(diameter_px: int, scale: float) -> np.ndarray | None:
    # Odd diameters only: an even kernel's anchor is off-centre and would shift the mask.
    d = 2 * int(round((diameter_px * scale - 1.0) / 2.0)) + 1
    if d < 3:
        return None
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (d, d))


def clean_mask(mask: np.ndarray, config: SilhouetteConfig, scale: float = 1.0) -> np.ndarray:
    """Morphological clean-up of a binary mask (0/255 uint8), at resolution ``scale`` of the
    full image (so that the config's sizes in full-resolution pixels keep their meaning)."""
    m = mask
    k = _kernel(config.open_px, scale)
    if k is not None:
        m = cv2.morphologyEx(m, cv2.MORPH_OPEN, k)
    k = _kernel(config.close_px, scale)
    if k is not None:
        m = cv2.morphologyEx(m, cv2.MORPH_CLOSE, k)
    area_scale = scale * scale
    # Components and holes from one contour pass (RETR_CCOMP: outer boundaries and their holes),
    # several times faster than labelling the mask and its complement at 640 x 480.
    contours, hierarchy = cv2.findContours(m, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_SIMPLE)
    if hierarchy is None:
        return m
    parent = hierarchy[0][:, 3]
    outer = np.flatnonzero(parent < 0)
    holes = np.flatnonzero(parent >= 0)
    # Area enclosed by the contour through the boundary pixels' centres, plus the half pixel
    # around it (perimeter / 2 + 1): a pixel-count estimate, also for thin or tiny regions.
    # (Outer contours only: the holes' own estimate is below, for the kept components' holes.)
    a_out = np.array([cv2.contourArea(contours[i]) + 0.5 * cv2.arcLength(contours[i], True) + 1.0 for i in outer])
    keep = a_out >= config.min_component_area_px * area_scale
    if config.keep == "largest":
        keep &= np.arange(len(a_out)) == int(np.argmax(a_out))
    elif config.keep == "person":
        keep &= a_out >= config.min_component_fraction * a_out.max()
    region = np.zeros_like(m)
    cv2.drawContours(region, [contours[i] for i in outer[keep]], -1, 255, thickness=cv2.FILLED)
    out = cv2.bitwise_and(m, region)
    if config.max_hole_area_px > 0 and len(holes):
        # Hole contours trace the person's pixels around the hole: the hole's own area is about
        # the enclosed area minus the half pixel of boundary inside it.
        kept = set(outer[keep].tolist())
        small = [contours[i] for i, p in zip(holes.tolist(), parent[holes].tolist()) if p in kept
                 and cv2.contourArea(contours[i]) - 0.5 * cv2.arcLength(contours[i], True) <= config.max_hole_area_px * area_scale]
        if small:
            cv2.drawContours(out, small, -1, 255, thickness=cv2.FILLED)
    return out


# MOG2's variance bounds (OpenCV's fVarMin, fVarMax), per channel, grey levels squared.
_VAR_MIN, _VAR_MAX = 4.0, 75.0


def _gaussian_background(frames: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Per-pixel mean (h, w, c) float32 and isotropic variance (h, w), clamped like MOG2's: two
    views of one (h, w, c + 1) array, each pixel's variance after its mean (the boundary
    refinement then reads both with one gather per pixel: :func:`_packed`)."""
    stack = np.stack([f.reshape(f.shape[0], f.shape[1], -1) for f in frames]).astype(np.float32)
    mean = stack.mean(axis=0)
    var = stack.var(axis=0).mean(axis=2) if len(frames) > 1 else np.full(stack.shape[1:3], 15.0, np.float32)
    c = mean.shape[2]
    packed = np.empty(mean.shape[:2] + (c + 1,), np.float32)
    packed[..., :c] = mean
    packed[..., c] = np.clip(var, _VAR_MIN, _VAR_MAX)
    return packed[..., :c], packed[..., c]


def _packed(mean: np.ndarray, var: np.ndarray) -> np.ndarray | None:
    """The (h, w, c + 1) array that ``mean`` and ``var`` view (as :func:`_gaussian_background`
    makes them), or None."""
    p = mean.base
    if (p is None or var.base is not p or not isinstance(p, np.ndarray) or p.dtype != np.float32 or p.ndim != 3
            or not p.flags.c_contiguous or p.shape != mean.shape[:2] + (mean.shape[2] + 1,)):
        return None
    c = mean.shape[2]
    at = p.__array_interface__["data"][0]
    if mean.__array_interface__["data"][0] != at or var.__array_interface__["data"][0] != at + 4 * c:
        return None
    return p


def _as_image(img, name: str) -> np.ndarray:
    a = np.asarray(img)
    if a.dtype != np.uint8 or a.ndim not in (2, 3) or (a.ndim == 3 and a.shape[2] not in (1, 3)):
        raise InputDataError(f"image of camera {name!r}: expected a uint8 (h, w) or (h, w, 3) BGR image, got {a.dtype} {a.shape}")
    return a


class _instance_or_class:
    """``fit`` callable on an instance (scikit-learn style) or on the class (creates the instance)."""

    def __init__(self, func):
        self.func = func
        self.__doc__ = func.__doc__

    def __get__(self, obj, cls):
        if obj is None:
            return lambda *args, **kwargs: self.func(cls(), *args, **kwargs)
        return self.func.__get__(obj, cls)


class BackgroundModel:
    """Per-camera background statistics and segmentation.

    ``BackgroundModel(config).fit(names_or_rig, backgrounds)`` learns from the background frames
    (``dict[name, list of BGR uint8 images]``); ``segment(images)`` returns ``dict[name, mask]``,
    masks uint8 0/255 at the images' resolution. Learned attributes end in ``_``.
    """

    def __init__(self, config: SilhouetteConfig | None = None) -> None:
        self.config = config or SilhouetteConfig()

    def _make(self):
        c = self.config
        if c.method == "mog2" and c.backend == "rust":
            from ._segment import RustMog2

            return RustMog2(c.n_mixtures, c.history, c.var_threshold, c.shadows, c.shadow_threshold)
        if c.method == "mog2":
            s = cv2.createBackgroundSubtractorMOG2(history=c.history, varThreshold=c.var_threshold, detectShadows=c.shadows)
            s.setNMixtures(c.n_mixtures)
        else:
            s = cv2.createBackgroundSubtractorKNN(history=c.history, dist2Threshold=c.knn_dist2_threshold, detectShadows=c.shadows)
        if c.shadows:
            s.setShadowThreshold(c.shadow_threshold)
            s.setShadowValue(127)
        return s

    def _resize(self, img: np.ndarray) -> np.ndarray:
        s = self.config.scale
        if s == 1.0:
            return img
        h, w = img.shape[:2]
        return cv2.resize(img, (max(1, int(round(w * s))), max(1, int(round(h * s)))), interpolation=cv2.INTER_AREA)

    @_instance_or_class
    def fit(self, names: Rig | Iterable[str], backgrounds: Mapping[str, Sequence[np.ndarray]],
            config: SilhouetteConfig | None = None) -> "BackgroundModel":
        """Learn each camera's background from its frames of the empty scene; returns ``self``.

        Either ``BackgroundModel(config).fit(names, backgrounds)`` (scikit-learn style) or
        ``BackgroundModel.fit(names, backgrounds, config)`` on the class, which builds the model.
        """
        if config is not None:
            self.config = config
        names = list(names.names) if isinstance(names, Rig) else list(names)
        missing = [n for n in names if n not in backgrounds or len(backgrounds[n]) == 0]
        if missing:
            raise SequenceError(f"no background frames for cameras {missing}; record the empty scene or give masks")
        self.subtractors_ = {}
        self.shapes_ = {}
        self.full_res_ = {}
        for n in names:
            frames = [_as_image(f, n) for f in backgrounds[n]]
            shapes = {f.shape for f in frames}
            if len(shapes) != 1:
                raise SequenceError(f"background frames of camera {n!r} have different sizes: {sorted(shapes)}")
            sub = self._make()
            # Repeat short background clips so the mixture sees enough samples to settle.
            reps = max(1, int(np.ceil(min(self.config.history, 30) / len(frames))))
            for _ in range(reps):
                for f in frames:
                    sub.apply(self._resize(f), learningRate=-1)
            self.subtractors_[n] = sub
            self.shapes_[n] = frames[0].shape
            if self.config.scale < 1.0 and self.config.refine_boundary:
                self.full_res_[n] = _gaussian_background(frames)
        return self

    @classmethod
    def from_sequence(cls, sequence, config: SilhouetteConfig | None = None) -> "BackgroundModel":
        """Fit on a :class:`~hybridtrack.sequence.Sequence`'s background frames."""
        return cls(config).fit(sequence.camera_names, sequence.backgrounds())

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.subtractors_)

    def segment_one(self, name: str, image: np.ndarray) -> np.ndarray:
        """The silhouette (uint8 0/255, full resolution) of one camera's image."""
        if not hasattr(self, "subtractors_"):
            raise InputDataError("BackgroundModel.segment called before fit")
        if name not in self.subtractors_:
            raise InputDataError(f"no background model for camera {name!r} (fitted: {list(self.subtractors_)})")
        img = _as_image(image, name)
        if img.shape != self.shapes_[name]:
            raise SequenceError(f"image of camera {name!r} has shape {img.shape}, its background frames {self.shapes_[name]}")
        sub = self.subtractors_[name]
        h, w = img.shape[:2]
        if self.config.scale == 0.5 and h % 2 == 0 and w % 2 == 0 and hasattr(sub, "foreground"):
            # The core's fused chain, the same bytes as _segment_chain's (tests/test_segment.py):
            # the frame halved (2 x 2 area means = cv2.resize INTER_AREA to exactly half) and
            # tested in one pass, foreground only (shadows are background); the mask's boundary
            # band refined straight from the half-resolution mask (repeated over 2 x 2 blocks =
            # cv2.resize INTER_LINEAR to full size thresholded at 127, for a 0/255 mask).
            m = clean_mask(sub.foreground(img, halve=True), self.config, 0.5)
            if name in self.full_res_:
                return self._refine(m, img, *self.full_res_[name], upsample=True)
            up = cv2.resize(m, (w, h), interpolation=cv2.INTER_LINEAR)
            return cv2.threshold(up, 127, 255, cv2.THRESH_BINARY)[1]
        return self._segment_chain(name, img)

    def _segment_chain(self, name: str, img: np.ndarray) -> np.ndarray:
        """:meth:`segment_one` step by step (OpenCV's resizes and thresholds between the stages): the
        reference of the fused chain, and the path for other scales, odd sizes and OpenCV's backend."""
        fg = self.subtractors_[name].apply(self._resize(img), learningRate=0)
        # Shadows (127) are background. (cv2.threshold: the same 0/255 as np.where, 5x faster.)
        m = cv2.threshold(fg, 200, 255, cv2.THRESH_BINARY)[1]
        m = clean_mask(m, self.config, self.config.scale)
        if self.config.scale != 1.0:
            h, w = img.shape[:2]
            up = cv2.resize(m, (w, h), interpolation=cv2.INTER_LINEAR)
            m = cv2.threshold(up, 127, 255, cv2.THRESH_BINARY)[1]   # up >= 128
            if name in self.full_res_:
                m = self._refine(m, img, *self.full_res_[name])
        return m

    def _refine(self, mask: np.ndarray, img: np.ndarray, mean: np.ndarray, var: np.ndarray,
                upsample: bool = False) -> np.ndarray:
        """Re-decide the pixels near the boundary of ``mask`` at full resolution.

        Foreground when ``|x - mu|^2 > var_threshold * var`` (MOG2's test against its one
        Gaussian), unless it is a shadow: brightness ratio ``a = x.mu / mu.mu`` in
        ``[shadow_threshold, 1]`` and ``|x - a mu|^2 < var_threshold * var * a^2`` (MOG2's test).
        ``upsample`` (backend ``"rust"``): ``mask`` is the half-resolution 0/255 mask, upsampled
        in the core (each pixel over its 2 x 2 block: see :meth:`segment_one`).
        """
        c = self.config
        if c.backend == "rust":
            # The core's (rust/src/segment/band.rs): the same masks bit for bit (the same f32
            # operations in the same order, exact integer box sums), the GIL released.
            h, w = img.shape[:2]
            image = np.ascontiguousarray(img.reshape(h, w, -1))
            packed = _packed(mean, var)
            planes = (packed, None) if packed is not None else (np.ascontiguousarray(mean), np.ascontiguousarray(var))
            return _core.refine_boundary(np.ascontiguousarray(mask), image, *planes, c.band_px, c.var_threshold,
                                         c.shadows, c.shadow_threshold, c.mixed_pixels, _VAR_MIN, upsample)
        if upsample:
            h, w = img.shape[:2]
            mask = cv2.threshold(cv2.resize(mask, (w, h), interpolation=cv2.INTER_LINEAR), 127, 255, cv2.THRESH_BINARY)[1]
        return self._refine_numpy(mask, img, mean, var)

    def _refine_numpy(self, mask: np.ndarray, img: np.ndarray, mean: np.ndarray, var: np.ndarray) -> np.ndarray:
        """:meth:`_refine` in NumPy (the tested reference of the core's, and ``backend="opencv"``'s)."""
        c = self.config
        k = cv2.getStructuringElement(cv2.MORPH_RECT, (2 * c.band_px + 1, 2 * c.band_px + 1))
        # The band lies within band_px of the mask's bounding box: dilate and erode that crop
        # only (with a margin of band_px, the same pixels as over the whole image: outside the
        # box the mask is 0, so both give 0 there, and the crop's edge sees only those zeros).
        bx, by, bw, bh = cv2.boundingRect(mask)
        if bw == 0 or bh == 0:
            return mask
        h, w = mask.shape
        X0, Y0 = max(bx - c.band_px, 0), max(by - c.band_px, 0)
        X1, Y1 = min(bx + bw + c.band_px, w), min(by + bh + c.band_px, h)
        crop = mask[Y0:Y1, X0:X1]
        band = cv2.absdiff(cv2.dilate(crop, k), cv2.erode(crop, k))
        where = cv2.findNonZero(band)  # x, y per row; several times faster than np.nonzero here
        if where is None:
            return mask
        where = where.reshape(-1, 2)
        xs, ys = where[:, 0] + X0, where[:, 1] + Y0
        # Gathers by flat index: the same values as img[ys, xs], several times faster.
        flat = ys.astype(np.intp) * w + xs
        x = img.reshape(h * w, -1)[flat].astype(np.float32)
        mu = mean.reshape(h * w, -1)[flat]
        v = var.reshape(h * w)[flat]
        d2 = np.sum((x - mu) ** 2, axis=1)
        fg = d2 > c.var_threshold * v
        if c.shadows:
            a = np.sum(x * mu, axis=1) / np.maximum(np.sum(mu * mu, axis=1), 1e-6)
            d2a = np.sum((x - a[:, None] * mu) ** 2, axis=1)
            shadow = (a >= c.shadow_threshold) & (a <= 1.0) & (d2a < c.var_threshold * v * a * a)
            fg &= ~shadow
        if c.mixed_pixels:
            fg &= self._mostly_person(mask, img, xs, ys, x, mu, k)
        out = mask.copy()
        out.reshape(h * w)[flat] = np.where(fg, np.uint8(255), np.uint8(0))
        return out

    def _mostly_person(self, mask, img, xs, ys, x, mu, k) -> np.ndarray:
        """For band pixels, whether the person covers at least half of the pixel.

        A boundary pixel mixes the person's colour ``F`` and the background's ``mu`` (lens blur,
        antialiasing): ``x = alpha F + (1 - alpha) mu``. ``F`` is estimated as the mean colour of
        the sure person pixels nearby (the mask eroded past the band; a normalised box filter,
        evaluated at the band's pixels only), and ``alpha = (x - mu) . (F - mu) / |F - mu|^2``. Pixels
        without a sure person pixel nearby, or where ``F`` is too close to ``mu`` to tell, keep
        the background test's decision.
        """
        c = self.config
        x0, x1, y0, y1 = int(xs.min()), int(xs.max()) + 1, int(ys.min()), int(ys.max()) + 1
        r = 2 * c.band_px + 3
        X0, Y0 = max(x0 - r, 0), max(y0 - r, 0)
        X1, Y1 = min(x1 + r, mask.shape[1]), min(y1 + r, mask.shape[0])
        sure = cv2.threshold(cv2.erode(mask[Y0:Y1, X0:X1], k), 0, 1, cv2.THRESH_BINARY)[1]
        crop = np.ascontiguousarray(img[Y0:Y1, X0:X1])
        # The box sums (2 r + 1 square, zero outside the crop) at the band pixels only, from
        # integral images of the sure pixels and of their colours: sums of whole numbers, exact,
        # so the same numbers as a box filter over the whole crop, at a fraction of its cost.
        n_sure = cv2.integral(sure, sdepth=cv2.CV_32S)
        colours = cv2.integral(cv2.bitwise_and(crop, crop, mask=sure), sdepth=cv2.CV_32S)
        colours = colours.reshape(colours.shape[0], colours.shape[1], -1)
        ly, lx = (ys - Y0).astype(np.intp), (xs - X0).astype(np.intp)
        stride = X1 - X0 + 1
        top, bottom = np.maximum(ly - r, 0) * stride, np.minimum(ly + r + 1, Y1 - Y0) * stride
        left, right = np.maximum(lx - r, 0), np.minimum(lx + r + 1, X1 - X0)
        corners = (bottom + right, top + right, bottom + left, top + left)   # flat indices

        def box(I):
            flat = I.reshape(len(n_sure.reshape(-1)), -1)
            p, q, u, v = (flat[c] for c in corners)
            return p - q - u + v

        n = box(n_sure)[:, 0].astype(np.float32)
        F = box(colours).astype(np.float32) / np.maximum(n, 1.0)[:, None]
        D = F - mu
        DD = np.sum(D * D, axis=1)
        alpha = np.sum((x - mu) * D, axis=1) / np.maximum(DD, 1e-6)
        decided = (n >= 1.0) & (DD > c.var_threshold * 4.0 * _VAR_MIN)
        return ~decided | (alpha >= 0.5)

    def segment(self, images: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Silhouettes ``dict[name, uint8 (h, w) 0/255]`` of ``images: dict[name, BGR uint8]``."""
        return {n: self.segment_one(n, img) for n, img in images.items()}


def frame_silhouettes(frame, model: BackgroundModel | None = None) -> dict[str, np.ndarray]:
    """A :class:`~hybridtrack.sequence.Frame`'s silhouettes: its precomputed masks (SEQ/masks)
    when it has them, which bypass background subtraction, else ``model.segment(frame.images)``."""
    if frame.masks is not None:
        return dict(frame.masks)
    if model is None:
        raise InputDataError(f"frame {frame.name!r} has no precomputed masks: fit a BackgroundModel on the background frames")
    return model.segment(frame.images)


def masks_from_images(masks: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Precomputed masks (non-zero = person, any integer or bool image) as uint8 0/255."""
    out = {}
    for n, m in masks.items():
        a = np.asarray(m)
        if a.ndim == 3:
            a = a.max(axis=2)
        if a.ndim != 2:
            raise InputDataError(f"mask of camera {n!r}: expected a 2-D image, got shape {a.shape}")
        out[n] = np.where(a != 0, np.uint8(255), np.uint8(0))
    return out


def iou(a: np.ndarray, b: np.ndarray) -> float:
    """Intersection over union of two masks (non-zero = set)."""
    a, b = np.asarray(a) != 0, np.asarray(b) != 0
    union = np.count_nonzero(a | b)
    return 1.0 if union == 0 else float(np.count_nonzero(a & b) / union)


__all__ = ["SilhouetteConfig", "BackgroundModel", "clean_mask", "frame_silhouettes", "masks_from_images", "iou"]
