"""The whole pipeline on generated data: render -> silhouettes -> hull -> track -> outputs."""

import json
import shutil
import threading

import numpy as np
import pytest

from hybridtrack.api import make_tracker, track_sequence
from hybridtrack.body import BodyDimensions
from hybridtrack.cli import main as cli_main
from hybridtrack.errors import HybridTrackError, InputDataError
from hybridtrack.evaluate import load_track
from scenes import rendered_walk, walk_prior

N_FRAMES = 24
# The bound this test holds the hybrid tracker to on a generated walk seen by 7 cameras at
# 320 x 240, self-initialised: every frame's mean joint error under 35 mm (measured: at most
# 21 mm; the renderer's body is not the cylinder model, so ~15 mm of joint offset is the floor).
FRAME_BOUND_MM = 35.0


@pytest.fixture(scope="session")
def walk(tmp_path_factory):
    root = tmp_path_factory.mktemp("walk")
    prior, _ = walk_prior(root, 160, clip_seed=11, n_regions=12)
    test, seq = rendered_walk(root / "seq", N_FRAMES, clip_seed=12, cameras=7, size=(320, 240), seed=3)
    return {"root": root, "seq": seq, "prior": prior, "model": root / "model.npz", "test": test}


def _errors(out, test):
    t = load_track(out)
    return np.linalg.norm(t["joints"] - test.joints[t["frames"]], axis=2).mean(axis=1)


def test_hybrid_tracks_every_frame_self_initialised(walk, tmp_path):
    summary = track_sequence(walk["seq"], walk["model"], tmp_path / "out", method="hybrid", threads=2, seed=0)
    err = _errors(tmp_path / "out", walk["test"])
    print(f"hybrid per-frame mean joint error (mm): max {err.max():.1f}, mean {err.mean():.1f}")
    assert len(err) == N_FRAMES
    assert err.max() < FRAME_BOUND_MM
    assert summary["metrics"]["frames_over_100mm"] == 0 and summary["complete"] is True
    for name in ("track.npz", "track.bvh", "summary.json", "frames.jsonl"):
        assert (tmp_path / "out" / name).exists()
    t = load_track(tmp_path / "out")
    assert t["joints"].shape == (N_FRAMES, 15, 3) and t["pose"].shape == (N_FRAMES, 25)
    assert list(t["joint_names"])[:3] == ["pelvis", "thorax", "head"] and len(t["dof_names"]) == 25
    assert np.all(np.isfinite(t["distance"])) and np.all(t["seconds"] > 0)
    cfg = json.loads((tmp_path / "out" / "summary.json").read_text())["config"]
    assert cfg["filter"]["method"] == "hybrid" and cfg["seed"] == 0


def test_one_and_two_threads_give_identical_tracks(walk, tmp_path):
    for t in (1, 2):
        track_sequence(walk["seq"], walk["prior"], tmp_path / f"t{t}", method="hybrid", threads=t, seed=4, stop=8)
    a, b = load_track(tmp_path / "t1"), load_track(tmp_path / "t2")
    np.testing.assert_array_equal(a["pose"], b["pose"])
    np.testing.assert_array_equal(a["distance"], b["distance"])


def test_two_trackers_in_two_python_threads_match_their_solo_runs(walk):
    from hybridtrack.pipeline import track
    from hybridtrack.sequence import Sequence

    def run(seed, sink):
        tr = make_tracker(walk["prior"], "hybrid", threads=1, seed=seed)
        result, summary = track(Sequence.open(walk["seq"]), tr, stop=6)
        assert summary is None
        sink[seed] = result.poses

    solo, both = {}, {}
    for s in (1, 2):
        run(s, solo)
    threads = [threading.Thread(target=run, args=(s, both)) for s in (1, 2)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    for s in (1, 2):
        np.testing.assert_array_equal(solo[s], both[s])


def test_an_interrupted_run_keeps_its_finished_frames(walk, tmp_path, monkeypatch):
    from hybridtrack import tracker as tracker_mod

    real_step = tracker_mod.Tracker.step
    calls = {"n": 0}

    def step(self, *a, **k):
        calls["n"] += 1
        if calls["n"] == 5:
            raise KeyboardInterrupt
        return real_step(self, *a, **k)

    monkeypatch.setattr(tracker_mod.Tracker, "step", step)
    with pytest.raises(KeyboardInterrupt):
        track_sequence(walk["seq"], walk["prior"], tmp_path / "cut", method="icp")
    t = load_track(tmp_path / "cut")
    assert list(t["frames"]) == [0, 1, 2, 3]
    summary = json.loads((tmp_path / "cut" / "summary.json").read_text())
    assert summary["frames_done"] == 4 and summary["complete"] is False


def test_icp_and_pf_baselines_run_and_hybrid_is_not_worse(walk, tmp_path):
    rmse = {}
    for method, particles in (("hybrid", None), ("icp", None), ("pf", 300)):
        s = track_sequence(walk["seq"], walk["prior"], tmp_path / method, method=method, particles=particles, seed=0)
        rmse[method] = s["metrics"]["rmse_mm"]
    print("RMSE mm:", rmse)
    assert rmse["hybrid"] <= min(rmse["icp"], rmse["pf"]) + 5.0


def test_cli_track_and_evaluate(walk, tmp_path, capsys):
    out = tmp_path / "cli"
    code = cli_main(["track", str(walk["seq"]), "--model", str(walk["model"]), "--out", str(out),
                     "--method", "icp", "--frames", "0:6", "--quiet", "--overlays", "5", "--plots"])
    assert code == 0
    assert (out / "overlays" / "000000.png").exists() and (out / "joint_angles.png").exists()
    assert cli_main(["evaluate", str(out)]) == 0
    text = capsys.readouterr().out
    assert "MPJPE" in text and "r_wrist" in text


def test_a_missing_model_gets_a_clear_message(walk, tmp_path, capsys):
    code = cli_main(["track", str(walk["seq"]), "--model", str(tmp_path / "none.npz"), "--out", str(tmp_path / "o")])
    assert code == 2
    assert "none.npz" in capsys.readouterr().err


def test_an_empty_silhouette_in_one_frame_is_tracked_through(walk, tmp_path):
    import cv2

    seq = tmp_path / "seq"
    shutil.copytree(walk["seq"], seq)
    # Frame 3 of every camera shows the empty scene: no silhouette, no hull points.
    for cam_dir in sorted((seq / "images").iterdir()):
        bg = sorted((seq / "background" / cam_dir.name).iterdir())[0]
        target = sorted(cam_dir.iterdir())[3]
        cv2.imwrite(str(target), cv2.imread(str(bg)))
    track_sequence(seq, walk["prior"], tmp_path / "out", method="hybrid", stop=8)
    t = load_track(tmp_path / "out")
    assert len(t["frames"]) == 8 and np.isnan(t["distance"][3]) and np.all(np.isfinite(t["pose"]))
    err = _errors(tmp_path / "out", walk["test"])
    assert err[4:].max() < FRAME_BOUND_MM


def test_one_camera_missing_tracks_on_and_a_bad_calibration_is_refused(walk, tmp_path):
    seq = tmp_path / "seq"
    shutil.copytree(walk["seq"], seq)
    # Camera folder gone for one frame: that frame goes on with six cameras.
    cam = sorted((seq / "images").iterdir())[0]
    sorted(cam.iterdir())[2].unlink()
    with pytest.warns(RuntimeWarning):
        track_sequence(seq, walk["prior"], tmp_path / "out", method="icp", stop=5)
    assert len(load_track(tmp_path / "out")["frames"]) == 5
    # A calibration that does not match the images (another image size) is refused with a clear error.
    bad = tmp_path / "bad"
    shutil.copytree(walk["seq"], bad)
    from hybridtrack.cameras import Rig

    Rig.default(7, (640, 480)).save(bad)
    with pytest.raises(HybridTrackError, match="size|640|320"):
        track_sequence(bad, walk["prior"], tmp_path / "out2", method="icp", stop=2)


def test_the_demo_runs_with_no_files(tmp_path, capsys):
    from hybridtrack.api import run_demo

    rows = run_demo(tmp_path / "demo", n_frames=6, size=(160, 120), methods=("hybrid", "icp", "pf"))
    assert [r["method"] for r in rows] == ["hybrid", "icp", "pf"]
    assert all(np.isfinite(r["metrics"]["rmse_mm"]) for r in rows)
    text = capsys.readouterr().out
    assert "RMSE" in text and (tmp_path / "demo" / "comparison.txt").exists()


def test_fast_punches_hybrid_against_icp(tmp_path):
    """Procedural boxing at 20 frames/s: wrists move at up to ~5 m/s, 25 cm between frames.

    Recorded honestly: with the stiffened refinement and hands on the forearms, refinement alone
    (icp) no longer loses these punches; the hybrid filter tracks them as well, with either form
    of the sampling step (every frame's mean joint error under 40 mm, RMSE within a few mm of
    each other). The paper's icp loses boxing; ours does not, here or on the real kata."""
    import dataclasses

    from hybridtrack.cameras import Rig
    from hybridtrack.mocap import procedural
    from hybridtrack.prior import VQPCAPrior
    from hybridtrack.synth import SynthConfig, render_sequence
    from hybridtrack.tracker import TrackerConfig

    body = BodyDimensions()
    train = procedural.generate("box", 200, fps=20.0, seed=21, body=body)
    test = procedural.generate("box", 24, fps=20.0, seed=22, body=body)
    prior = VQPCAPrior(n_regions=12, n_dims=3, random_state=0).fit(train.poses)
    prior.body = body
    seq = render_sequence(test, tmp_path / "seq", rig=Rig.default(7, (320, 240)), config=SynthConfig(seed=5))
    worst, rmse = {}, {}
    paper = TrackerConfig()
    paper = dataclasses.replace(paper, filter=dataclasses.replace(paper.filter, keep_residual=False, subspace_scale=1.0))
    for name, method, cfg in (("hybrid", "hybrid", None), ("icp", "icp", None), ("hybrid-eq28", "hybrid", paper)):
        s = track_sequence(seq, prior, tmp_path / name, method=method, seed=0, config=cfg)
        worst[name] = float(_errors(tmp_path / name, test).max())
        rmse[name] = s["metrics"]["rmse_mm"]
    print("worst frame (mm):", worst, "RMSE (mm):", rmse)
    assert max(worst.values()) < 40.0
    assert abs(rmse["hybrid"] - rmse["icp"]) < 8.0 and abs(rmse["hybrid-eq28"] - rmse["hybrid"]) < 8.0


def test_the_summary_returned_is_the_one_written(walk, tmp_path):
    from hybridtrack.tracker import TrackerConfig

    summary = track_sequence(walk["seq"], walk["prior"], tmp_path / "out", method="icp", stop=3, seed=5)
    written = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert json.loads(json.dumps(summary)) == written
    # The saved config makes the same tracker config again, with the particles actually used
    # (not None for "the method's default") and the take's frame rate (hybridtrack.rate).
    cfg = TrackerConfig.from_dict(written["config"])
    assert cfg.filter.fps == written["fps"] == 60.0
    assert cfg.filter.method == "icp" and cfg.seed == 5 and cfg.to_dict() == make_tracker(
        walk["prior"], "icp", particles=1, seed=5, fps=60.0).config.to_dict()
    with pytest.raises(InputDataError, match="magic"):
        TrackerConfig.from_dict({"filter": {"magic": 1}})


def test_one_frame_observed_directly_equals_the_streamed_one(walk):
    """FrontEnd.observe(frame), the entry for Tracker.step on one frame, agrees with the path
    run() streams through."""
    from hybridtrack.pipeline import FrontEnd
    from hybridtrack.sequence import Sequence

    seq = Sequence.open(walk["seq"])
    fe = FrontEnd(seq)
    direct, _ = fe.observe(seq.read_frame(2))
    streamed, _, problems = fe.observe_index(2)
    assert not problems and len(direct.points) > 300
    np.testing.assert_array_equal(direct.points, streamed.points)
    np.testing.assert_array_equal(direct.normals, streamed.normals)
