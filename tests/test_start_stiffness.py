"""The start-up's refinement stiffness per stage (InitConfig.stiffness, limb_stiffness,
stiffness_coarse_only; README robustness item 25): each stage of the initialisation refines with
the stiffness it was given, frame-to-frame refinement keeps the configured one, and the defaults
change nothing."""

from __future__ import annotations

import numpy as np
import pytest

from hybridtrack.body import N_DOF
from hybridtrack.errors import InputDataError
from hybridtrack.frames import Observation
from hybridtrack.geometry import sample_surface
from hybridtrack.init import InitConfig
from hybridtrack.model import TrackingModel
from hybridtrack.tracker import FilterConfig, Tracker, TrackerConfig


def _obs():
    truth = np.zeros(N_DOF)
    truth[:3] = (0.0, 0.0, 1000.0)
    s = sample_surface(truth, 1200, rng=0)
    return Observation(s.points, s.normals)


def _stages(monkeypatch, init: InitConfig):
    """(stage, stiffness) of every refinement call of one initialisation; the limb search is a
    stub that calls its full and coarse refinements once each."""
    calls: list[tuple[str, float]] = []
    plain = TrackingModel.refine

    def spy(self, poses, obs, iterations=None):
        calls.append((stage[0], self.refine_config.stiffness, len(obs.points)))
        return plain(self, poses, obs, iterations)

    monkeypatch.setattr(TrackingModel, "refine", spy)
    cfg = TrackerConfig(filter=FilterConfig(method="icp", n_particles=4), threads=1,
                        init=InitConfig(headings=4, poses_per_heading=1, iterations=3, coarse_keep=1,
                                        coarse_iterations=2, **init))
    tracker = Tracker(cfg)
    stage = ["search"]

    def improve_start(x, d, refine_fn, prior, coarse_fn=None, reinit=False):
        stage[0] = "limb"
        coarse_fn(x[None, :])
        X, D = refine_fn(x[None, :])
        stage[0] = "frame"
        return X[0], float(D[0])

    tracker.proposal.improve_start = improve_start
    obs = _obs()
    tracker.step(obs)
    tracker.step(obs)
    n = len(obs.points)
    return {(s, "coarse" if m < n else "full", k) for s, k, m in calls}


def test_the_defaults_refine_every_stage_at_the_trackers_stiffness(monkeypatch):
    assert _stages(monkeypatch, {}) == {("search", "coarse", 5.0), ("search", "full", 5.0),
                                        ("limb", "coarse", 5.0), ("limb", "full", 5.0), ("frame", "full", 5.0)}


@pytest.mark.parametrize("init,expected", [
    ({"stiffness": 1.25}, {("search", "coarse", 1.25), ("search", "full", 1.25), ("limb", "coarse", 1.25),
                           ("limb", "full", 1.25), ("frame", "full", 5.0)}),
    ({"limb_stiffness": 1.25}, {("search", "coarse", 5.0), ("search", "full", 5.0), ("limb", "coarse", 1.25),
                                ("limb", "full", 1.25), ("frame", "full", 5.0)}),
    ({"stiffness": 1.25, "limb_stiffness": 5.0}, {("search", "coarse", 1.25), ("search", "full", 1.25),
                                                  ("limb", "coarse", 5.0), ("limb", "full", 5.0),
                                                  ("frame", "full", 5.0)}),
    ({"stiffness": 2.0, "stiffness_coarse_only": True}, {("search", "coarse", 2.0), ("search", "full", 5.0),
                                                         ("limb", "coarse", 2.0), ("limb", "full", 5.0),
                                                         ("frame", "full", 5.0)}),
])
def test_each_start_up_stage_refines_at_its_own_stiffness(monkeypatch, init, expected):
    assert _stages(monkeypatch, init) == expected


@pytest.mark.parametrize("bad", [{"stiffness": -1.0}, {"limb_stiffness": float("nan")}, {"stiffness": "soft"},
                                 {"stiffness_coarse_only": 1}])
def test_bad_start_stiffness_is_refused(bad):
    with pytest.raises(InputDataError, match="InitConfig"):
        InitConfig(**bad)
