"""An OUT that holds a run is refused, replaced cleanly or resumed; never silently mixed."""

from __future__ import annotations

import pytest

from hybridtrack.errors import InputDataError
from hybridtrack.rundir import holds_run, prepare_out_dir


def _old_run(out):
    (out / "overlays").mkdir(parents=True)
    (out / "overlays" / "000010.png").write_bytes(b"png")
    for name in ("frames.jsonl", "track.npz", "track.bvh", "summary.json", "joint_angles.png", "track.trc"):
        (out / name).write_text("old")
    (out / "notes.txt").write_text("the user's own file")


def test_refused_with_a_message_naming_both_flags(tmp_path):
    _old_run(tmp_path / "OUT")
    with pytest.raises(InputDataError) as exc:
        prepare_out_dir(tmp_path / "OUT")
    assert "--resume" in str(exc.value) and "--overwrite" in str(exc.value)
    assert (tmp_path / "OUT" / "frames.jsonl").read_text() == "old"   # untouched


def test_overwrite_removes_every_output_of_the_old_run_and_only_those(tmp_path):
    out = tmp_path / "OUT"
    _old_run(out)
    assert prepare_out_dir(out, overwrite=True) == "overwrite"
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]
    assert not holds_run(out)


def test_new_resume_and_conflicts(tmp_path):
    assert prepare_out_dir(tmp_path / "a" / "b") == "new" and (tmp_path / "a" / "b").is_dir()
    (tmp_path / "c").mkdir()
    (tmp_path / "c" / "unrelated.txt").write_text("x")
    assert prepare_out_dir(tmp_path / "c") == "new"             # a folder without a run is fine
    _old_run(tmp_path / "d")
    assert prepare_out_dir(tmp_path / "d", resume=True) == "resume"
    assert (tmp_path / "d" / "overlays" / "000010.png").exists()
    with pytest.raises(InputDataError, match="give one of them"):
        prepare_out_dir(tmp_path / "d", resume=True, overwrite=True)
    (tmp_path / "f").write_text("a file")
    with pytest.raises(InputDataError, match="not a folder"):
        prepare_out_dir(tmp_path / "f")
