"""A colour model of the person and the scene, to refine a background-subtraction mask (GrabCut).

Background subtraction decides each pixel alone against the plate: on real footage it marks
shadows and reflections on a shiny floor, and misses the person where his colour matches the
scene behind (black shorts in front of a black walkway, skin in front of a beige wall). The
person's colours and the scene's around him are each one distribution over the frame, and his
outline runs along image edges: GrabCut (Rother, Kolmogorov, Blake 2004; OpenCV's
``cv2.grabCut``), a Gaussian mixture of each (5 components) and a graph cut whose
pairwise term follows the image's edges, decides the uncertain pixels from both. It is seeded
by the mask and the plate (:func:`refine_mask`):

* **sure person**: the mask eroded by ``erode`` of the image height, where the frame differs
  from the plate by at least ``sure_diff`` grey levels (a shadow's interior, a few levels
  darker than the floor, is not sure);
* **probably the person**: the rest of the mask, and its holes (inside its outer outline);
* **probably the scene**: a band of ``band`` of the image height around the mask;
* **sure scene**: everything farther, and the band's pixels within ``plate_tol`` of the plate.

It runs at ``height`` pixels high on the mask's bounding box (with the band), and the result is
brought back to the mask's resolution (the band at full resolution is left as the result
upsampled, so the boundary is within one working pixel). :class:`ColourRefinedBackground`
wraps a :class:`~hybridtrack.silhouettes.BackgroundModel` so that a
:class:`~hybridtrack.pipeline.FrontEnd` uses it (:func:`refine_front_end`).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .errors import InputDataError


@dataclass(frozen=True)
class ColourRefineConfig:
    """Parameters of :func:`refine_mask`: ``height`` the working resolution (pixels high);
    ``erode`` and ``band`` fractions of the image height (sure person inside, probable scene
    around); ``sure_diff`` and ``plate_tol`` grey levels (the luma-weighted mean absolute channel
    difference to the plate); ``iterations`` of GrabCut; ``min_area`` (of the image) below which
    a mask is returned unchanged (nothing to model)."""

    height: int = 480
    erode: float = 0.01
    band: float = 0.025
    sure_diff: float = 25.0
    plate_tol: float = 6.0
    iterations: int = 3
    min_area: float = 0.0005

    def __post_init__(self) -> None:
        if not (isinstance(self.height, (int, np.integer)) and self.height >= 32):
            raise InputDataError(f"ColourRefineConfig: height must be a whole number >= 32, got {self.height!r}")
        if not (0.0 <= self.erode < 0.2 and 0.0 < self.band < 0.3):
            raise InputDataError(f"ColourRefineConfig: need 0 <= erode < 0.2 and 0 < band < 0.3, got {self.erode}, {self.band}")
        if not (isinstance(self.iterations, (int, np.integer)) and self.iterations >= 1):
            raise InputDataError(f"ColourRefineConfig: iterations must be a whole number >= 1, got {self.iterations!r}")
        if not (self.sure_diff >= 0 and self.plate_tol >= 0):
            raise InputDataError("ColourRefineConfig: sure_diff and plate_tol must be >= 0")


def _disc(d: float) -> np.ndarray | None:
    k = 2 * int(round(d / 2)) + 1
    return None if k < 3 else cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k))


def _filled(mask: np.ndarray) -> np.ndarray:
    """``mask`` (uint8 0/255) with every hole inside its outer outlines filled."""
    out = np.zeros_like(mask)
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    cv2.drawContours(out, contours, -1, 255, thickness=cv2.FILLED)
    return out


def refine_mask(image: np.ndarray, mask: np.ndarray, plate: np.ndarray | None = None,
                config: ColourRefineConfig | None = None) -> np.ndarray:
    """The mask refined by the colour models of the person and the scene (see the module).

    ``image`` (H, W, 3) BGR uint8; ``mask`` (h, w), non-zero = the person (any resolution: it is
    resized to the image's); ``plate`` (H, W, 3) the empty scene (uint8 or float), optional.
    Returns uint8 0/255 at the mask's resolution.
    """
    c = config or ColourRefineConfig()
    img = np.asarray(image)
    if img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] != 3:
        raise InputDataError(f"refine_mask: expected a BGR uint8 image (H, W, 3), got {img.dtype} {img.shape}")
    m0 = np.where(np.asarray(mask) > 0, np.uint8(255), np.uint8(0))
    if m0.ndim != 2:
        raise InputDataError(f"refine_mask: expected a 2-D mask, got shape {m0.shape}")
    H, W = img.shape[:2]
    s = min(1.0, c.height / H)
    size = (max(1, int(round(W * s))), max(1, int(round(H * s))))
    small = cv2.resize(img, size, interpolation=cv2.INTER_AREA) if s != 1.0 else img
    m = cv2.resize(m0, size, interpolation=cv2.INTER_AREA) >= 128 if m0.shape != (size[1], size[0]) else m0 > 0
    h = size[1]
    if m.sum() < c.min_area * m.size:
        return m0
    mu8 = m.view(np.uint8) * np.uint8(255)
    k_band = _disc(2 * c.band * h)
    near = cv2.dilate(mu8, k_band) > 0 if k_band is not None else m
    k_in = _disc(2 * c.erode * h)
    inner = cv2.erode(mu8, k_in) > 0 if k_in is not None else m
    holes = (_filled(mu8) > 0) & ~m
    gc = np.full(m.shape, cv2.GC_BGD, np.uint8)
    gc[near] = cv2.GC_PR_BGD
    gc[m | holes] = cv2.GC_PR_FGD
    if plate is not None:
        pl = np.clip(np.rint(np.asarray(plate, dtype=np.float32)), 0, 255).astype(np.uint8)
        if pl.shape != img.shape:
            raise InputDataError(f"refine_mask: plate of shape {pl.shape} for an image of shape {img.shape}")
        pl = cv2.resize(pl, size, interpolation=cv2.INTER_AREA) if s != 1.0 else pl
        diff = cv2.cvtColor(cv2.absdiff(small, pl), cv2.COLOR_BGR2GRAY).astype(np.float32)
        gc[near & ~m & ~holes & (diff <= c.plate_tol)] = cv2.GC_BGD
        sure = inner & (diff >= c.sure_diff)
    else:
        sure = inner
    gc[sure] = cv2.GC_FGD
    if not sure.any() or not (gc == cv2.GC_BGD).any():
        return m0
    x, y, w, hh = cv2.boundingRect(near.view(np.uint8))
    pad = max(2, int(round(c.band * h)))
    x0, y0, x1, y1 = max(0, x - pad), max(0, y - pad), min(size[0], x + w + pad), min(h, y + hh + pad)
    sub = np.ascontiguousarray(gc[y0:y1, x0:x1])
    if not ((sub == cv2.GC_BGD) | (sub == cv2.GC_PR_BGD)).any():
        return m0
    bgd, fgd = np.zeros((1, 65), np.float64), np.zeros((1, 65), np.float64)
    cv2.grabCut(np.ascontiguousarray(small[y0:y1, x0:x1]), sub, None, bgd, fgd, int(c.iterations), cv2.GC_INIT_WITH_MASK)
    out = np.zeros(m.shape, np.uint8)
    out[y0:y1, x0:x1] = np.where((sub == cv2.GC_FGD) | (sub == cv2.GC_PR_FGD), np.uint8(255), np.uint8(0))
    if out.shape != m0.shape:
        out = np.where(cv2.resize(out, (m0.shape[1], m0.shape[0]), interpolation=cv2.INTER_LINEAR) >= 128,
                       np.uint8(255), np.uint8(0))
    return out


class ColourRefinedBackground:
    """A background model whose masks :func:`refine_mask` refines: ``segment_one(name, image)``
    and ``segment(images)`` as :class:`~hybridtrack.silhouettes.BackgroundModel`'s. ``plates``:
    ``name -> plate`` (e.g. a :class:`hybridtrack.background.BackgroundEstimate`'s), optional."""

    def __init__(self, model, plates=None, config: ColourRefineConfig | None = None) -> None:
        self.model = model
        self.config = config or ColourRefineConfig()
        self.plates = dict(plates or {})

    @property
    def names(self):
        return self.model.names

    def segment_one(self, name: str, image: np.ndarray) -> np.ndarray:
        return refine_mask(image, self.model.segment_one(name, image), self.plates.get(name), self.config)

    def segment(self, images) -> dict[str, np.ndarray]:
        return {n: self.segment_one(n, img) for n, img in images.items()}


def refine_front_end(front_end, config: ColourRefineConfig | None = None):
    """Make ``front_end`` (a :class:`~hybridtrack.pipeline.FrontEnd` that segments by a
    background model) refine its masks by colour; the plates of its background estimate are
    used when it has one. Returns ``front_end``."""
    if front_end.background is None:
        raise InputDataError("refine_front_end: the front end uses the sequence's own masks; nothing to refine")
    est = front_end.background_estimate
    plates = {n: est.plate(n) for n in est.cameras} if est is not None else None
    front_end.background = ColourRefinedBackground(front_end.background, plates, config)
    return front_end


__all__ = ["ColourRefineConfig", "ColourRefinedBackground", "refine_front_end", "refine_mask"]
