"""Shape from the person (issue 11): the body estimated from the hull jointly with the poses."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hybridtrack.body import DOF_INDEX, BodyDimensions
from hybridtrack.calibrate import (
    FACTORS, OFFSETS, BodyEstimate, CalibrateConfig, body_from_factors, estimate_body, load_estimate,
    neutral_value, prior_range, prior_reference, prior_sds, save_body,
)
from hybridtrack.geometry import sample_surface

from test_synth import walk_poses

#: The training actor's skeleton (the reference the estimate starts from and the priors centre on).
REFERENCE = BodyDimensions()


def hull_of(body, poses, seed=0, n=1500):
    """Points and normals on ``body``'s own visible surface at each pose: a hull the model can
    represent exactly (what the model's own renders give)."""
    out = []
    for t, x in enumerate(poses):
        s = sample_surface(x, n, body, rng=np.random.default_rng([seed, t]))
        out.append((s.points, s.normals))
    return out


def poses_for(body, n=6):
    """A walk whose pelvis stands at the body's height, with arms swinging out a little."""
    P = walk_poses(n * 6)[::6].copy()
    P[:, 2] += -950.0 + (-body.r_hip[2] + body.length("r_upper_leg") + body.length("r_lower_leg") + body.foot_height)
    P[:, DOF_INDEX["r_shoulder_ry"]] = -0.35
    P[:, DOF_INDEX["l_shoulder_ry"]] = 0.35
    return P


def in_range(est: BodyEstimate) -> bool:
    return all(prior_range(k)[0] - 1e-6 <= est.factors[k] <= prior_range(k)[1] + 1e-6 for k in FACTORS)


def test_a_body_the_model_represents_is_recovered_from_its_own_hull():
    truth = {"scale": 0.9, "girth": 1.15, "legs": 1.03, "shoulders": 1.06}
    body = body_from_factors(REFERENCE, truth)
    X = poses_for(body)
    obs = hull_of(body, X)
    # Start from the poses as a tracker with the reference body would have them: a little off.
    start = X + np.random.default_rng(1).normal(0.0, 0.02, X.shape) * np.r_[np.full(3, 500.0), np.ones(22)]
    # Without the bias correction: it corrects the cylinders' bias on people, and this hull is the
    # model's own surface, which has none (tests/test_bias_correction.py tests the correction).
    est = estimate_body(obs, start, REFERENCE, config=CalibrateConfig(bias_correction=None))
    print(est.message, est.factors)
    assert est.accepted and est.d_after < est.d_before
    # The dimensions within a few mm (the factors overlap - the stature and a segment's own
    # factor both lengthen it - so it is the dimensions that must come back, not each factor).
    np.testing.assert_allclose(est.body.lengths, body.lengths, atol=8.0)
    np.testing.assert_allclose(est.body.radii, body.radii, atol=6.0)
    assert abs(est.body.r_shoulder[0] - body.r_shoulder[0]) < 8.0
    assert abs(est.body.r_hip[0] - body.r_hip[0]) < 8.0


def test_another_actors_body_20_percent_off_converges_towards_the_truth():
    truth = REFERENCE
    reference = REFERENCE.scaled(1.2)  # the training actor: 20 % larger in every length
    X = poses_for(truth)
    obs = hull_of(truth, X, seed=3)
    est = estimate_body(obs, X, reference)
    assert est.accepted and est.d_after < est.d_before
    before = np.abs(np.array(reference.lengths) - truth.lengths)
    after = np.abs(np.array(est.body.lengths) - truth.lengths)
    print(est.factors, after.round(1))
    assert np.all(after < 0.5 * before)
    assert est.factors["scale"] == pytest.approx(1 / 1.2, rel=0.03)


# The priors centred on the model's skeleton with the literature's spreads (seeds 0-2), and on the
# population skeleton with the actors' spreads (seeds 0-1).
@pytest.mark.parametrize("seed, skeleton, sd_from", [(0, "model", "literature"), (1, "model", "literature"),
                                                    (2, "model", "literature"), (0, "population", "population"),
                                                    (1, "population", "population")])
def test_estimation_never_raises_d_and_stays_in_the_priors_range(seed, skeleton, sd_from):
    config = CalibrateConfig(n_frames=4, free=FACTORS, prior_skeleton=skeleton, prior_sd=sd_from)
    reference = prior_reference(REFERENCE, config)
    sd = prior_sds(config)
    rng = np.random.default_rng(seed)
    # Some outside the range; every factor free, offsets too.
    f = {k: float(rng.normal(0.0, 1.5 * sd[k]) if k in OFFSETS else np.exp(rng.normal(0.0, 1.5 * sd[k])))
         for k in FACTORS}
    body = body_from_factors(reference, f)
    X = poses_for(body, 4)
    obs = hull_of(body, X, seed=seed, n=800)
    start = X + rng.normal(0.0, 0.05, X.shape) * np.r_[np.full(3, 300.0), np.ones(22)]
    est = estimate_body(obs, start, reference, config=config)
    assert all(prior_range(k, sd)[0] - 1e-6 <= est.factors[k] <= prior_range(k, sd)[1] + 1e-6 for k in FACTORS)
    assert est.prior_skeleton == skeleton and est.prior_sd == sd_from
    if est.accepted:
        # The D-fitted body's D (the acceptance test's); the contact girth after it may trade D
        # for the girth the hull's contact points give.
        assert est.d_fit < est.d_before
    else:
        kept = "the model's body" if skeleton == "model" else "the population body"
        assert est.body == reference and f"keeping {kept}" in est.message


def test_unseen_dimensions_stay_at_their_prior():
    # A hull without the arms (hidden, say, by a coat the silhouettes lost) says nothing of
    # their length or of where the shoulder joints sit: those factors stay at the prior.
    from hybridtrack.geometry import nearest_points

    body = body_from_factors(REFERENCE, {"arms": 1.1, "shoulders": 1.1, "scale": 0.95})
    X = poses_for(body, 4)
    no_arms = []
    for x, (p, n) in zip(X, hull_of(body, X, n=1500)):
        keep = ~np.isin(nearest_points(x, p, body).part, [1, 2, 3, 4])
        no_arms.append((p[keep], n[keep]))
    est = estimate_body(no_arms, X, REFERENCE, config=CalibrateConfig(n_frames=4))
    print(est.message, est.identified)
    assert not est.identified["arms"] and est.factors["arms"] == 1.0
    assert not est.identified["shoulders"] and est.factors["shoulders"] == 1.0
    assert est.identified["scale"] and est.factors["scale"] == pytest.approx(0.95, rel=0.03)


def test_a_poor_hull_falls_back_to_the_prior_with_a_message():
    X = poses_for(REFERENCE, 4)
    obs = [(p[:50], n[:50]) for p, n in hull_of(REFERENCE, X, n=400)]
    est = estimate_body(obs, X, REFERENCE)
    assert not est.accepted and est.body == REFERENCE
    assert "only 0 of the first 4 frames" in est.message and "keeping the model's body" in est.message


def test_body_json_round_trips_and_track_uses_it(tmp_path):
    from hybridtrack.api import make_tracker

    body = body_from_factors(REFERENCE, {"scale": 0.93, "girth": 1.1})
    est = BodyEstimate(body, True, {k: neutral_value(k) for k in FACTORS}, {k: True for k in FACTORS}, 300.0, 200.0, [0],
                       "test", 0.1, REFERENCE)
    path = tmp_path / "body.json"
    save_body(est, path)
    assert json.loads(path.read_text())["estimate"]["accepted"] is True
    assert BodyDimensions.load(path) == body
    tracker = make_tracker(None, method="icp", body=str(path))
    assert tracker.body == body
    # What a resumed 'track' reads back instead of estimating again.
    again = load_estimate(path)
    assert again.body == body and again.accepted and again.factors == est.factors and again.message == "test"
    BodyDimensions().save(tmp_path / "plain.json")
    assert load_estimate(tmp_path / "plain.json") is None


def test_offsets_and_segments_move_the_joints_they_name():
    from hybridtrack.body import JOINT_INDEX, forward_kinematics, rest_pose

    x = rest_pose(1000.0)
    j0 = forward_kinematics(x, REFERENCE).joints
    j = forward_kinematics(x, body_from_factors(REFERENCE, {"shoulder_forward": 20.0, "hip_height": 10.0,
                                                            "shanks": 1.1})).joints
    assert j[JOINT_INDEX["r_shoulder"], 1] - j0[JOINT_INDEX["r_shoulder"], 1] == pytest.approx(20.0)
    assert j[JOINT_INDEX["r_hip"], 2] - j0[JOINT_INDEX["r_hip"], 2] == pytest.approx(-10.0)
    shank = lambda jj: np.linalg.norm(jj[JOINT_INDEX["r_knee"]] - jj[JOINT_INDEX["r_ankle"]])  # noqa: E731
    assert shank(j) == pytest.approx(1.1 * shank(j0))
    with pytest.raises(Exception, match="free must name"):
        CalibrateConfig(free=("legs",))


def test_cli_calibrate_writes_a_body_that_track_reads(tmp_path, capsys):
    """``hybridtrack calibrate`` on a rendered walk, the model's skeleton 15 % too large."""
    from hybridtrack.cameras import Rig
    from hybridtrack.cli import main
    from hybridtrack.mocap import MocapClip
    from hybridtrack.prior import VQPCAPrior
    from hybridtrack.synth import SynthConfig, render_sequence

    clip = MocapClip.from_poses(walk_poses(8), BodyDimensions(), 60.0)
    seq = render_sequence(clip, tmp_path / "SEQ", rig=Rig.default(5, (200, 150)),
                          config=SynthConfig(n_background=1, write_masks=True, noise="none"))
    prior = VQPCAPrior(n_regions=3, n_dims=2, random_state=0).fit(walk_poses(60))
    prior.body = BodyDimensions().scaled(1.15)
    prior.save(tmp_path / "model.npz")
    out = tmp_path / "body.json"
    assert main(["calibrate", str(seq), "--model", str(tmp_path / "model.npz"), "--out", str(out), "--frames", "0:8",
                 "--threads", "1"]) == 0
    text = capsys.readouterr().out
    assert "wrote" in text and str(out) in text
    body = BodyDimensions.load(out)
    report = json.loads(out.read_text())["estimate"]
    print(report)
    assert report["accepted"] and report["factors"]["scale"] < 0.95
    legs = lambda b: b.length("r_upper_leg") + b.length("r_lower_leg")  # noqa: E731
    assert abs(legs(body) - legs(BodyDimensions())) < 0.5 * abs(legs(prior.body) - legs(BodyDimensions()))
    rc = main(["calibrate", str(seq), "--model", str(tmp_path / "model.npz"), "--out", str(out), "--frames", "20:30"])
    assert rc == 2 and "outside the sequence" in capsys.readouterr().err


def test_track_body_estimate_writes_out_body_json(tmp_path, capsys):
    """``track`` (``--body estimate``, the default): the body estimated first, written to
    OUT/body.json, reported."""
    from hybridtrack.cameras import Rig
    from hybridtrack.cli import main
    from hybridtrack.mocap import MocapClip
    from hybridtrack.prior import VQPCAPrior
    from hybridtrack.synth import SynthConfig, render_sequence

    clip = MocapClip.from_poses(walk_poses(6), BodyDimensions(), 60.0)
    seq = render_sequence(clip, tmp_path / "SEQ", rig=Rig.default(5, (200, 150)),
                          config=SynthConfig(n_background=1, write_masks=True, noise="none"))
    prior = VQPCAPrior(n_regions=3, n_dims=2, random_state=0).fit(walk_poses(60))
    prior.body = BodyDimensions().scaled(0.87)
    prior.save(tmp_path / "model.npz")
    out = tmp_path / "OUT"
    assert main(["track", str(seq), "--model", str(tmp_path / "model.npz"), "--out", str(out),
                 "--threads", "1", "--quiet"]) == 0
    assert "body estimated from" in capsys.readouterr().out
    summary = json.loads((out / "summary.json").read_text())
    assert summary["body_estimate"]["accepted"] and summary["body_estimate"]["factors"]["scale"] > 1.05
    assert BodyDimensions.load(out / "body.json") != prior.body


def test_track_body_model_and_body_model_options_reach_the_library(tmp_path, monkeypatch):
    """``--body model`` keeps the model's body, ``--body-model rounded`` selects the surface."""
    import hybridtrack.api
    from hybridtrack.cli import main

    seen = {}

    def fake(sequence, model, out, **kw):
        seen.update(kw)
        return {"frames_done": 0}

    monkeypatch.setattr(hybridtrack.api, "track_sequence", fake)
    assert main(["track", str(tmp_path), "--model", "m.npz", "--out", str(tmp_path / "o"), "--quiet"]) == 0
    assert seen["body"] == "estimate" and seen["body_model"] is None
    assert main(["track", str(tmp_path), "--model", "m.npz", "--out", str(tmp_path / "o"), "--quiet", "--body", "model",
                 "--body-model", "rounded"]) == 0
    assert seen["body"] == "model" and seen["body_model"] == "rounded"
