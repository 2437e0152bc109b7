"""Particle weights (after the ``particles`` library's ``Weights``): log-weights held once, with
the normalised weights and the effective sample size derived from them, and systematic
resampling. Immutable: a new frame's weights are a new object."""

from __future__ import annotations

from functools import cached_property

import numpy as np


class Weights:
    """``log_w (N,)``: unnormalised log-weights, e.g. ``log p(I | x)`` of Eq. 29 per particle.

    ``w (N,)``: normalised weights ``omega`` (sum to one); ``ess``: the effective sample size
    ``1 / sum(omega^2)``, between 1 and N."""

    def __init__(self, log_w):
        log_w = np.array(log_w, dtype=np.float64)
        log_w.setflags(write=False)
        object.__setattr__(self, "log_w", log_w)

    def __setattr__(self, name, value):
        raise AttributeError("Weights are immutable; make a new Weights object")

    def __len__(self) -> int:
        return len(self.log_w)

    @cached_property
    def w(self) -> np.ndarray:
        # omega_i = exp(log_w_i - max) / sum_j exp(log_w_j - max)
        w = np.exp(self.log_w - np.max(self.log_w))
        w /= w.sum()
        w.setflags(write=False)
        return w

    @cached_property
    def ess(self) -> float:
        return float(1.0 / np.sum(self.w**2))

    def resample(self, rng: np.random.Generator) -> np.ndarray:
        """Indices ``(N,)`` drawn by systematic resampling of these weights."""
        return systematic_resample(self.w, rng)


def systematic_resample(weights: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Systematic resampling: ``len(weights)`` indices into ``weights`` (which sum to 1); each
    index appears within one of ``N * w_i`` times."""
    n = len(weights)
    positions = (rng.random() + np.arange(n)) / n
    cum = np.cumsum(weights)
    cum[-1] = 1.0
    return np.searchsorted(cum, positions, side="left")


__all__ = ["Weights", "systematic_resample"]
