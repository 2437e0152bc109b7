"""`hybridtrack train` end to end."""

from __future__ import annotations

import pytest

from hybridtrack.cli import main
from hybridtrack.prior import VQPCAPrior


def test_train_on_procedural_motion(tmp_path, capsys):
    out = tmp_path / "m.npz"
    assert main(["train", "walk", "jog", "--out", str(out), "--regions", "6", "--dims", "2",
                 "--procedural-frames", "120"]) == 0
    assert "trained on 240 frames from 2 motion(s)" in capsys.readouterr().out
    prior = VQPCAPrior.load(out)
    assert prior.centers_.shape == (6, 21) and prior.bases_.shape == (6, 21, 2)
    assert prior.body is not None
    assert prior.clip_names == ["procedural:walk:seed=0:frames=120", "procedural:jog:seed=0:frames=120"]


def test_train_on_amc_with_skeleton_fps_and_frames(tmp_path, mocap_dir, capsys):
    out = tmp_path / "jog.npz"
    amc = mocap_dir / "jogging/09_06.amc"
    assert main(["train", str(amc), "--skeleton", str(mocap_dir / "jogging/09.asf"), "--out", str(out),
                 "--regions", "5", "--fps", "60", "--frames", "0:50"]) == 0
    assert "trained on 50 frames" in capsys.readouterr().out
    prior = VQPCAPrior.load(out)
    assert prior.clip_names == [str(amc)]
    assert 350 < prior.body.length("r_upper_leg") < 500  # the CMU subject's own skeleton


@pytest.mark.parametrize("argv,message", [
    (["train", "walk", "--out", "X", "--regions", "500"], "at least 500 training frames"),
    (["train", "nothing.bvh", "--out", "X"], "file not found"),
    (["train", "walk", "--out", "X", "--fps", "60", "--frames", "300:"], "leaves no frames"),
])
def test_train_errors_are_reported(tmp_path, capsys, argv, message):
    argv = [str(tmp_path / a) if a == "X" else a for a in argv]
    assert main(argv) == 2
    assert message in capsys.readouterr().err
