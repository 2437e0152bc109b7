"""The prior on each real motion class: the shape of Fig 4 (training error falls as M grows),
trained like the paper on 100 frames (120 Hz takes taken at 60 Hz)."""

from __future__ import annotations

import numpy as np
import pytest

from hybridtrack.mocap import load_motion
from hybridtrack.prior import VQPCAPrior

TRAIN = {
    "walking": ("walking/07_05.amc", 0),
    "jogging": ("jogging/HDM_bd_jogLeftCircle4StepsRstart_001_120.amc", 0),
    "boxing": ("boxing/135_06.amc", 240),  # the kata starts moving at frame ~240
}


@pytest.mark.parametrize("motion_class", sorted(TRAIN))
def test_reconstruction_error_falls_with_M(mocap_dir, motion_class):
    name, start = TRAIN[motion_class]
    clip = load_motion(mocap_dir / name, retarget_iterations=3)
    X = clip.poses[start::2][:100]
    assert X.shape == (100, 25)
    errors = []
    for M in (2, 5, 10, 20, 40):
        prior = VQPCAPrior(n_regions=M, n_dims=3, random_state=0).fit(X)
        h = prior.monitor_.history
        assert np.all(np.diff(h) <= 1e-12 * h[0])
        np.testing.assert_allclose(prior.transmat_.sum(axis=1), 1.0, atol=1e-12)
        errors.append(prior.reconstruction_error(X))
    print(motion_class, ["%.3g" % e for e in errors])
    assert all(b < a for a, b in zip(errors, errors[1:]))
    assert errors[-1] < 0.2 * errors[0]
