"""The front end's scheduler (hybridtrack.pipeline.FrontEnd.observations): the same observations
for any thread count, with or without prefetching; one thread really is one (no worker threads);
an error in a camera reaches the caller; OpenCV's thread count and the GIL's
switch interval come back as they were; per-stage timings reach the summary and
``hybridtrack track --profile``."""

from __future__ import annotations

import sys
import threading

import cv2
import numpy as np
import pytest

from hybridtrack.cli import main as cli_main
from hybridtrack.pipeline import STAGES, FrontEnd
from hybridtrack.sequence import Sequence

from scenes import rendered_walk, walk_prior

N = 5


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    root = tmp_path_factory.mktemp("sched")
    _, seq = rendered_walk(root / "seq", N, clip_seed=21, cameras=5, size=(320, 240), seed=4)
    _, model = walk_prior(root, 120, clip_seed=22, n_regions=8)
    return {"seq": seq, "model": model}


def _run(seq_dir, threads, prefetch=True):
    seq = Sequence.open(seq_dir)
    fe = FrontEnd(seq, threads=threads)
    out, names = [], set()
    for i, obs, seconds, stages in fe.observations(0, N, prefetch=prefetch, with_stages=True):
        names |= {t.name for t in threading.enumerate()}
        assert seconds > 0 and set(stages) == {"read", "silhouettes", "hull", "images_read_at"}
        assert all(stages[k] >= 0 for k in ("read", "silhouettes", "hull"))
        out.append((i, obs.points, obs.normals))
    return out, names


def test_observations_are_identical_for_any_thread_count_and_one_thread_starts_none(scene):
    cv_before, switch_before = cv2.getNumThreads(), sys.getswitchinterval()
    ref, names1 = _run(scene["seq"], 1)
    assert not any(n.startswith("hybridtrack-") for n in names1), names1   # one thread: the caller's only
    assert [i for i, _, _ in ref] == list(range(N)) and all(len(p) > 100 for _, p, _ in ref)
    for threads, prefetch in ((2, True), (2, False), (4, True)):
        got, names = _run(scene["seq"], threads, prefetch)
        assert any(n.startswith("hybridtrack-camera") for n in names)
        for (i, p, n), (j, q, m) in zip(ref, got):
            assert i == j
            np.testing.assert_array_equal(p, q)
            np.testing.assert_array_equal(n, m)
    assert cv2.getNumThreads() == cv_before and sys.getswitchinterval() == switch_before


def test_the_three_item_stream_is_kept_for_callers_that_unpack_three(scene):
    fe = FrontEnd(Sequence.open(scene["seq"]), threads=2)
    items = list(fe.observations(0, 2))
    assert [len(t) for t in items] == [3, 3] and [t[0] for t in items] == [0, 1]
    assert len(fe.observe_index(1)) == 3 and len(fe.observe_index(1, with_stages=True)) == 4


def test_the_first_frame_is_tracked_before_the_next_is_read_then_one_is_read_ahead(scene):
    """While the caller has the run's first frame (the tracker's global search), the next frame
    is not read (its pose would wait through the search); from then on the helper reads the next
    frame while the caller has the current one, and the observations are the same."""
    import time

    fe = FrontEnd(Sequence.open(scene["seq"]), threads=2)
    read, lock = [], threading.Lock()
    camera = fe._camera

    def recording(i, name):
        with lock:
            read.append(i)
        return camera(i, name)

    fe._camera = recording
    stream = fe.observations(0, 3)
    i, _, _ = next(stream)
    assert i == 0
    time.sleep(0.3)                               # a helper reading ahead would have started by now
    with lock:
        assert set(read) == {0}, read
    i, _, _ = next(stream)
    assert i == 1
    deadline = time.perf_counter() + 20.0         # the helper reads frame 2 while the caller holds 1
    while time.perf_counter() < deadline:
        with lock:
            if 2 in read:
                break
        time.sleep(0.01)
    with lock:
        assert 2 in read, read
    assert [t[0] for t in stream] == [2]


def test_an_error_in_a_camera_reaches_the_caller(scene, monkeypatch):
    from hybridtrack.errors import InputDataError

    fe = FrontEnd(Sequence.open(scene["seq"]), threads=2)

    def broken(name, image):
        raise InputDataError(f"camera {name!r}: broken on purpose")

    monkeypatch.setattr(fe.background, "segment_one", broken)
    with pytest.raises(InputDataError, match="broken on purpose"):
        list(fe.observations(0, 3))


def test_track_profile_prints_the_stages_and_the_summary_has_them(scene, tmp_path, capsys):
    import json

    out = tmp_path / "run"
    code = cli_main(["track", str(scene["seq"]), "--model", str(scene["model"]), "--out", str(out), "--method", "icp",
                     "--threads", "2", "--quiet", "--profile"])
    assert code == 0
    text = capsys.readouterr().out
    for label in ("read images", "silhouettes", "visual hull", "front end (wall)", "tracking (wall)",
                  "last image -> pose"):
        assert label in text, text
    stages = json.loads((out / "summary.json").read_text())["timing"]["stages_ms_mean"]
    assert set(stages) == set(STAGES) and all(v > 0 for v in stages.values())
    # Every frame's line carries its own split.
    rows = [json.loads(line) for line in (out / "frames.jsonl").read_text().splitlines()]
    assert len(rows) == N and all(set(STAGES) <= set(r["timings"]) for r in rows)


def test_the_hull_takes_every_thread_once_the_caller_waits_and_one_ahead_of_time(scene, monkeypatch):
    """The thread that builds a frame's hull gives its crossings all the front end's threads
    when nothing else runs (the caller has come for the frame, or all cameras were pooled), one
    thread while the caller may still be tracking; the points are the same either way."""
    import time

    seen = []
    real = FrontEnd._hull

    def spy(self, i, results, threads=1):
        seen.append(threads)
        return real(self, i, results, threads)

    monkeypatch.setattr(FrontEnd, "_hull", spy)
    fe = FrontEnd(Sequence.open(scene["seq"]), threads=2)
    for k, (i, obs, _) in enumerate(fe.observations(0, N)):
        if k == 1:
            time.sleep(1.0)     # "tracking": the helper reads frame 2 and builds its hull meanwhile
    assert 2 in seen and 1 in seen and set(seen) <= {1, 2}
    seen.clear()
    list(fe.observations(0, 2, prefetch=False))
    assert seen == [2, 2]
    seen.clear()
    list(FrontEnd(Sequence.open(scene["seq"]), threads=1).observations(0, 2))
    assert seen == [1, 1]


def test_the_next_frame_is_read_while_a_hull_is_built_and_never_two_frames_ahead(scene, monkeypatch):
    """No core idles through a frame's hull: while one thread builds it, another takes the next
    frame's cameras; and no camera of frame j is read before frame j - 1 was asked for (at most
    the frame asked for and the next are open: memory stays flat). The points stay the same."""
    import time

    events, lock = [], threading.Lock()
    real_hull, real_camera = FrontEnd._hull, FrontEnd._camera

    def slow_hull(self, i, results, threads=1):
        t0 = time.perf_counter()
        time.sleep(0.15)                     # a hull long enough for the other thread to start
        out = real_hull(self, i, results, threads)
        with lock:
            events.append(("hull", i, t0, time.perf_counter()))
        return out

    def camera(self, i, name):
        with lock:
            events.append(("camera", i, time.perf_counter(), asked[0], name))
        return real_camera(self, i, name)

    monkeypatch.setattr(FrontEnd, "_hull", slow_hull)
    monkeypatch.setattr(FrontEnd, "_camera", camera)
    asked = [0]
    fe = FrontEnd(Sequence.open(scene["seq"]), threads=2)
    got = []
    stream = fe.observations(0, N)
    for k in range(N):
        asked[0] = k          # the caller asks for frame k (it tracks frame k - 1 before)
        i, obs, _ = next(stream)
        got.append(obs.points)
        time.sleep(0.05)      # "tracking" frame k: the helper goes on with frame k + 1 meanwhile
    hulls = [e for e in events if e[0] == "hull"]
    cameras = [e for e in events if e[0] == "camera"]
    # Frame j's cameras only once the caller has asked for frame j - 1, and none but the first
    # frame's before the caller is back from the first frame's tracking and asks for frame 1.
    assert all(j <= a + 1 and (j == 0 or a >= 1) for _, j, _, a, _ in cameras), cameras
    # Every camera of every frame read once, and every hull built once.
    assert sorted((j, n) for _, j, _, _, n in cameras) == sorted((j, n) for j in range(N) for n in fe.sequence.camera_names)
    assert sorted(i for _, i, _, _ in hulls) == list(range(N))
    overlap = [(i, j) for _, i, h0, h1 in hulls for _, j, t, _, _ in cameras if j == i + 1 and h0 < t < h1]
    assert overlap, (hulls, cameras)
    ref = [obs.points for _, obs, _ in FrontEnd(Sequence.open(scene["seq"]), threads=1).observations(0, N)]
    for p, q in zip(ref, got):
        np.testing.assert_array_equal(p, q)
