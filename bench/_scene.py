"""The synthetic scene the benchmarks share: the model's own surface at a standing pose with
3 mm noise and 10 % outliers, and particles perturbed by up to 15 degrees per joint and 50 mm."""

import numpy as np

from hybridtrack import _reference as ref
from hybridtrack.body import N_DOF, BodyDimensions

BODY = BodyDimensions()


def truth_pose():
    x = np.zeros(N_DOF)
    x[2], x[5] = 1000.0, 0.4
    x[6:10] = (0.5, -0.4, 0.1, 0.8)
    x[10:14] = (0.2, 0.5, -0.1, 0.6)
    x[14:18] = (0.3, 0.0, 0.05, -0.5)
    x[18:22] = (-0.1, 0.05, 0.0, -0.2)
    x[22:25] = (0.1, 0.0, 0.2)
    return x


def scene(count, seed=0):
    rng = np.random.default_rng(seed)
    return ref.sample_surface(truth_pose(), BODY, count, rng, noise=3.0, outliers=0.1)


def particles(count, seed=1, deg=15.0, mm=50.0):
    rng = np.random.default_rng(seed)
    d = np.concatenate([rng.uniform(-mm, mm, (count, 3)), np.radians(rng.uniform(-deg, deg, (count, N_DOF - 3)))], 1)
    return truth_pose() + d
