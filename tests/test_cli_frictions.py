"""The rough edges a new user hit (issue 15), each checked where it could come back."""

from __future__ import annotations

import json

import pytest

import hybridtrack.mocap
from hybridtrack.cli import main
from hybridtrack.mocap.procedural import generate


def test_synth_records_the_skeleton_it_found_and_reports_an_eta(tmp_path, monkeypatch, capsys):
    take = tmp_path / "07_05.amc"
    take.write_text("stand-in\n")
    (tmp_path / "07.asf").write_text("stand-in\n")
    seen = []

    def fake_load_motion(path, skeleton=None, fps=None):
        seen.append(skeleton)
        return generate("walk", 3, fps=120.0, seed=0)

    monkeypatch.setattr(hybridtrack.mocap, "load_motion", fake_load_motion, raising=False)
    out = tmp_path / "SEQ"
    assert main(["synth", str(take), "--out", str(out), "--cameras", "1", "--size", "32x24", "--fps", "120",
                 "--background-frames", "0"]) == 0
    meta = json.loads((out / "synth.json").read_text())
    assert meta["motion"]["skeleton"] == str(tmp_path / "07.asf") and seen == [str(tmp_path / "07.asf")]
    err = capsys.readouterr().err
    assert "synth: frame 1/3" in err and "synth: frame 3/3" in err and "ETA" in err   # every frame, with ETA


def test_synth_refusal_names_the_flag(tmp_path, capsys):
    (tmp_path / "SEQ").mkdir()
    (tmp_path / "SEQ" / "x").write_text("")
    assert main(["synth", "walk", "--out", str(tmp_path / "SEQ"), "--frames", "0:2", "--quiet"]) == 2
    assert "--overwrite" in capsys.readouterr().err


def test_a_text_file_as_model_gets_a_clear_message_not_pickle_advice(tmp_path):
    from hybridtrack.api import load_prior
    from hybridtrack.errors import ModelFileError

    path = tmp_path / "model.npz"
    path.write_text("n_regions: 20\n")
    with pytest.raises(ModelFileError) as exc:
        load_prior(path)
    msg = str(exc.value)
    assert "pickle" not in msg and "a text file, not a readable model" in msg and "hybridtrack train" in msg
