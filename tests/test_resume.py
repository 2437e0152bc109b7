"""Interrupted runs resume with the results of an uninterrupted one; an OUT holding a run is
refused, replaced or resumed; the run's one frames/s, its full configuration, overlays with a
legend, --frames errors as typed (issue 15)."""

from __future__ import annotations

import io
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import hybridtrack
from hybridtrack.api import track_sequence
from hybridtrack.cli import main
from hybridtrack.errors import InputDataError
from hybridtrack.tracker import Tracker
from scenes import rendered_walk, walk_prior

N_FRAMES = 10


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    root = tmp_path_factory.mktemp("resume")
    walk_prior(root, 120, clip_seed=21, n_regions=8)
    _, seq = rendered_walk(root / "seq", N_FRAMES, clip_seed=22, cameras=5, size=(200, 150), seed=1)
    full = root / "full"
    summary = track_sequence(seq, root / "model.npz", full, method="hybrid", particles=12, seed=3)
    return {"root": root, "seq": seq, "model": root / "model.npz", "full": full, "summary": summary}


def _arrays(out):
    with np.load(Path(out) / "track.npz") as f:
        return {k: f[k] for k in ("joints", "pose", "distance", "frames")}


def _same_track(a, b):
    A, B = _arrays(a), _arrays(b)
    for k in A:
        np.testing.assert_array_equal(A[k], B[k], err_msg=k)


@pytest.mark.parametrize("method, particles", [("hybrid", 12), ("pf", 60)])
def test_resume_after_an_interruption_gives_the_uninterrupted_results(scene, tmp_path, monkeypatch, method, particles):
    """pf as well as hybrid: its estimate depends on every particle and weight restored."""
    out = tmp_path / "out"
    full = scene["full"]
    if method != "hybrid":
        full = tmp_path / "full"
        track_sequence(scene["seq"], scene["model"], full, method=method, particles=particles, seed=3)
    step = Tracker.step
    calls = []

    def interrupted(self, *args, **kwargs):
        if len(calls) == 4:
            raise KeyboardInterrupt          # as Ctrl-C in the middle of the take
        calls.append(1)
        return step(self, *args, **kwargs)

    monkeypatch.setattr(Tracker, "step", interrupted)
    with pytest.raises(KeyboardInterrupt):
        track_sequence(scene["seq"], scene["model"], out, method=method, particles=particles, seed=3)
    monkeypatch.setattr(Tracker, "step", step)
    assert json.loads((out / "summary.json").read_text())["complete"] is False
    assert len((out / "frames.jsonl").read_text().splitlines()) == 4
    summary = track_sequence(scene["seq"], scene["model"], out, method=method, particles=particles, seed=3,
                             resume=True)
    assert summary["complete"] is True and summary["frames_done"] == N_FRAMES and summary["resumed_at_frame"] == 4
    assert summary["timing"]["frames_this_session"] == N_FRAMES - 4
    _same_track(out, full)
    assert len((out / "frames.jsonl").read_text().splitlines()) == N_FRAMES


def test_resume_after_a_kill(scene, tmp_path):
    """A real SIGKILL mid-take (no handler runs, no summary is written), then ``--resume``."""
    out = tmp_path / "out"
    script = (
        "import os, signal, sys\n"
        "from hybridtrack.tracker import Tracker\n"
        "from hybridtrack.cli import main\n"
        "step, n = Tracker.step, [0]\n"
        "def killed(self, *a, **k):\n"
        "    n[0] += 1\n"
        "    if n[0] == 7:\n"
        "        os.kill(os.getpid(), signal.SIGKILL)\n"
        "    return step(self, *a, **k)\n"
        "Tracker.step = killed\n"
        "sys.exit(main(sys.argv[1:]))\n")
    env = dict(os.environ, PYTHONPATH=str(Path(hybridtrack.__file__).resolve().parents[1]))
    argv = ["track", str(scene["seq"]), "--model", str(scene["model"]), "--out", str(out), "--particles", "12",
            "--seed", "3", "--quiet", "--body", "model"]
    proc = subprocess.run([sys.executable, "-c", script, *argv], env=env, capture_output=True, timeout=300)
    assert proc.returncode == -9, proc.stderr.decode()[-2000:]
    assert not (out / "summary.json").exists() and len((out / "frames.jsonl").read_text().splitlines()) == 6
    assert main(argv + ["--resume"]) == 0
    _same_track(out, scene["full"])


def test_resume_with_other_settings_is_refused(scene, tmp_path, monkeypatch):
    out = tmp_path / "out"
    step = Tracker.step

    def interrupted(self, *args, **kwargs):
        if self._frame >= 2:
            raise KeyboardInterrupt
        return step(self, *args, **kwargs)

    monkeypatch.setattr(Tracker, "step", interrupted)
    with pytest.raises(KeyboardInterrupt):
        track_sequence(scene["seq"], scene["model"], out, method="icp", seed=3)
    monkeypatch.setattr(Tracker, "step", step)
    with pytest.raises(InputDataError, match="other settings .*config"):
        track_sequence(scene["seq"], scene["model"], out, method="icp", seed=4, resume=True)
    # Threads do not change the results, so a resume may use another number of them.
    s = track_sequence(scene["seq"], scene["model"], out, method="icp", seed=3, threads=1, resume=True)
    assert s["complete"] and s["resumed_at_frame"] == 2


def test_an_out_holding_a_run_is_refused_then_replaced_cleanly(scene, tmp_path, capsys):
    out = tmp_path / "out"
    argv = ["track", str(scene["seq"]), "--model", str(scene["model"]), "--out", str(out), "--method", "icp",
            "--frames", "0:4", "--quiet"]
    assert main(argv + ["--overlays", "2", "--export", "trc,c3d"]) == 0
    assert sorted(p.name for p in (out / "overlays").iterdir()) == ["000000.png", "000002.png"]
    assert (out / "track.trc").is_file() and (out / "track.c3d").is_file()
    capsys.readouterr()
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "--resume" in err and "--overwrite" in err
    assert main(argv + ["--overwrite", "--frames", "0:3"]) == 0
    assert not (out / "overlays").exists() and not (out / "track.trc").exists()   # nothing of the old run left
    assert len((out / "frames.jsonl").read_text().splitlines()) == 3


def test_frames_outside_the_sequence_say_what_was_typed_and_leave_nothing(scene, tmp_path, capsys):
    out = tmp_path / "out"
    rc = main(["track", str(scene["seq"]), "--model", str(scene["model"]), "--out", str(out), "--frames", "100:120"])
    err = capsys.readouterr().err
    assert rc == 2 and "--frames 100:120" in err and f"has {N_FRAMES} frames" in err
    assert not out.exists()


def test_summary_holds_the_full_configuration_and_one_frames_per_second(scene):
    s = json.loads((scene["full"] / "summary.json").read_text())
    assert s["model"] == str(scene["model"].resolve())
    assert s["frames"] == {"start": 0, "stop": N_FRAMES, "requested": "0:"}
    assert s["config"]["filter"]["n_particles"] == 12 and s["particles"] == 12 and s["seed"] == 3
    assert s["fps"] == 60.0
    t = s["timing"]
    assert t["frames_per_second"] == pytest.approx(N_FRAMES / t["wall_seconds"])
    assert t["seconds_per_frame"] * t["frames_per_second"] == pytest.approx(1.0)
    with np.load(scene["full"] / "track.npz") as f:
        assert float(f["fps"]) == 60.0           # what the exports read


def test_progress_line_has_rate_eta_and_explains_d():
    from hybridtrack.frames import FrameResult
    from hybridtrack.pipeline import _Progress

    stream = io.StringIO()
    bar = _Progress(20, enabled=True, done=5, stream=stream)
    r = FrameResult(frame=6, pose=np.zeros(25), joints=np.zeros((15, 3)), distance=123.4, seconds=0.1, n_points=900,
                    ess=3.0)
    bar.update(r)
    text = stream.getvalue()
    assert "6/20 frames" in text and "frames/s" in text and "ETA " in text and "D 123 mm^2" in text


def test_overlays_have_a_legend_no_empty_cell_and_a_sensible_size(tmp_path):
    import cv2

    from hybridtrack.cameras import Rig
    from hybridtrack.mocap import procedural
    from hybridtrack.pipeline import ESTIMATE_BGR, TRUTH_BGR, write_overlays
    from hybridtrack.sequence import Sequence
    from hybridtrack.synth import SynthConfig, render_sequence

    clip = procedural.generate("walk", 1, fps=60.0, seed=2)
    seq = Sequence.open(render_sequence(clip, tmp_path / "seq", rig=Rig.default(7, (640, 480)),
                                        config=SynthConfig(seed=0, n_background=1)))
    track = {"frames": np.array([0]), "joints": np.asarray(seq.ground_truth.joints)[:1] + 30.0}
    (path,) = write_overlays(seq, track, tmp_path / "overlays", every=1, gt=seq.ground_truth)
    img = cv2.imread(str(path))
    assert img.shape == (2 * 240, 4 * 320, 3)              # 7 tiles at 320 x 240, legend in the 8th cell
    assert path.stat().st_size < 1.5e6
    legend = img[240:, 3 * 320:]
    assert legend.max() > 0                                  # not an empty black cell
    for color in (ESTIMATE_BGR, TRUTH_BGR):
        assert np.any(np.all(np.abs(legend.astype(int) - color) < 40, axis=2)), color


def test_the_checkpoint_covers_every_state_attribute_of_the_tracker(scene):
    """A state attribute added to Tracker must be added to the checkpoint, or resume would
    silently differ: the attributes besides the fixed parts are exactly the saved ones."""
    from hybridtrack.api import load_prior, make_tracker
    from hybridtrack.checkpoint import STATE_ATTRIBUTES

    t = make_tracker(load_prior(scene["model"]), "hybrid")
    # rate and _start_model: what the frame rate made of the config (hybridtrack.rate), fixed too.
    fixed = {"config", "prior", "body", "limits", "proposal", "model", "rate", "_start_model"}
    assert set(vars(t)) - fixed == set(STATE_ATTRIBUTES)
    # The proposal's own memory (the gate's recent D) goes through its state()/restore().
    assert set(vars(t.proposal)) - {"config", "n_particles"} == {"_recent"}
    t.proposal.restore({"recent_d": np.array([1.0, 2.0])})
    assert t.proposal.state()["recent_d"].tolist() == [1.0, 2.0]
