"""Hypothesis strategies shared by the tests: poses inside the joint limits, point clouds."""

import numpy as np
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from hybridtrack.body import DOF_NAMES, JointLimits

_LIMITS = JointLimits()
_BOUNDS = [
    (-2000.0, 2000.0) if i < 3 else (-np.pi, np.pi) if not np.isfinite(_LIMITS.lower[i]) else (_LIMITS.lower[i], _LIMITS.upper[i])
    for i in range(len(DOF_NAMES))
]


@st.composite
def poses(draw):
    """A pose inside the default joint limits, the pelvis anywhere in a 4 m box."""
    return np.array([draw(st.floats(lo, hi, allow_nan=False)) for lo, hi in _BOUNDS])


def points(n_min=1, n_max=60, scale=1500.0):
    return st.integers(n_min, n_max).flatmap(
        lambda n: arrays(np.float64, (n, 3), elements=st.floats(-scale, scale, allow_nan=False, width=64))
    )
