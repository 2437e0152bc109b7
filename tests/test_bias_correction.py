"""The body estimate's fixed bias correction (issue 11, fifth pass: bench/bias_correction.py)."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from hybridtrack import _bias_table
from hybridtrack.body import BodyDimensions
from hybridtrack.calibrate import CalibrateConfig, body_from_factors, correct_bias, estimate_body
from hybridtrack.errors import InputDataError

from test_calibrate import hull_of, poses_for

ROOT = Path(__file__).resolve().parents[1]


def test_the_correction_shortens_the_arms_only_and_only_for_the_cylinders():
    body = BodyDimensions()
    out, used = correct_bias(body, "arms")
    b = _bias_table.BIAS["cylinders"]
    assert used == b and 0.0 < b["upper_arm"] < 0.2 and 0.0 < b["forearm"] < 0.2
    L0, L1 = np.array(body.lengths), np.array(out.lengths)
    np.testing.assert_allclose(L1[[1, 3]], L0[[1, 3]] * math.exp(-b["upper_arm"]))
    np.testing.assert_allclose(L1[[2, 4]], L0[[2, 4]] * math.exp(-b["forearm"]))
    np.testing.assert_array_equal(L1[[0, 5, 6, 7, 8, 9]], L0[[0, 5, 6, 7, 8, 9]])
    assert replace(out, lengths=body.lengths) == body
    assert correct_bias(body, None) == (body, {})
    rounded = body.with_model("rounded")  # not learned on the rounded model: left as it is
    assert correct_bias(rounded, "arms") == (rounded, {})
    with pytest.raises(InputDataError, match="bias_correction"):
        CalibrateConfig(bias_correction="legs")


def test_the_table_is_what_the_committed_bench_learned_on_the_population_actors():
    """The shipped numbers are the mean over the bench's renders of the population's own actors
    (bench/results/shape6_bias.json), never of a test actor."""
    res = json.loads((ROOT / "bench" / "results" / "shape6_bias.json").read_text())
    takes = res["population_takes"]
    assert len(takes) == _bias_table.N_TAKES and all(k.startswith("pop_") for k in takes)
    for k in ("upper_arm", "forearm"):
        assert _bias_table.BIAS["cylinders"][k] == pytest.approx(np.mean([t[k] for t in takes.values()]), abs=1e-5)


def test_the_estimate_applies_the_correction_after_the_fit_and_records_it():
    reference = BodyDimensions()
    body = body_from_factors(reference, {"scale": 0.95, "girth": 1.1})
    X = poses_for(body, 4)
    obs = hull_of(body, X, n=800)
    plain = estimate_body(obs, X, reference, config=CalibrateConfig(n_frames=4, bias_correction=None))
    fixed = estimate_body(obs, X, reference, config=CalibrateConfig(n_frames=4))
    assert plain.accepted and fixed.accepted and plain.factors == fixed.factors
    assert fixed.body == correct_bias(plain.body)[0] and fixed.body != plain.body
    assert fixed.to_dict()["bias_correction"] == _bias_table.BIAS["cylinders"] and plain.to_dict()["bias_correction"] == {}
    assert "bias correction" in fixed.message and "bias correction" not in plain.message


def test_cli_calibrate_bias_correction_reaches_the_library(tmp_path, monkeypatch, capsys):
    import hybridtrack.calibrate
    from hybridtrack.calibrate import BodyEstimate
    from hybridtrack.cli import main

    seen = {}

    def fake(sequence, model, *, frames=None, threads=0, seed=0, config=None, body_model=None):
        seen["config"] = config
        body = BodyDimensions()
        return BodyEstimate(body, False, {}, {}, 1.0, 1.0, [], "kept", 0.0, body)

    monkeypatch.setattr(hybridtrack.calibrate, "calibrate_sequence", fake)
    out = tmp_path / "body.json"
    for args, want in (([], "arms"), (["--bias-correction", "none"], None), (["--bias-correction", "arms"], "arms")):
        assert main(["calibrate", str(tmp_path), "--model", "m.npz", "--out", str(out), *args]) == 0
        assert seen["config"].bias_correction == want
    assert CalibrateConfig().bias_correction == "arms"
    capsys.readouterr()
