"""The first frame's global search (init.py): the coarse-to-fine stage finds the pose the full
search finds, refines only its best few fully, and bad settings are refused."""

import numpy as np
import pytest

from hybridtrack.body import N_DOF, BodyDimensions, JointLimits, joint_positions
from hybridtrack.errors import InputDataError
from hybridtrack.geometry import sample_surface
from hybridtrack.init import InitConfig, global_search
from hybridtrack.refine import RefineConfig, refine

BODY, LIMITS = BodyDimensions(), JointLimits()


def _scene():
    truth = np.zeros(N_DOF)
    truth[:3] = (150.0, -80.0, 1000.0)
    truth[5] = 2.0  # a heading between the searched ones (multiples of 30 degrees)
    truth[[17, 21]] = -0.3  # knees a little bent: the limits break the front/back ambiguity
    s = sample_surface(truth, 1200, BODY, rng=0)
    noise = np.random.default_rng(1).normal(0.0, 2.0, s.points.shape)
    return truth, s.points + noise, s.normals


def _searcher(points, normals, calls):
    cfg = RefineConfig(stiffness=5.0)

    def full(X):
        calls.append(("full", len(X), len(points)))
        r = refine(X, points, normals, BODY, LIMITS, RefineConfig(max_iter=15, stiffness=5.0), threads=1)
        return r.poses, r.distance

    def coarse(X, p, n, iterations):
        calls.append(("coarse", len(X), len(p)))
        r = refine(X, p, n, BODY, LIMITS, RefineConfig(max_iter=iterations, stiffness=cfg.stiffness), threads=1)
        return r.poses, r.distance

    return full, coarse


def test_the_coarse_stage_finds_the_full_searchs_pose_refining_few_fully():
    truth, points, normals = _scene()
    config = InitConfig(headings=8, poses_per_heading=1)
    calls_full, calls_coarse = [], []
    full, _ = _searcher(points, normals, calls_full)
    best_full, d_full = global_search(points, normals, BODY, LIMITS, None, full, config, keep=2)
    full2, coarse = _searcher(points, normals, calls_coarse)
    config = InitConfig(headings=8, poses_per_heading=1, coarse_keep=3)
    best, d = global_search(points, normals, BODY, LIMITS, None, full2, config, keep=2, coarse_fn=coarse)
    # Without the coarse stage: all 8 candidates refined fully. With it: all 8 on every 4th
    # point, then only the best 3 on all of them.
    assert calls_full == [("full", 8, len(points))]
    assert calls_coarse == [("coarse", 8, len(points[::4])), ("full", 3, len(points))]
    assert best.shape == (2, N_DOF) and d.shape == (2,)
    error = np.linalg.norm(joint_positions(best[0], BODY) - joint_positions(truth, BODY), axis=-1).mean()
    error_full = np.linalg.norm(joint_positions(best_full[0], BODY) - joint_positions(truth, BODY), axis=-1).mean()
    assert error < 15.0 and error_full < 15.0, (error, error_full)
    assert d[0] <= 1.05 * d_full[0]


def test_few_points_or_few_candidates_skip_the_coarse_stage():
    _, points, normals = _scene()
    calls = []
    full, coarse = _searcher(points[:20], normals[:20], calls)
    global_search(points[:20], normals[:20], BODY, LIMITS, None, full, InitConfig(headings=4, poses_per_heading=1),
                  coarse_fn=coarse)
    assert [c[0] for c in calls] == ["full"]


@pytest.mark.parametrize("bad", [dict(coarse_stride=0), dict(coarse_iterations=0), dict(coarse_keep=-1),
                                 dict(headings=0), dict(coarse_stride=2.5), dict(coarse_keep=True)])
def test_bad_init_settings_are_refused(bad):
    with pytest.raises(InputDataError, match="InitConfig"):
        InitConfig(**bad)
