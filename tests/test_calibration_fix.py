"""``track --calibration-fix auto`` and ``check-calibration --write``: a camera whose principal
point is off is corrected (the shift recovered within ~1 px), a rig that agrees is left alone (the
same object, the same track), and the corrected file is one ``track`` reads."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from hybridtrack.calibration_check import CalibrationFix, check_frames, front_end_fix, shift_principal_point, stands_out
from hybridtrack.cameras import Rig
from hybridtrack.pipeline import FrontEnd
from hybridtrack.sequence import Sequence
from hybridtrack.synth import SynthConfig, render_sequence
from test_synth import walk_clip

SHIFT = (-12.0, 8.0)  # the file's error on C3: the correction to find is (+12, -8)


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    """A 4-camera render (true masks not written: the front end subtracts the plate), and a copy
    of it whose calibration file has C3's principal point moved by SHIFT."""
    root = tmp_path_factory.mktemp("fix")
    rig = Rig.default(4, (480, 360))
    import shutil

    good = render_sequence(walk_clip(16), root / "good", rig=rig, config=SynthConfig(noise="none", n_background=3))
    bad = Path(shutil.copytree(good, root / "bad"))
    shift_principal_point(Rig.load(bad), "C3", SHIFT).save(bad)
    return rig, good, bad


def _fix(folder) -> tuple[Sequence, CalibrationFix]:
    seq = Sequence.open(folder)
    fe = FrontEnd(seq, consistency=False, threads=1)
    return seq, front_end_fix(fe, check_frames(0, seq.n_frames))


def test_a_rig_that_agrees_is_left_as_it_is(rendered):
    _, good, _ = rendered
    seq, fix = _fix(good)
    print(fix.message, [(c.name, round(c.held_out_px, 2)) for c in fix.checks])
    assert not fix.applied and fix.camera is None and "as calibrated" in fix.message
    assert fix.apply(seq.rig) is seq.rig
    assert max(c.held_out_px for c in fix.checks) < 3.0


def test_one_cameras_shifted_principal_point_is_recovered_and_applied(rendered):
    rig, _, bad = rendered
    seq, fix = _fix(bad)
    print(fix.message)
    assert fix.applied and fix.camera == "C3"
    np.testing.assert_allclose(fix.shift_px, (-SHIFT[0], -SHIFT[1]), atol=1.0)
    fixed = fix.apply(seq.rig)
    np.testing.assert_allclose(fixed["C3"].K, rig["C3"].K, atol=1.0)
    for n in ("C1", "C2", "C4"):  # the others untouched
        assert fixed[n] is seq.rig[n]
    d = fix.to_dict()
    assert d["camera"] == "C3" and d["applied"] and len(d["checks"]) == 4 and "shifted by" in d["message"]


def test_the_rule_wants_one_camera_well_above_the_others():
    from hybridtrack.calibration_check import CameraCheck

    def c(name, held, shifted):
        return CameraCheck(name, held, (5.0, 5.0), shifted, held, shifted)

    base = [c("A", 8.0, 7.0), c("B", 8.0, 7.5), c("D", 7.5, 7.0)]
    assert stands_out(base + [c("X", 19.0, 3.5)])[0].name == "X"
    assert stands_out(base + [c("X", 12.0, 3.0)])[0] is None            # not 1.8x the others
    assert stands_out(base + [c("X", 19.0, 8.0)])[0] is None            # the shift explains too little
    assert stands_out([c("A", 0.5, 0.4), c("B", 0.6, 0.5), c("X", 2.8, 0.5)])[0] is None  # under 3 px
    two_off = [c("A", 8.0, 7.0), c("B", 18.0, 4.0), c("X", 19.0, 3.5)]
    assert stands_out(two_off)[0] is None                               # two cameras: which one?
    assert "fewer than 3" in stands_out(base[:2])[1]
    assert stands_out(base + [c("X", 19.0, 3.5)], sizes={"X": (100, 80)})[0] is None  # a 7 px shift is > 5 %


def test_track_applies_it_and_leaves_a_good_rig_bit_identical(rendered, tmp_path, capsys):
    from hybridtrack.cli import main
    from hybridtrack.prior import VQPCAPrior
    from test_calibrate import walk_poses

    _, good, bad = rendered
    VQPCAPrior(n_regions=3, n_dims=2, random_state=0).fit(walk_poses(60)).save(tmp_path / "m.npz")
    common = ["--model", str(tmp_path / "m.npz"), "--frames", "0:4", "--threads", "1", "--quiet", "--body", "model",
              "--method", "icp"]
    runs = {}
    for name, seq, mode in (("auto", good, "auto"), ("off", good, "off"), ("bad", bad, "auto")):
        assert main(["track", str(seq), "--out", str(tmp_path / name), "--calibration-fix", mode] + common) == 0
        runs[name] = (capsys.readouterr().out, json.loads((tmp_path / name / "summary.json").read_text()))
    said, summary = runs["auto"]
    assert "used as calibrated" in said and summary["calibration_fix"]["mode"] == "auto"
    assert not summary["calibration_fix"]["applied"] and runs["off"][1]["calibration_fix"] == {"mode": "off"}
    a, b = (np.load(tmp_path / n / "track.npz") for n in ("auto", "off"))
    for k in ("pose", "distance"):
        np.testing.assert_array_equal(a[k], b[k])
    said, summary = runs["bad"]
    assert "camera C3's principal point shifted by (+12" in said, said
    assert summary["calibration_fix"]["applied"] and summary["calibration_fix"]["camera"] == "C3"


def test_check_calibration_writes_a_corrected_rig_that_track_reads(rendered, tmp_path, capsys):
    from hybridtrack.cli import main

    rig, good, bad = rendered
    out = tmp_path / "fixed"
    assert main(["check-calibration", str(bad), "--every", "2", "--write", str(out)]) == 0
    said = capsys.readouterr().out
    assert "C3's principal point moved by (+1" in said, said
    fixed, filed = Rig.load(out), Rig.load(bad)
    np.testing.assert_allclose(fixed["C3"].K, rig["C3"].K, atol=1.0)
    for n in ("C1", "C2", "C4"):
        np.testing.assert_array_equal(fixed[n].K, filed[n].K)
        np.testing.assert_array_equal(fixed[n].R, filed[n].R)
        np.testing.assert_allclose(fixed[n].T, filed[n].T, rtol=0, atol=1e-9)
    # a file in the way is refused, by name; --overwrite replaces it; a Calib.toml too
    assert main(["check-calibration", str(bad), "--write", str(out)]) == 2
    err = capsys.readouterr().err
    assert "would replace" in err and "intri.yml" in err
    assert main(["check-calibration", str(bad), "--every", "4", "--write", str(out), "--overwrite"]) == 0
    capsys.readouterr()
    assert main(["check-calibration", str(good), "--every", "4", "--write", str(tmp_path / "Calib.toml")]) == 0
    assert "as calibrated" in capsys.readouterr().out
    again = Rig.load(tmp_path / "Calib.toml")
    for n in rig.names:
        np.testing.assert_allclose(again[n].K, Rig.load(good)[n].K, rtol=0, atol=1e-12)
