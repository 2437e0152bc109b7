"""hybridtrack.calibration_check: a camera whose principal point is off is found from the
person's silhouettes alone (epipolar tangency), and a rig that agrees is left alone."""
from __future__ import annotations

import numpy as np
import pytest

from hybridtrack.calibration_check import (check_calibration, epipolar_tangency, outline_contours,
                                           shift_principal_point, worst_camera)
from hybridtrack.cameras import Rig
from hybridtrack.errors import InputDataError
from hybridtrack.synth import Renderer, SynthConfig, body_scale
from test_synth import frame_extras, walk_clip


@pytest.fixture(scope="module")
def rendered():
    clip = walk_clip(16)
    rig = Rig.default(4, (480, 360))
    r = Renderer(rig, SynthConfig(noise="none"), scale=body_scale(clip.joints))
    masks = {t: r.render_frame(clip.joints[t], frame_extras(clip, t), t).masks for t in range(0, 16, 1)}
    return rig, outline_contours(masks, 1.0, min_area_px=300)


def test_the_true_rig_agrees_with_its_silhouettes(rendered):
    rig, contours = rendered
    assert len(contours) == 16 * 4
    t = epipolar_tangency(rig, contours)
    assert set(t) == {f"{a}>{b}" for a in rig.names for b in rig.names if a != b}
    errors = np.concatenate([v for v in t.values()])
    print("tangency px (true rig):", np.median(errors), np.percentile(errors, 90))
    assert np.median(errors) < 1.5
    checks = check_calibration(rig, contours)
    assert worst_camera(checks) is None


def test_a_shifted_principal_point_is_found_and_undone(rendered):
    rig, contours = rendered
    wrong = shift_principal_point(rig, "C2", (15.0, -10.0))  # the file's error; the masks are the truth's
    checks = {c.name: c for c in check_calibration(wrong, contours)}
    print({n: (round(c.held_out_px, 1), round(c.held_out_shifted_px, 1), np.round(c.shift_px, 1)) for n, c in checks.items()})
    worst = worst_camera(list(checks.values()))
    assert worst is not None and worst.name == "C2"
    assert worst.held_out_px > 8.0 and worst.held_out_shifted_px < 2.0
    np.testing.assert_allclose(worst.shift_px, (-15.0, 10.0), atol=3.0)
    assert checks["C2"].held_out_px > max(checks[n].held_out_px for n in ("C1", "C3", "C4"))


def test_bad_input_is_named():
    with pytest.raises(InputDataError, match="scale"):
        outline_contours({}, 0.0)
    with pytest.raises(InputDataError, match="2-D"):
        outline_contours({0: {"C1": np.zeros((2, 2, 2))}})
    assert outline_contours({0: {"C1": np.zeros((20, 20), np.uint8)}}) == {}
    rig = Rig.default(2, (64, 48))
    with pytest.raises(InputDataError, match="no camera 'X'"):
        shift_principal_point(rig, "X", (1.0, 1.0))
    with pytest.raises(InputDataError, match="at least 2 frames"):
        check_calibration(rig, {})


def test_check_calibration_command_names_the_camera_whose_file_is_off(tmp_path, capsys):
    import json

    from hybridtrack.cli import main
    from hybridtrack.synth import SynthConfig, render_sequence

    rig = Rig.default(4, (320, 240))
    seq = render_sequence(walk_clip(12), tmp_path / "SEQ", rig=rig, config=SynthConfig(noise="none", n_background=3))
    assert main(["check-calibration", str(seq), "--every", "1", "--out", str(tmp_path / "ok.json")]) == 0
    assert "agrees" in capsys.readouterr().out
    assert json.loads((tmp_path / "ok.json").read_text())["worst"] is None
    shift_principal_point(Rig.load(seq), "C3", (-12.0, 8.0)).save(seq)  # the file is now wrong for C3
    assert main(["check-calibration", str(seq), "--every", "1", "--out", str(tmp_path / "off.json")]) == 0
    out = capsys.readouterr().out
    assert "camera 'C3' disagrees" in out, out
    report = json.loads((tmp_path / "off.json").read_text())
    c3 = next(c for c in report["checks"] if c["name"] == "C3")
    np.testing.assert_allclose(c3["shift_px"], (12.0, -8.0), atol=3.0)
    assert main(["check-calibration", str(tmp_path / "nowhere")]) == 2
    assert "nowhere" in capsys.readouterr().err
