"""The hybrid filter leaves what refinement alone gives only on evidence (issue 12, fourth round):
the initialisation's limb search must lower D by ``HybridConfig.search_margin``, and a frame's
estimate leaves the refined particle 0 only for a particle ``FilterConfig.anchor_margin`` better."""

from __future__ import annotations

import numpy as np
import pytest

from hybridtrack.errors import InputDataError
from hybridtrack.proposals import HybridConfig, HybridProposal
from hybridtrack.tracker import FilterConfig, Tracker, TrackerConfig


def _scaled_refine(factor):
    """A refinement stub: every candidate comes back as it went in, with D ``factor`` times 100."""
    def refine_fn(X):
        return X.copy(), np.full(len(X), 100.0 * factor)
    return refine_fn


@pytest.mark.parametrize("factor,margin,accepted", [(0.95, 0.1, False), (0.86, 0.1, True), (0.95, 0.0, True),
                                                     (0.91, 0.1, False), (0.89, 0.1, True)])
def test_the_limb_search_is_kept_only_if_it_lowers_d_by_the_margin(factor, margin, accepted):
    """On the robustness bench the search lowered D by 5 % with wrong limbs (jogging, 3 cameras)
    and by 14 % with right ones (kicks, 3 cameras): a 10 % margin tells them apart."""
    x0 = np.full(25, 0.2)
    x, d = HybridProposal(HybridConfig(search_margin=margin)).improve_start(x0, 100.0, _scaled_refine(factor), None)
    if accepted:
        assert d == pytest.approx(100.0 * factor) and not np.array_equal(x, x0)
    else:
        assert d == 100.0 and np.array_equal(x, x0)


class _Stub:
    """A stand-in for the motion prior: ``_estimate`` never samples."""


def _tracker(margin, **hybrid):
    cfg = TrackerConfig(filter=FilterConfig(anchor_margin=margin, **hybrid))
    tracker = Tracker(cfg, prior=_Stub())
    tracker.particles = np.arange(3 * 25, dtype=float).reshape(3, 25)
    return tracker


@pytest.mark.parametrize("d,margin,row", [([100.0, 97.0, 99.0], 0.04, 0), ([100.0, 97.0, 95.0], 0.04, 2),
                                          ([100.0, 97.0, 99.0], 0.0, 1), ([90.0, 97.0, 99.0], 0.04, 0)])
def test_the_estimate_stays_on_particle_0_unless_a_sample_fits_clearly_better(d, margin, row):
    tracker = _tracker(margin)
    est, d_est = tracker._estimate(np.array(d), None)
    np.testing.assert_array_equal(est, tracker.particles[row])
    assert d_est == d[row]


def test_the_hysteresis_needs_particle_0_to_be_the_refined_last_estimate():
    # Without keep_previous (the paper's particles, all sampled) particle 0 is one sample among
    # others: the lowest D is the estimate.
    tracker = _tracker(0.04, keep_previous=False)
    est, _ = tracker._estimate(np.array([100.0, 97.0, 99.0]), None)
    np.testing.assert_array_equal(est, tracker.particles[1])


def test_the_margins_are_checked():
    for bad in ({"anchor_margin": -0.1}, {"anchor_margin": 1.0}, {"search_margin": 1.0}, {"search_margin": -0.01}):
        with pytest.raises(InputDataError, match="margin"):
            FilterConfig(**bad).proposal()


def test_a_three_camera_jog_that_refinement_alone_holds_is_not_spoiled_by_sampling():
    """A procedural jog at 60 Hz seen by 3 cameras (320 x 240), which refinement alone tracks:
    measured icp 21.4 mm mean joint error, hybrid 21.4 (21.8 with both margins 0, as before this
    round; 21.9 with search_margin 0, 21.5 with anchor_margin 0). Held to: hybrid within 0.2 mm
    of icp."""
    from test_tracker_robust import _case, _errors

    prior, obs, truth = _case("jog", 60.0, 3, 30, (320, 240), seed=5)
    icp, hybrid = _errors(prior, obs, truth, "icp"), _errors(prior, obs, truth, "hybrid")
    print(f"3-camera jog: icp {icp.mean():.1f}, hybrid {hybrid.mean():.1f} mm")
    assert hybrid.mean() <= icp.mean() + 0.2
