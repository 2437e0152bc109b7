"""Live tracking without cameras: simulated cameras play a tiny rendered walk in real time.

Grouping is tested on its own with a fake clock (deterministic); the live runs use real threads
and check what must hold whatever the machine's load: the grouping, a stalled and a dead camera,
drops under overload, and that the tracked frames equal offline tracking of the same frames.
"""

import json
import threading
import time
import urllib.request

import numpy as np
import pytest
from scenes import rendered_walk, walk_prior

from hybridtrack.errors import HybridTrackError, InputDataError, SequenceError
from hybridtrack.live import (
    CaptureSource,
    InstantGrouper,
    LiveConfig,
    LiveRun,
    Packet,
    PlaybackSource,
    PoseServer,
    hello_record,
    open_sources,
    run_live,
)

N_FRAMES = 30
FPS = 30.0
IMG = np.zeros((2, 2, 3), np.uint8)


@pytest.fixture(scope="module")
def walk(tmp_path_factory):
    from hybridtrack.sequence import Sequence
    from hybridtrack.silhouettes import BackgroundModel
    from hybridtrack.tracker import TrackerConfig

    root = tmp_path_factory.mktemp("live")
    prior, _ = walk_prior(root, 120, clip_seed=11, n_regions=8, fps=FPS)
    test, _ = rendered_walk(root / "seq", N_FRAMES, clip_seed=12, cameras=4, size=(160, 120), fps=FPS, seed=3,
                            n_background=8)
    seq = Sequence.open(root / "seq")
    background = BackgroundModel.from_sequence(seq, TrackerConfig().silhouettes)
    return {"root": root, "seq": seq, "prior": prior, "test": test, "background": background}


def _tracker(walk, threads=1):
    from hybridtrack.api import make_tracker

    return make_tracker(walk["prior"], "hybrid", particles=8, threads=threads, seed=0)


def _playback(walk, speed=1.0, **per_camera):
    seq = walk["seq"]
    return [PlaybackSource.from_sequence(seq, n, speed=speed, seed=5, **{"jitter": 0.002 / speed, **per_camera.get(n, {})})
            for n in seq.camera_names]


# --- grouping, with a fake clock ---------------------------------------------------------------

class FakeClock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


def _packet(cam, index, stamp, clock):
    clock.now = max(clock.now, stamp)
    return Packet(cam, index, stamp, clock.now, IMG)


def test_jittered_timestamps_group_into_the_right_instants():
    clock = FakeClock()
    cams = ("A", "B", "C", "D")
    g = InstantGrouper(cams, by="timestamp", tolerance=0.5 / FPS, wait=0.067, fps=FPS, clock=clock)
    rng = np.random.default_rng(0)
    # 4 ms jitter: a camera's frame k may come after another's frame k + 1 would be due... not quite,
    # but the packets of neighbouring frames do interleave across cameras.
    packets = sorted((k / FPS + rng.normal(0, 0.004), cam, k) for k in range(40) for cam in cams)
    taken = []
    for stamp, cam, k in packets:
        g.put(_packet(cam, None, stamp, clock))
        inst = g.take(timeout=0)
        if inst is not None:
            taken.append(inst)
    assert [i.frame for i in taken] == list(range(40))
    for inst in taken:
        assert set(inst.cameras) == set(cams)
        # Every packet of the instant is of one frame: their stamps round to it.
        assert {round(t * FPS) for t in inst.timestamps.values()} == {inst.frame}
    assert g.counts.dropped == 0 and g.counts.formed == 40 and g.counts.late == 0


def test_a_missing_camera_is_waited_for_then_left_out_and_its_late_frame_refused():
    clock = FakeClock()
    g = InstantGrouper(("A", "B", "C"), by="index", wait=0.067, stall=0.25, clock=clock)
    for k in range(3):
        for cam in "ABC":
            g.put(_packet(cam, k, k / FPS, clock))
        assert g.take(timeout=0).frame == k
    clock.now = 3 / FPS
    g.put(_packet("A", 3, clock.now, clock))
    g.put(_packet("B", 3, clock.now, clock))
    assert g.take(timeout=0) is None  # C was heard 33 ms ago: wait for it
    clock.now += 0.07
    inst = g.take(timeout=0)
    assert inst.frame == 3 and inst.cameras == ("A", "B")
    g.put(_packet("C", 3, clock.now, clock))
    assert g.counts.late == 1
    # C silent for longer than `stall`: it is no longer waited for.
    clock.now += 0.3
    g.put(_packet("A", 4, clock.now, clock))
    g.put(_packet("B", 4, clock.now, clock))
    assert g.take(timeout=0).frame == 4
    # A dead camera: closed, never waited for; fewer than two cameras alive ends the grouper.
    g.close_camera("B")
    g.put(_packet("A", 5, clock.now, clock))
    assert g.take(timeout=0) is None and not g.finished  # C may come back
    g.close_camera("C")
    assert g.take(timeout=0) is None and g.finished


def test_held_instants_are_bounded_and_the_newest_is_taken():
    clock = FakeClock()
    g = InstantGrouper(("A", "B"), by="index", max_open=5, clock=clock)
    for k in range(100):
        for cam in "AB":
            g.put(_packet(cam, k, k / FPS, clock))
        assert g.open_instants() <= 5
    inst = g.take(timeout=0)
    assert inst.frame == 99
    assert g.counts.dropped == 99 and g.counts.formed == 100 and g.counts.max_open == 5
    assert g.open_instants() == 0


def test_grouper_refuses_bad_settings():
    with pytest.raises(InputDataError):
        InstantGrouper(("A", "B"), by="name")
    with pytest.raises(InputDataError):
        LiveConfig(min_cameras=1)
    with pytest.raises(InputDataError):
        LiveConfig(group_by="camera")


# --- live runs on the rendered walk ----------------------------------------------------------------

def _offline(walk, frames, take_frame, threads=2):
    """Offline tracking of exactly ``frames`` (played frame j showed take frame
    ``take_frame(j)``) with the pipeline's own front end."""
    from hybridtrack.pipeline import FrontEnd, track

    tracker = _tracker(walk, threads)
    fe = FrontEnd(walk["seq"], tracker.config.silhouettes, tracker.config.hull)
    result, _ = track([(int(f), fe.observe_index(take_frame(int(f)))[0]) for f in frames], tracker)
    return result


def test_live_at_2x_equals_offline_on_the_tracked_frames_and_streams_them(walk, tmp_path):
    from hybridtrack.evaluate import load_track

    lines = []
    with PoseServer("127.0.0.1", 0, hello_record(FPS)) as server:
        ready = threading.Event()

        def client():
            with urllib.request.urlopen(server.url + "/poses", timeout=20) as resp:
                lines.append(json.loads(resp.readline()))
                ready.set()
                for raw in resp:
                    lines.append(json.loads(raw))

        jpegs = []

        def watcher():
            with urllib.request.urlopen(server.url + "/overlay.mjpg", timeout=20) as resp:
                assert resp.headers["Content-Type"].startswith("multipart/x-mixed-replace")
                data = b""
                while b"\xff\xd9" not in data:
                    chunk = resp.read1(65536)
                    if not chunk:
                        return
                    data += chunk
                jpegs.append(data[data.index(b"\xff\xd8"):data.index(b"\xff\xd9") + 2])

        reader = threading.Thread(target=client, daemon=True)
        reader.start()
        viewer = threading.Thread(target=watcher, daemon=True)
        viewer.start()
        assert ready.wait(10)
        deadline = time.monotonic() + 5
        while not server.wants_overlay and time.monotonic() < deadline:
            time.sleep(0.01)
        # 1.5 s at 60 frames/s: the take played back and forth, 90 instants.
        sources = _playback(walk, speed=2.0, **{n: {"loop": True, "duration": 1.5} for n in walk["seq"].camera_names})
        summary = run_live(sources, walk["seq"].rig, _tracker(walk), out_dir=tmp_path / "out",
                           # A generous wait: on a busy machine a camera thread may wake late, and
                           # the parity below needs every tracked instant whole.
                           config=LiveConfig(fps=2 * FPS, overlay_every=1, max_latency=0.5, stall=1.0),
                           background=walk["background"],
                           server=server)
        with urllib.request.urlopen(server.url + "/latest", timeout=5) as resp:
            latest = json.loads(resp.read())
        with urllib.request.urlopen(server.url + "/stats", timeout=5) as resp:
            assert resp.status == 200
    reader.join(10)
    viewer.join(10)
    assert not reader.is_alive() and not viewer.is_alive()
    import cv2

    overlay = cv2.imdecode(np.frombuffer(jpegs[0], np.uint8), cv2.IMREAD_COLOR)
    assert overlay.shape == (240, 1280, 3)  # four 160 x 120 views, each scaled to 320 wide
    live = summary["live"]
    t = load_track(tmp_path / "out")
    frames = t["frames"]
    assert live["ended"] == "sources ended" and summary["complete"]
    assert len(frames) == live["instants_tracked"] >= 3 and np.all(np.diff(frames) > 0)
    assert live["instants_formed"] == 90
    assert live["dropped"] + live["incomplete"] + len(frames) == 90
    print(f"2x: tracked {len(frames)} of 90: frames {frames.tolist()}")
    offline = _offline(walk, frames, sources[0].take_frame)
    np.testing.assert_array_equal(offline.poses, t["pose"])
    np.testing.assert_array_equal(offline.joints, t["joints"])
    # The stream: hello, then one line per tracked frame, in order, the same joints.
    assert lines[0]["type"] == "hello" and len(lines[0]["joint_names"]) == 15 and lines[0]["units"] == "mm"
    poses = lines[1:]
    assert [p["frame"] for p in poses] == frames.tolist() and latest == poses[-1]
    np.testing.assert_allclose(np.array([p["joints"] for p in poses], dtype=float), t["joints"])
    assert all(len(p["cameras"]) == 4 and p["latency_ms"] > 0 for p in poses)
    for name in ("track.npz", "track.bvh", "summary.json", "frames.jsonl"):
        assert (tmp_path / "out" / name).exists()
    assert len((tmp_path / "out" / "frames.jsonl").read_text().splitlines()) == len(frames)


class SlowTracker:
    """The tracker with 60 ms more work per frame: overload at 60 frames/s in."""

    def __init__(self, tracker, extra=0.06):
        self.tracker, self.extra = tracker, extra
        self.config = tracker.config

    def step(self, obs, frame):
        time.sleep(self.extra)
        return self.tracker.step(obs, frame)


def _counting(sources):
    """Count each source's frame reads (the simulated camera's decoding)."""
    reads = []
    for s in sources:
        def read(k, _read=s.read, name=s.name):
            reads.append((name, k))
            return _read(k)
        s.read = read
    return reads


def test_overload_drops_whole_instants_and_latency_does_not_grow(walk):
    slow = SlowTracker(_tracker(walk))
    sources = _playback(walk, speed=2.0, **{n: {"loop": True, "duration": 1.5} for n in walk["seq"].camera_names})
    reads = _counting(sources)
    run = LiveRun(sources, walk["seq"].rig, slow, LiveConfig(fps=2 * FPS, max_open=4, max_latency=0.2),
                  background=walk["background"])
    summary = run.run()
    live = summary["live"]
    # Never decode an instant that is dropped: exactly the tracked instants' images were read.
    tracked = sorted((n, sources[0].take_frame(j)) for idx in run.tracked_indices for n, j in idx.items())
    assert sorted(reads) == tracked and len(reads) < live["packets"] / 2
    # The latency's parts add up to it, instant by instant.
    for r in run.results:
        t = r.timings
        parts = t["queue"] + t["front_end"] + t["handoff"] + t["tracking"]
        assert parts == pytest.approx(t["latency"], abs=1e-6) and min(t[k] for k in run.PARTS) >= 0
    assert set(live["latency_parts_ms"]) == {"assembly", *run.PARTS}
    frames = [r.frame for r in run.results]
    assert live["dropped"] > 0 and live["max_open_instants"] <= 4
    assert live["dropped"] + live["incomplete"] + len(frames) == live["instants_formed"] >= 80
    whole = np.mean([len(c) == 4 for c in run.cameras_used])
    assert whole >= 0.8 and np.all(np.diff(frames) > 0)
    # Bounded: a frame waits at most for the previous frame's work and its own (the front end
    # of one overlaps the tracking of the other), a late camera's wait and scheduling slack;
    # nothing accumulates.
    lat = np.array([r.timings["latency"] for r in run.results])
    work = np.array([r.seconds for r in run.results]) + slow.extra
    print(f"overload: tracked {len(frames)} of {live['instants_formed']}, latency max {lat[1:].max():.3f} s")
    assert np.all(lat[1:] < work[1:] + work[:-1] + 0.2 + 0.15)


def test_budget_auto_degrades_when_behind_and_reports_its_levels(walk):
    from hybridtrack.live import BudgetConfig, BudgetLevel

    # A machine "always behind": high is a hundredth of a period, so every dwell a level cheaper.
    levels = (BudgetLevel(), BudgetLevel(0.5), BudgetLevel(0.5, 0.5, 1, boundary=False))
    budget = BudgetConfig(levels=levels, high=0.01, low=0.005, dwell=0.0, min_particles=2)
    tracker = _tracker(walk)
    # 3 s: enough instants (3 per level, then 3 more at the last) even on a machine loaded 20 times over.
    run = LiveRun(_playback(walk, **{n: {"loop": True, "duration": 3.0} for n in walk["seq"].camera_names}),
                  walk["seq"].rig, tracker, LiveConfig(fps=FPS, budget=budget), background=walk["background"])
    summary = run.run()
    b = summary["live"]["budget"]
    print(f"budget: {len(run.results)} instants tracked, per level {b['frames_at_level']}")
    assert b["final_level"] == 2 and b["changes"] == 2
    assert sum(b["frames_at_level"].values()) == len(run.results)
    lv = [r.timings["budget_level"] for r in run.results]
    assert lv[0] == 0 and lv[-1] == 2 and np.all(np.diff(lv) >= 0)
    assert tracker.proposal.n_particles == 4
    # At level 2, 3 of the 4 cameras (the front end of the first instant there may be level 1's).
    at2 = [len(c) for c, k in zip(run.cameras_used, lv) if k == 2]
    assert len(at2) >= 3 and all(n == 3 for n in at2[1:])


def test_a_camera_that_stalls_for_a_second_does_not_stop_the_others(walk):
    sources = _playback(walk, C2={"stall": (5, 1.0), "loop": True, "duration": 1.6},
                        **{n: {"loop": True, "duration": 1.6} for n in ("C1", "C3", "C4")})
    run = LiveRun(sources, walk["seq"].rig, _tracker(walk), LiveConfig(fps=FPS), background=walk["background"])
    summary = run.run()
    stamps = np.array(run.tracked_stamps) - min(run.tracked_stamps) + 0.0
    frames = np.array([r.frame for r in run.results])
    has_c2 = np.array(["C2" in c for c in run.cameras_used])
    during = (frames > 8) & (frames < 5 + 28)  # C2 is silent for frames 5..34
    after = frames >= 37
    print(f"stall: frames {frames.tolist()} with C2 {has_c2.astype(int).tolist()}")
    assert during.sum() >= 2 and not has_c2[during].any()
    assert after.any() and has_c2[after].any()  # it comes back
    assert summary["live"]["cameras"]["C1"]["frames"] >= 45
    assert summary["live"]["cameras"]["C2"]["frames"] < summary["live"]["cameras"]["C1"]["frames"] - 20
    assert stamps.max() > 1.0


def test_a_source_that_dies_is_left_out_and_reported(walk, tmp_path):
    run = LiveRun(_playback(walk, C3={"die_at": 8}), walk["seq"].rig, _tracker(walk), LiveConfig(fps=FPS),
                  background=walk["background"], out_dir=tmp_path / "out")
    summary = run.run()
    live = summary["live"]
    frames = np.array([r.frame for r in run.results])
    has_c3 = np.array(["C3" in c for c in run.cameras_used])
    assert summary["complete"] and live["ended"] == "sources ended"
    assert live["cameras"]["C3"]["error"] and "simulated failure" in live["cameras"]["C3"]["error"]
    assert any("C3" in p for p in live["problems"])
    assert not has_c3[frames >= 8].any() and frames.max() >= 25
    assert json.loads((tmp_path / "out" / "summary.json").read_text())["live"]["cameras"]["C1"]["frames"] == N_FRAMES


def test_cli_learns_the_background_from_folders_being_written(walk, tmp_path):
    """Another program writes frames into one folder per camera: first the empty scene, then the
    take; the CLI learns the background from the first second and tracks the rest."""
    import shutil

    from hybridtrack.cli import main as cli_main
    from hybridtrack.evaluate import load_track

    seq, names = walk["seq"], walk["seq"].camera_names
    dirs = {n: tmp_path / "in" / n for n in names}
    for d in dirs.values():
        d.mkdir(parents=True)
    n_lead = 60  # two seconds of the empty scene at 30 frames/s

    def writer():
        bg = {n: sorted((seq.folder / "background" / n).iterdir()) for n in names}
        t0 = time.monotonic()
        for j in range(n_lead + N_FRAMES):
            time.sleep(max(0.0, t0 + j / FPS - time.monotonic()))
            for n in names:
                src = bg[n][j % len(bg[n])] if j < n_lead else seq.folder / "images" / n / f"{j - n_lead:06d}.jpg"
                tmp = dirs[n] / f".{j:06d}.jpg"
                shutil.copyfile(src, tmp)
                tmp.rename(dirs[n] / f"{j:06d}.jpg")

    out = tmp_path / "out"
    argv = ["live", *[str(dirs[n]) for n in names], "--calibration", str(seq.folder / "intri.yml"),
            "--model", str(walk["root"] / "model.npz"), "--out", str(out), "--background", "1.0",
            "--no-serve", "--folder-timeout", "1.0", "--particles", "8", "--threads", "1", "--quiet",
            "--group-by", "index", "--consume"]
    w = threading.Thread(target=writer, daemon=True)
    code = []
    cli = threading.Thread(target=lambda: code.append(cli_main(argv)), daemon=True)
    cli.start()
    time.sleep(0.2)  # the folder sources are open (they skip files already there)
    w.start()
    w.join(20)
    cli.join(30)
    assert code == [0]
    t = load_track(out)
    summary = json.loads((out / "summary.json").read_text())
    take = t["frames"] >= n_lead
    print(f"folders: tracked {len(t['frames'])} instants, {take.sum()} of the take; hull points {t['n_points'].tolist()}")
    # The learnt background is right: the empty scene after it gives no hull, the person does.
    assert take.sum() >= 2 and (~take).sum() >= 2, summary["live"]
    assert np.all(t["n_points"][~take] == 0) and np.all(t["n_points"][take] > 100)
    assert np.all(np.isfinite(t["joints"][take]))
    assert summary["live"]["ended"] == "sources ended" and (out / "track.bvh").exists()
    assert not any(any(d.iterdir()) for d in dirs.values())  # --consume: every frame read and deleted


def test_video_file_source_plays_at_its_rate_and_bad_sources_are_refused(walk, tmp_path):
    import cv2

    seq = walk["seq"]
    path = tmp_path / "C1.avi"
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), FPS, (160, 120))
    for k in range(10):
        vw.write(seq.read_camera(k, "C1")[0])
    vw.release()
    got = []
    src = CaptureSource("C1", str(path))
    t0 = time.monotonic()
    src.start(got.append, t0)
    src.join(5)
    assert src.done and src.error is None
    assert [p.index for p in got] == list(range(10)) and got[-1].image.shape == (120, 160, 3)
    assert got[-1].arrival - got[0].arrival == pytest.approx(9 / FPS, abs=0.05)
    with pytest.raises(SequenceError, match="cannot open"):
        open_sources([str(path), str(tmp_path / "missing.mp4")], seq.rig)
    with pytest.raises(HybridTrackError, match="only 4 cameras"):
        open_sources([str(tmp_path)] * 5, seq.rig)
    with pytest.raises(InputDataError, match="at least 2 cameras"):
        LiveRun(_playback(walk)[:1], seq.rig, _tracker(walk))
    from hybridtrack.cli import main as cli_main

    held = tmp_path / "held"
    held.mkdir()
    (held / "frames.jsonl").write_text("")
    assert cli_main(["live", "0", "1", "--calibration", str(seq.folder), "--model", str(walk["root"] / "model.npz"),
                     "--out", str(held)]) == 2  # an earlier run is not replaced without --overwrite
    with PoseServer("127.0.0.1", 0) as taken:
        port = int(taken.url.rsplit(":", 1)[1])
        with pytest.raises(InputDataError, match="choose another --port"):
            PoseServer("127.0.0.1", port)


def test_a_folders_jpegs_are_decoded_by_simplejpeg_with_opencvs_pixels(tmp_path, monkeypatch):
    """FolderSource decodes a colour JPEG by the sequence reader's simplejpeg path (the same
    pixels as cv2.imdecode), a PNG by OpenCV, and gives None for a file that is no image."""
    import cv2

    from hybridtrack import sequence as sequence_module
    from hybridtrack.live.sources import FolderSource, decode_image, resolve

    # simplejpeg is a dependency (pyproject.toml): its absence is a broken install, not a skip.
    assert sequence_module._simplejpeg is not None, "simplejpeg is not installed"
    rng = np.random.default_rng(3)
    img = cv2.GaussianBlur(rng.integers(0, 256, (96, 128, 3), dtype=np.uint8), (5, 5), 0)
    jpg = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, 85])[1].tobytes()
    png = cv2.imencode(".png", img)[1].tobytes()
    calls = []
    real = sequence_module._simplejpeg.decode_jpeg
    monkeypatch.setattr(sequence_module._simplejpeg, "decode_jpeg", lambda *a, **k: calls.append(1) or real(*a, **k))
    folder = tmp_path / "cam"
    folder.mkdir()
    src = FolderSource("C1", folder, poll=0.005, stop_after=0.3)
    got = []
    (folder / "000001.jpg").write_bytes(jpg)
    (folder / "000002.png").write_bytes(png)
    (folder / "000003.jpg").write_bytes(b"not a jpeg")
    src.start(lambda packet: got.append((packet.index, resolve(packet.image))), time.monotonic())
    src.join(10.0)
    assert [i for i, _ in got] == [1, 2, 3]
    np.testing.assert_array_equal(got[0][1], cv2.imdecode(np.frombuffer(jpg, np.uint8), cv2.IMREAD_COLOR))
    np.testing.assert_array_equal(got[1][1], img)
    assert got[2][1] is None and len(calls) == 2       # the JPEG and the bad ".jpg" tried simplejpeg
    assert decode_image(png, "x.png") is not None and len(calls) == 2
