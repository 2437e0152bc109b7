"""The smoother in the run loop (pipeline.track) and the post-hoc filter of ``track --filter``."""

import json

import numpy as np
import pytest

from hybridtrack.body import DOF_INDEX, N_DOF, forward_kinematics
from hybridtrack.cli import main as cli_main
from hybridtrack.frames import Observation
from hybridtrack.geometry import sample_surface
from hybridtrack.pipeline import track
from hybridtrack.smoothing import ButterworthConfig, FixedLagSmoother, SmootherConfig, jitter
from hybridtrack.tracker import FilterConfig, Tracker, TrackerConfig

T = 14


def _walk():
    t = np.arange(T) / 60.0
    x = np.zeros((T, N_DOF))
    x[:, 2], x[:, 1] = 950.0, 1200.0 * t
    x[:, DOF_INDEX["r_hip_rx"]], x[:, DOF_INDEX["l_hip_rx"]] = 0.4 * np.sin(4 * t), -0.4 * np.sin(4 * t)
    x[:, DOF_INDEX["r_knee_rx"]] = -0.3 * (1 + np.sin(4 * t))
    x[:, DOF_INDEX["r_elbow_rx"]] = 0.3
    return x


@pytest.fixture(scope="module")
def observations():
    # Noisy surface samples of a walk: the refinement's fit jitters with the noise.
    rng = np.random.default_rng(7)
    out = []
    for f, x in enumerate(_walk()):
        s = sample_surface(x, 600, rng=f)
        out.append((f, Observation(s.points + rng.normal(0.0, 8.0, s.points.shape), s.normals)))
    return out


def _tracker(lag, threads=1):
    cfg = TrackerConfig(filter=FilterConfig(method="icp"), smoother=SmootherConfig(lag=lag), threads=threads, seed=3)
    return Tracker(cfg)


def test_the_run_loop_smooths_with_a_fixed_lag(observations):
    raw, _ = track(observations, _tracker(None))
    smooth, _ = track(observations, _tracker(3))
    assert list(smooth.frame_ids) == list(range(T)) == list(raw.frame_ids)
    fl = FixedLagSmoother(SmootherConfig().kalman, 60.0, lag=3)
    want = [p for p in (fl.push(x) for x in raw.poses) if p is not None] + fl.flush()
    np.testing.assert_allclose(smooth.poses, np.array(want), atol=1e-9)
    np.testing.assert_allclose(smooth.joints, forward_kinematics(smooth.poses).joints, atol=1e-9)
    np.testing.assert_array_equal(smooth.distance, raw.distance)
    assert not np.allclose(smooth.poses, raw.poses)


def test_smoothed_tracks_are_identical_for_any_thread_count(observations):
    a, _ = track(observations, _tracker(5, threads=1))
    b, _ = track(observations, _tracker(5, threads=2))
    np.testing.assert_array_equal(a.poses, b.poses)
    np.testing.assert_array_equal(a.joints, b.joints)


def test_an_interrupted_smoothed_run_keeps_every_tracked_frame(observations, tmp_path):
    def cut():
        for i, item in enumerate(observations):
            if i == 6:
                raise KeyboardInterrupt
            yield item

    with pytest.raises(KeyboardInterrupt):
        track(cut(), _tracker(5), out_dir=tmp_path / "cut")
    summary = json.loads((tmp_path / "cut" / "summary.json").read_text())
    assert summary["frames_done"] == 6 and summary["complete"] is False
    lines = (tmp_path / "cut" / "frames.jsonl").read_text().splitlines()
    assert [json.loads(x)["frame"] for x in lines] == list(range(6))


def test_the_post_hoc_filter_is_applied_and_recorded(observations, tmp_path):
    tr = _tracker(None)
    result, summary = track(observations, tr, out_dir=tmp_path / "out", post_filter=ButterworthConfig(cutoff_hz=4.0))
    assert summary["smoothing"] == {"lag": None, "filter": {"filter": "butterworth", "cutoff_hz": 4.0, "order": 2,
                                                            "fps": 60.0, "unfiltered_frames": []}}
    assert summary["config"]["smoother"]["lag"] is None
    assert TrackerConfig.from_dict(json.loads(json.dumps(summary["config"]))).smoother == SmootherConfig(lag=None)
    raw = [json.loads(x)["pose"] for x in (tmp_path / "out" / "frames.jsonl").read_text().splitlines()]
    with np.load(tmp_path / "out" / "track.npz") as z:
        # frames.jsonl and pose_raw: the filter's own estimates; pose: filtered (and returned).
        np.testing.assert_array_equal(z["pose_raw"], np.array(raw))
        np.testing.assert_array_equal(z["pose"], result.poses)
        assert not np.allclose(z["pose"], z["pose_raw"])
        np.testing.assert_allclose(z["joints"], forward_kinematics(z["pose"], tr.body).joints, atol=1e-9)
    assert (tmp_path / "out" / "track.bvh").exists()
    with np.load(tmp_path / "out" / "track.npz") as z:
        assert summary["motion"] == {"jitter_mm_per_frame2": pytest.approx(jitter(z["joints"]))}
    # A track shorter than the filter needs is left as it was, and says so.
    _, summary = track(observations[:5], _tracker(None), out_dir=tmp_path / "short", post_filter=ButterworthConfig())
    assert summary["smoothing"]["filter"]["unfiltered_frames"] == [[0, 4]]


def test_the_track_command_refuses_a_parameter_of_another_filter(tmp_path, capsys):
    code = cli_main(["track", str(tmp_path / "nowhere"), "--model", str(tmp_path / "m.npz"), "--out", str(tmp_path / "o"),
                     "--filter", "butterworth", "--window", "9"])
    assert code == 2
    assert "--window applies to --filter savgol, not --filter butterworth" in capsys.readouterr().err


def test_the_track_command_smooths_and_records_it(tmp_path, capsys):
    from hybridtrack.cameras import Rig
    from hybridtrack.mocap import procedural
    from hybridtrack.synth import SynthConfig, render_sequence

    clip = procedural.generate("walk", 12, fps=60.0, seed=5)
    seq = render_sequence(clip, tmp_path / "seq", rig=Rig.default(4, (200, 150)), config=SynthConfig(seed=1, n_background=4))
    model = tmp_path / "none.npz"
    base = ["track", str(seq), "--model", str(model), "--method", "icp", "--quiet"]
    from hybridtrack.prior import VQPCAPrior

    VQPCAPrior(n_regions=3, n_dims=2, random_state=0).fit(clip.poses).save(model)
    assert cli_main(base + ["--out", str(tmp_path / "a"), "--lag", "2", "--filter", "savgol", "--window", "5"]) == 0
    s = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert s["smoothing"]["lag"] == 2 and s["config"]["smoother"]["lag"] == 2
    # The run can be repeated from its summary: the smoother's settings come back.
    assert TrackerConfig.from_dict(s["config"]).smoother == SmootherConfig(lag=2)
    assert s["smoothing"]["filter"] == {"filter": "savgol", "window": 5, "polyorder": 2, "fps": 60.0, "unfiltered_frames": []}
    assert "metrics_raw" in s and s["motion"]["truth_jitter_mm_per_frame2"] > 0
    assert "lag 2 frames, filter savgol" in capsys.readouterr().out
    assert cli_main(base + ["--out", str(tmp_path / "b"), "--lag", "off"]) == 0
    s = json.loads((tmp_path / "b" / "summary.json").read_text())
    assert s["smoothing"] == {"lag": None, "filter": {"filter": "none", "fps": 60.0, "unfiltered_frames": []}}
    assert "metrics_raw" not in s


def test_export_applies_the_same_filter(observations, tmp_path):
    from hybridtrack.export import read_trc

    track(observations, _tracker(None), out_dir=tmp_path / "run")
    filtered, _ = track(observations, _tracker(None), out_dir=tmp_path / "ref", post_filter=ButterworthConfig(cutoff_hz=4.0))
    assert cli_main(["export", str(tmp_path / "run"), "--to", "trc", "--out", str(tmp_path / "f.trc"),
                     "--filter", "butterworth", "--cutoff", "4"]) == 0
    # The exported joints are those of track --filter with the same settings (read back z up, mm).
    np.testing.assert_allclose(read_trc(tmp_path / "f.trc")["joints"], filtered.joints, atol=1e-3)
    assert cli_main(["export", str(tmp_path / "run"), "--to", "csv", "--filter", "savgol", "--cutoff", "4"]) == 2
