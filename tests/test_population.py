"""The population skeleton as the body estimate's prior (issue 11): the shipped table's body,
and what the estimate records of it (that it never raises D and stays in the priors' range:
test_calibrate.test_estimation_never_raises_d_and_stays_in_the_priors_range)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hybridtrack.body import BodyDimensions
from hybridtrack.calibrate import (
    FACTORS, PRIOR_SD, CalibrateConfig, estimate_body, load_estimate, prior_reference, prior_sds, save_body,
)
from hybridtrack.errors import InputDataError
from hybridtrack.population import body_from_normalised, population_body, population_prior_sd, stature, symmetric

from test_calibrate import hull_of, poses_for


def test_the_population_body_has_the_stature_asked_and_is_symmetric():
    for s in (1500.0, 1750.0, 1950.0):
        body = population_body(s)
        assert stature(body) == pytest.approx(s, rel=1e-6)
        assert symmetric(body) == body
    # Its proportions are those of adults: legs about half the stature, shoulders wider than hips.
    b = population_body(1700.0)
    legs = b.length("r_upper_leg") + b.length("r_lower_leg")
    assert 0.45 < legs / 1700.0 < 0.55
    assert b.r_shoulder[0] - b.l_shoulder[0] > b.r_hip[0] - b.l_hip[0] > 0
    assert population_body(1700.0, "rounded").model == "rounded"
    with pytest.raises(InputDataError, match="positive length"):
        population_body(-1.0)
    with pytest.raises(InputDataError, match="38 finite"):
        body_from_normalised(np.zeros(5), 1700.0)


def test_prior_reference_and_spreads_follow_the_config():
    model = BodyDimensions().scaled(1.1).with_model("rounded")
    assert prior_reference(model, CalibrateConfig(prior_skeleton="model")) is model
    pop = prior_reference(model, CalibrateConfig(prior_skeleton="population"))
    assert pop.model == "rounded" and stature(pop) == pytest.approx(stature(model))
    assert pop == population_body(stature(model), "rounded")
    assert prior_sds(CalibrateConfig()) == PRIOR_SD
    wide = prior_sds(CalibrateConfig(prior_sd="population"))
    assert wide == population_prior_sd(PRIOR_SD)
    assert all(wide[k] >= PRIOR_SD[k] for k in FACTORS) and wide != PRIOR_SD
    for kwargs in ({"prior_skeleton": "actor"}, {"prior_sd": "wide"}):
        with pytest.raises(InputDataError, match="CalibrateConfig.prior_"):
            CalibrateConfig(**kwargs)


def test_the_prior_skeleton_is_recorded_in_body_json(tmp_path):
    config = CalibrateConfig(n_frames=4, prior_skeleton="population")
    reference = prior_reference(BodyDimensions(), config)
    X = poses_for(reference, 4)
    est = estimate_body(hull_of(reference, X, n=800), X, reference, config=config)
    save_body(est, tmp_path / "body.json")
    report = json.loads((tmp_path / "body.json").read_text())["estimate"]
    assert report["prior_skeleton"] == "population" and report["prior_sd"] == "literature"
    back = load_estimate(tmp_path / "body.json")
    assert back.prior_skeleton == "population" and back.body == est.body


def test_cli_calibrate_prior_skeleton_reaches_the_library_and_the_file(tmp_path, monkeypatch, capsys):
    import hybridtrack.calibrate
    from hybridtrack.calibrate import BodyEstimate
    from hybridtrack.cli import main

    seen = {}

    def fake(sequence, model, *, frames=None, threads=0, seed=0, config=None, body_model=None):
        seen["config"] = config
        body = prior_reference(BodyDimensions(), config)
        return BodyEstimate(body, False, {}, {}, 1.0, 1.0, [], "kept", 0.0, body, prior_skeleton=config.prior_skeleton)

    monkeypatch.setattr(hybridtrack.calibrate, "calibrate_sequence", fake)
    for choice in ("population", "model"):
        out = tmp_path / f"{choice}.json"
        assert main(["calibrate", str(tmp_path), "--model", "m.npz", "--out", str(out), "--prior-skeleton", choice]) == 0
        assert seen["config"].prior_skeleton == choice
        assert json.loads(out.read_text())["estimate"]["prior_skeleton"] == choice
    assert main(["calibrate", str(tmp_path), "--model", "m.npz", "--out", str(out)]) == 0
    assert seen["config"].prior_skeleton == "population" == CalibrateConfig().prior_skeleton
    capsys.readouterr()
