"""``hybridtrack batch`` on a local Ray (2 CPUs, started once for the module): the same outputs as
serial ``track``, faults kept to their take, ``--resume``, a killed worker retried, and the
install hint without Ray. Takes are tiny generated walks (4 cameras at 160 x 120)."""

import json
import os
import shutil
import signal
import sys

import numpy as np
import pytest

from hybridtrack.api import track_sequence
from hybridtrack.batch import (
    BatchConfig,
    Take,
    TakeRow,
    _progress,
    collect_takes,
    read_manifest,
    run_batch,
    take_is_complete,
)
from hybridtrack.cli import main as cli_main
from hybridtrack.errors import InputDataError
from scenes import walk_prior

try:
    import ray
except ImportError:  # pragma: no cover - CI installs the extra
    ray = None

# Under CI=true Ray is installed by .ci/run, and these tests must run, not skip.
needs_ray = pytest.mark.skipif(ray is None and os.environ.get("CI") != "true",
                               reason="Ray is not installed (pip install 'hybridtrack[cluster]')")

PARTICLES = 10
THREADS = 1
SHORT, LONG = 8, 16  # frames of the short takes and of the one a worker is killed in
TIMING_KEYS = ("seconds", "timings")


@pytest.fixture(scope="module")
def takes(tmp_path_factory):
    """A model, three short takes, a long one and a damaged take, with each good take's serial
    ``track`` outputs."""
    from hybridtrack.body import BodyDimensions
    from hybridtrack.cameras import Rig
    from hybridtrack.mocap import procedural
    from hybridtrack.synth import SynthConfig, render_sequence

    root = tmp_path_factory.mktemp("batch")
    body = BodyDimensions()
    walk_prior(root, 120, clip_seed=1, n_regions=6)
    seqs = {}
    for k, n in enumerate((SHORT, SHORT, SHORT, LONG)):
        name = f"take{k}" if n == SHORT else "long"
        clip = procedural.generate("walk", n, fps=60.0, seed=5 + k, body=body)
        seqs[name] = render_sequence(clip, root / "takes" / name, rig=Rig.default(4, (160, 120)),
                                     config=SynthConfig(seed=3 + k))
    damaged = root / "takes" / "damaged"
    shutil.copytree(seqs["take0"], damaged)
    intri = damaged / "intri.yml"
    text = intri.read_text()
    start = text.index("K_C2:")
    intri.write_text(text[:start] + text[text.index("dist_C2:", start):])  # camera C2 loses its K
    serial = {}
    for name, seq in seqs.items():
        serial[name] = root / "serial" / name
        track_sequence(seq, root / "model.npz", serial[name], particles=PARTICLES, threads=THREADS, seed=0)
    return {"root": root, "model": root / "model.npz", "seqs": seqs, "damaged": damaged, "serial": serial}


@pytest.fixture(scope="module")
def cluster():
    """One local Ray with 2 CPUs for the module; run_batch uses it and leaves it running."""
    import logging

    import ray as ray_module

    ray_module.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False,
                    logging_level=logging.WARNING)
    yield ray_module
    ray_module.shutdown()


def _take(takes, name, **kw) -> Take:
    return collect_takes([takes["seqs"][name]], model=takes["model"], particles=PARTICLES, **kw)[0]


def _without_timing(record: dict) -> dict:
    return {k: v for k, v in record.items() if k not in TIMING_KEYS}


def assert_same_outputs(a, b):
    """Every file of two track folders is the same, but for the timings (seconds per frame,
    wall clock), which no two runs share."""
    files = sorted(p.relative_to(a).as_posix() for p in a.rglob("*") if p.is_file())
    assert files == sorted(p.relative_to(b).as_posix() for p in b.rglob("*") if p.is_file())
    assert "track.npz" in files and "track.bvh" in files
    assert (a / "track.bvh").read_bytes() == (b / "track.bvh").read_bytes()
    with np.load(a / "track.npz") as za, np.load(b / "track.npz") as zb:
        assert za.files == zb.files
        for k in za.files:
            if k != "seconds":
                assert za[k].dtype == zb[k].dtype and np.array_equal(za[k], zb[k]), k
    sa, sb = (json.loads((d / "summary.json").read_text()) for d in (a, b))
    assert sa.pop("timing").keys() == sb.pop("timing").keys()
    assert sa == sb
    ja, jb = ([_without_timing(json.loads(line)) for line in (d / "frames.jsonl").read_text().splitlines()] for d in (a, b))
    assert ja == jb and len(ja) == sa["frames_done"]


def _csv(out) -> dict:
    import csv

    with open(out / "batch.csv") as f:
        return {r["take"]: r for r in csv.DictReader(f)}


# -- with Ray -------------------------------------------------------------------------------------
@needs_ray
def test_batch_matches_serial_track_and_a_damaged_take_fails_alone(takes, cluster, tmp_path, capsys):
    out = tmp_path / "out"
    rc = cli_main(["batch", str(takes["seqs"]["take0"]), str(takes["damaged"]), str(takes["seqs"]["take1"]),
                   "--model", str(takes["model"]), "--out", str(out), "--particles", str(PARTICLES),
                   "--threads-per-take", str(THREADS)])
    captured = capsys.readouterr()
    assert rc == 1, captured.err  # one take failed
    assert "Traceback" not in captured.err
    for name in ("take0", "take1"):
        assert_same_outputs(out / name, takes["serial"][name])
        assert take_is_complete(out / name)
    assert not (out / "damaged").exists()
    rows = _csv(out)
    assert list(rows) == ["take0", "damaged", "take1"]
    assert rows["damaged"]["status"] == "failed" and "K_C2 is missing" in rows["damaged"]["error"]
    for name in ("take0", "take1"):
        r, s = rows[name], json.loads((out / name / "summary.json").read_text())
        assert r["status"] == "done" and r["error"] == "" and int(r["frames"]) == SHORT and r["attempts"] == "1"
        with np.load(out / name / "track.npz") as z:
            assert float(r["mean_D"]) == pytest.approx(z["distance"].mean(), abs=1e-3)
        assert float(r["mpjpe_mm"]) == pytest.approx(s["metrics"]["mpjpe_mm"], abs=0.01)
        assert int(r["reinitialisations"]) == s["reinitialisations"]
    md = (out / "batch.md").read_text()
    assert f"| take0 | done | {SHORT} |" in md and "| damaged | failed |" in md
    assert "damaged:" in captured.err and "intri.yml" in captured.err and "K_C2" in captured.err


@needs_ray
def test_resume_runs_only_the_unfinished_takes(takes, cluster, tmp_path):
    out = tmp_path / "out"
    shutil.copytree(takes["serial"]["take0"], out / "take0")            # finished earlier
    shutil.copytree(takes["serial"]["take1"], out / "take1")            # interrupted earlier
    summary = json.loads((out / "take1" / "summary.json").read_text())
    summary["complete"] = False
    (out / "take1" / "summary.json").write_text(json.dumps(summary))
    before = (out / "take0" / "track.npz").stat().st_mtime_ns
    seen = set()
    report = run_batch([_take(takes, "take0"), _take(takes, "take1"), _take(takes, "take2")], out,
                       BatchConfig(threads_per_take=THREADS, resume=True, poll_seconds=0.05),
                       on_progress=lambda p: seen.update(t.name for t in p.running))
    status = {r.take.name: r.status for r in report.rows}
    assert status == {"take0": "skipped", "take1": "done", "take2": "done"}
    assert "take0" not in seen
    assert (out / "take0" / "track.npz").stat().st_mtime_ns == before
    for name in ("take1", "take2"):
        assert take_is_complete(out / name)
        assert_same_outputs(out / name, takes["serial"][name])
    assert _csv(out)["take0"]["frames"] == str(SHORT)  # the skipped take keeps its row


@needs_ray
def test_a_worker_killed_mid_take_is_retried_and_the_take_still_matches(takes, cluster, tmp_path):
    killed = []

    def kill_once(progress):
        for t in progress.running:
            if t.name == "long" and t.attempt == 1 and t.frames_done >= 2 and not killed:
                os.kill(t.pid, signal.SIGKILL)
                killed.append((t.pid, t.frames_done, t.frames_total))

    report = run_batch([_take(takes, "long")], tmp_path / "out",
                       BatchConfig(threads_per_take=THREADS, max_retries=2, poll_seconds=0.05), on_progress=kill_once)
    print("killed (pid, frames done, of):", killed)
    assert killed and killed[0][1] < killed[0][2], "the worker was not killed mid-take"
    row = report.rows[0]
    assert row.status == "done" and row.attempts == 2
    assert_same_outputs(tmp_path / "out" / "long", takes["serial"]["long"])


@needs_ray
def test_a_take_whose_worker_keeps_dying_fails_after_its_retries(takes, cluster, tmp_path):
    def kill_always(progress):
        for t in progress.running:
            if t.frames_done >= 1:
                try:
                    os.kill(t.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass

    report = run_batch([_take(takes, "long")], tmp_path / "out",
                       BatchConfig(threads_per_take=THREADS, max_retries=1, poll_seconds=0.05), on_progress=kill_always)
    row = report.rows[0]
    assert row.status == "failed" and row.attempts == 2 and "after 2 attempts" in row.error
    assert _csv(tmp_path / "out")["long"]["status"] == "failed"


@needs_ray
def test_a_manifest_take_runs_with_its_own_arguments(takes, cluster, tmp_path):
    import dataclasses

    from hybridtrack.body import BodyDimensions

    body = dataclasses.replace(BodyDimensions(), foot_height=BodyDimensions().foot_height + 20.0)
    body.save(tmp_path / "body.json")
    manifest = tmp_path / "takes.csv"
    manifest.write_text(f"sequence,name,frames,method,seed,body\n{takes['seqs']['take2']},short,2:8,icp,3,body.json\n")
    serial = tmp_path / "serial"
    track_sequence(takes["seqs"]["take2"], takes["model"], serial, method="icp", particles=PARTICLES, threads=THREADS,
                   seed=3, start=2, stop=8, body=tmp_path / "body.json")
    report = run_batch(collect_takes([manifest], model=takes["model"], particles=PARTICLES), tmp_path / "out",
                       BatchConfig(threads_per_take=THREADS, poll_seconds=0.05))
    assert [(r.take.name, r.status, r.frames) for r in report.rows] == [("short", "done", 6)]
    assert_same_outputs(tmp_path / "out" / "short", serial)
    summary = json.loads((tmp_path / "out" / "short" / "summary.json").read_text())
    assert summary["body"]["foot_height"] == pytest.approx(body.foot_height) and summary["config"]["seed"] == 3


@needs_ray
def test_an_interrupted_batch_keeps_its_finished_takes_and_resume_does_the_rest(takes, cluster, tmp_path):
    out = tmp_path / "out"

    def ctrl_c_after_the_first_take(progress):
        if progress.done >= 1:
            raise KeyboardInterrupt

    batch = [_take(takes, "take2"), _take(takes, "long")]
    with pytest.raises(KeyboardInterrupt):
        run_batch(batch, out, BatchConfig(threads_per_take=THREADS, poll_seconds=0.05), on_progress=ctrl_c_after_the_first_take)
    status = {name: r["status"] for name, r in _csv(out).items()}
    # Which take finishes first depends on when each worker started; the long take is usually last.
    assert sorted(status.values()) == ["done", "interrupted"], status
    for name, st in status.items():
        assert take_is_complete(out / name) == (st == "done")
    report = run_batch(batch, out, BatchConfig(threads_per_take=THREADS, resume=True, poll_seconds=0.05))
    assert {r.take.name: r.status for r in report.rows} == {n: "skipped" if st == "done" else "done" for n, st in status.items()}
    for name in status:
        assert_same_outputs(out / name, takes["serial"][name])


# -- without Ray ----------------------------------------------------------------------------------
def test_batch_without_ray_prints_the_install_hint(takes, tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray now raises ImportError
    rc = cli_main(["batch", str(takes["seqs"]["take0"]), "--model", str(takes["model"]), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2
    assert "pip install 'hybridtrack[cluster]'" in err and "Traceback" not in err
    assert not (tmp_path / "o").exists()


def test_manifest_gives_each_take_its_own_arguments(takes, tmp_path):
    rel = os.path.relpath(takes["seqs"]["take1"], tmp_path)
    (tmp_path / "other.npz").write_bytes(b"")
    manifest = tmp_path / "takes.csv"
    manifest.write_text(f"# sequence folder, then what differs from the command line\n"
                        f"sequence,name,model,frames,method,particles,seed\n"
                        f"{takes['seqs']['take0']},,,,,,\n"
                        f"{rel},walk_b,other.npz,2:8,icp,5,7\n")
    t0, t1 = collect_takes([manifest], model=takes["model"], particles=PARTICLES)
    assert t0 == Take("take0", str(takes["seqs"]["take0"]), str(takes["model"]), particles=PARTICLES)
    assert t1 == Take("walk_b", str(takes["seqs"]["take1"]), str(tmp_path / "other.npz"), method="icp", particles=5,
                      seed=7, frames=(2, 8))


def test_takes_from_a_glob_and_folders(takes):
    names = [t.name for t in collect_takes([str(takes["root"] / "takes" / "take*")], model=takes["model"])]
    assert names == ["take0", "take1", "take2"]
    assert collect_takes([takes["seqs"]["long"]], model=takes["model"], method="pf")[0].method == "pf"


@pytest.mark.parametrize("text, message", [
    ("folder,model\nx,y\n", "must name 'sequence'"),
    ("sequence,frames\nx,5:2\n", "line 2: frames"),
    ("sequence,method\nx,magic\n", "line 2: method 'magic'"),
    ("sequence,particles\nx,0\n", "line 2: particles must be >= 1"),
    ("sequence,model\nx\n", "line 2: 1 cells"),
    ("# nothing\n", "the manifest is empty"),
])
def test_a_bad_manifest_names_the_file_and_line(tmp_path, text, message):
    manifest = tmp_path / "m.csv"
    manifest.write_text(text)
    with pytest.raises(InputDataError, match="m.csv") as info:
        read_manifest(manifest, Take("", "", "model.npz"))
    assert message in str(info.value)


def test_takes_that_cannot_be_run_are_refused_before_starting(takes, tmp_path):
    with pytest.raises(InputDataError, match="no such sequence folder"):
        collect_takes([tmp_path / "missing"], model=takes["model"])
    with pytest.raises(InputDataError, match="matches no sequence folder"):
        collect_takes([str(tmp_path / "nothing*")], model=takes["model"])
    with pytest.raises(InputDataError, match="has no model"):
        collect_takes([takes["seqs"]["take0"]])
    twin = tmp_path / "elsewhere" / "take0"
    twin.mkdir(parents=True)
    with pytest.raises(InputDataError, match="two takes are named 'take0'"):
        collect_takes([takes["seqs"]["take0"], twin], model=takes["model"])


def test_progress_sums_the_running_rates_and_estimates_the_time_left():
    rows = [TakeRow(Take(f"t{k}", "s", "m"), status=s) for k, s in enumerate(("done", "running", "running", "pending"))]
    rows[0].frames = 100
    board = {"t1": dict(attempt=1, pid=1, node="n", frames_done=20, frames_total=100, elapsed=2.0),
             "t2": dict(attempt=2, pid=2, node="n", frames_done=30, frames_total=100, elapsed=3.0)}
    p = _progress(rows, board, 0.0)
    assert (p.total, p.done, p.failed, len(p.running), p.pending) == (4, 1, 0, 2, 1)
    assert p.frames_per_second == pytest.approx(20.0)
    # 80 + 70 frames left on the running takes, 100 (the mean take) on the waiting one, at 20 frames/s
    assert p.eta_seconds == pytest.approx(250 / 20.0)
    assert "takes 1/4 done, 2 running, 0 failed, 1 waiting | 20.0 frames/s | ETA 0:00:12" in p.line()
