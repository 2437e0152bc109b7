"""``track --passes auto|1|2|3`` (hybridtrack.passes): with a plate ``auto`` is one pass, the run
bit-identical to ``--passes 1``; without one the later passes run (the background estimated again
with the previous track's model left out, the body refitted), a message each, and summary.json
records each pass's mean IoU; the footage settings scale with the frames' height."""
from __future__ import annotations

import json

import numpy as np
import pytest

from hybridtrack.cameras import Rig
from hybridtrack.errors import InputDataError
from hybridtrack.passes import footage_config, footage_silhouettes, resolve_passes
from hybridtrack.silhouettes import SilhouetteConfig
from hybridtrack.mocap import procedural
from hybridtrack.synth import SynthConfig, render_sequence


def test_auto_is_three_passes_only_where_the_background_is_estimated():
    assert resolve_passes("auto", True) == 3 and resolve_passes("auto", False) == 1
    assert resolve_passes("2", False) == 2 and resolve_passes(1, True) == 1
    with pytest.raises(InputDataError, match="passes must be one of"):
        resolve_passes("4", True)


def test_the_clean_up_scales_with_the_frames_height_never_below_the_defaults():
    d = SilhouetteConfig()
    full = footage_silhouettes(1920)
    assert (full.close_px, full.max_hole_area_px) == (9, 3000)       # tuned on the demo's 1920-px frames
    half = footage_silhouettes(960)
    assert (half.close_px, half.max_hole_area_px) == (4, 750)        # the same sizes in the scene
    small = footage_silhouettes(480)
    assert (small.close_px, small.max_hole_area_px) == (d.close_px, d.max_hole_area_px)
    from hybridtrack.tracker import TrackerConfig

    c = footage_config(TrackerConfig(), 1920)
    assert c.filter.lost_distance == 3000.0 and c.hull.points_per_view == 300
    assert c.refine_masks.after_smoother_balance == 0.5 and c.silhouettes == full


@pytest.fixture(scope="module")
def prior_file(tmp_path_factory):
    from hybridtrack.prior import VQPCAPrior

    path = tmp_path_factory.mktemp("prior") / "m.npz"
    train = procedural.generate("walk", 120, fps=30.0, seed=6)
    VQPCAPrior(n_regions=8, n_dims=3, random_state=0).fit(train.poses).save(path)
    return path


def _walk(root, n_background, n=30, size=(320, 240)):
    clip = procedural.generate("walk", n, fps=30.0, seed=5)
    return render_sequence(clip, root, rig=Rig.default(3, size),
                           config=SynthConfig(size=size, seed=2, n_background=n_background))


def test_with_a_plate_auto_is_one_pass_bit_identical(tmp_path, prior_file, capsys):
    from hybridtrack.cli import main

    seq = _walk(tmp_path / "plate", 3, n=8, size=(240, 180))
    common = ["--model", str(prior_file), "--frames", "0:4", "--threads", "1", "--quiet", "--body", "model",
              "--method", "icp", "--calibration-fix", "off"]
    for mode in ("auto", "1"):
        assert main(["track", str(seq), "--out", str(tmp_path / mode), "--passes", mode] + common) == 0
    said = capsys.readouterr().out
    assert "passes (the background estimated" not in said
    a, b = (np.load(tmp_path / n / "track.npz") for n in ("auto", "1"))
    for k in ("pose", "distance"):
        np.testing.assert_array_equal(a[k], b[k])
    s = json.loads((tmp_path / "auto" / "summary.json").read_text())
    assert s["passes"] == {"mode": "auto", "passes": 1}
    # more passes need a background estimated from the take
    with pytest.raises(InputDataError, match="re-estimate the background"):
        from hybridtrack.api import track_sequence

        track_sequence(seq, prior_file, tmp_path / "two", threads=1, stop=3, passes="2")


def test_without_a_plate_the_later_passes_run_and_are_recorded(tmp_path, prior_file, capsys):
    from hybridtrack.api import track_sequence

    seq = _walk(tmp_path / "noplate", 0, n=20, size=(240, 180))
    summary = track_sequence(seq, prior_file, tmp_path / "out", threads=1, stop=4, passes="2", echo=print,
                             method="icp")
    said = capsys.readouterr().out
    assert "2 passes" in said and "pass 2 of 2: the background estimated again" in said
    assert "pass 1 of 2: mean IoU" in said and "pass 2 of 2 (written): mean IoU" in said
    p = json.loads((tmp_path / "out" / "summary.json").read_text())["passes"]
    assert p["passes"] == 2 and [r["pass"] for r in p["per_pass"]] == [1, 2]
    assert all(0.3 < r["mean_iou"] <= 1.0 for r in p["per_pass"]), p["per_pass"]
    assert summary["frames_done"] == 4 and summary["config"]["filter"]["lost_distance"] == 3000.0
