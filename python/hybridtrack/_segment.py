"""The Rust core's MOG2 (rust/src/segment/mog2.rs) behind OpenCV's subtractor interface, so that
:class:`hybridtrack.silhouettes.BackgroundModel` drives either one the same way
(``SilhouetteConfig(backend="rust")``, the default, or ``"opencv"``, the tested reference:
tests/test_segment.py compares their masks).

The Rust model releases the GIL while it runs and starts no threads of its own: the front end's
scheduler runs a frame's cameras side by side (:class:`hybridtrack.pipeline.FrontEnd`). Testing
a frame (``learningRate=0``) reads the model and never changes it.
"""

from __future__ import annotations

import numpy as np

from . import _core
from .errors import InputDataError


class RustMog2:
    """``apply(image, learningRate)`` like ``cv2.BackgroundSubtractorMOG2``: a negative rate is
    the automatic one (and learns), ``0`` tests without learning; returns the mask (h, w) uint8,
    0 background, 127 shadow, 255 foreground. The model is made on the first image's shape."""

    def __init__(self, n_mixtures: int, history: int, var_threshold: float, shadows: bool, shadow_threshold: float) -> None:
        self._settings = dict(n_mixtures=int(n_mixtures), history=int(history), var_threshold=float(var_threshold),
                              shadows=bool(shadows), shadow_threshold=float(shadow_threshold))
        self._model: _core.Mog2 | None = None

    def apply(self, image: np.ndarray, learningRate: float = -1.0) -> np.ndarray:  # noqa: N803 - OpenCV's name
        img = np.ascontiguousarray(image if image.ndim == 3 else image[:, :, None], dtype=np.uint8)
        if self._model is None:
            self._model = _core.Mog2(*img.shape, **self._settings)
        if learningRate == 0 and self._model.frames > 0:
            return self._model.classify(img)
        return self._model.learn(img, float(learningRate))

    def foreground(self, image: np.ndarray, halve: bool = False) -> np.ndarray:
        """255 where ``apply(image, 0)`` gives 255, else 0 (shadows are background), from a
        fitted model; ``halve``: ``image`` is twice the model's size and is halved first
        (2 x 2 area means, ``cv2.resize(..., INTER_AREA)``'s bytes), all in one pass in the core."""
        if self._model is None or self._model.frames == 0:
            raise InputDataError("RustMog2.foreground called before any background frame was learned")
        img = np.ascontiguousarray(image if image.ndim == 3 else image[:, :, None], dtype=np.uint8)
        return self._model.foreground(img, bool(halve))
