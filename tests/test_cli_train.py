"""``hybridtrack train --fps``: the prior is learnt at the rate the help names (issue 15, friction 3)."""

from __future__ import annotations

import numpy as np
import pytest

import hybridtrack.mocap
from hybridtrack.cli import main
from hybridtrack.mocap import MocapClip
from hybridtrack.prior import VQPCAPrior

from test_synth import walk_clip


@pytest.fixture
def amc_at_120(tmp_path, monkeypatch):
    """A stand-in 120 Hz AMC take of 121 frames (one second), the loader patched."""
    motion = tmp_path / "take.amc"
    motion.write_text("stand-in: the loader is patched\n")
    clip = walk_clip(121, fps=120.0)
    monkeypatch.setattr(hybridtrack.mocap, "load_motion", lambda path, skeleton=None, fps=None: clip, raising=False)
    return motion, clip


@pytest.mark.parametrize("argv, fps, n_frames", [([], 60.0, 61), (["--fps", "120"], 120.0, 121), (["--fps", "30"], 30.0, 31)])
def test_train_resamples_to_the_fps_it_names(amc_at_120, tmp_path, capsys, monkeypatch, argv, fps, n_frames):
    motion, clip = amc_at_120
    seen = []
    fit = VQPCAPrior.fit

    def spy(self, X, *args, **kwargs):
        seen.append(np.array(X))
        return fit(self, X, *args, **kwargs)

    monkeypatch.setattr(VQPCAPrior, "fit", spy)
    out = tmp_path / "model.npz"
    assert main(["train", str(motion), "--out", str(out), "--regions", "2", "--dims", "2"] + argv) == 0
    assert f"trained on {n_frames} frames from 1 motion(s) at {fps:g} fps" in capsys.readouterr().out
    # The prior learnt the take at the named rate (the 120 Hz frames only when 120 is asked for).
    (X,) = seen
    assert X.shape == (n_frames, clip.poses.shape[1])
    np.testing.assert_allclose(X, clip.resample(fps).poses, atol=1e-12)
    np.testing.assert_allclose(X[-1], clip.poses[-1], atol=1e-9)


def test_train_help_states_the_default_rate(capsys):
    with pytest.raises(SystemExit):
        main(["train", "--help"])
    assert "default 60" in " ".join(capsys.readouterr().out.split())


def test_train_rejects_a_non_positive_fps(amc_at_120, tmp_path, capsys):
    motion, _ = amc_at_120
    with pytest.raises(SystemExit) as exc:
        main(["train", str(motion), "--out", str(tmp_path / "m.npz"), "--fps", "0"])
    assert exc.value.code == 2 and "positive" in capsys.readouterr().err


def test_resample_keeps_the_span_and_interpolates():
    clip = walk_clip(5, fps=120.0)
    half = clip.resample(60.0)
    assert isinstance(half, MocapClip) and half.n_frames == 3 and half.fps == 60.0
    np.testing.assert_allclose(half.joints, clip.joints[::2], atol=1e-9)
    np.testing.assert_allclose(half.poses, clip.poses[::2], atol=1e-9)
    third = clip.resample(90.0)  # frames at 0, 1/90, 2/90, 3/90 s: 0, 1.33, 2.67, 4 source frames
    assert third.n_frames == 4
    np.testing.assert_allclose(third.joints[1], clip.joints[1] + (1 / 3) * (clip.joints[2] - clip.joints[1]), atol=1e-9)
