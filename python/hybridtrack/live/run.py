"""The live run: sources -> instants -> silhouettes and hull -> tracker -> outputs, as it records.

Three kinds of thread: one per source (see :mod:`.sources`), one front end and the caller's
(tracking). The front end takes the newest ready instant from the grouper (older ones are
dropped), segments its cameras and builds the hull while the tracker steps the previous
instant; one observed instant is held between them, and the front end picks it just in time
(when the tracker's remaining work equals its own, from running estimates of both). So nothing
queues: when tracking falls behind, whole instants are skipped and counted; the latency is
about one frame's work (front end + tracking) plus the wait for the instant, and the throughput
one per max(front end, tracking) (with ``overlap=False``: one per front end + tracking).

Before tracking, the empty scene is learnt for ``background_seconds`` (the person steps in
afterwards), unless a fitted :class:`hybridtrack.silhouettes.BackgroundModel` is given.
"""

from __future__ import annotations

import collections
import dataclasses
import queue
import resource
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from ..body import DOF_NAMES, JOINT_NAMES
from ..errors import CalibrationError, InputDataError, SequenceError
from ..frames import Observation, TrackResult
from ..smoothing import OnlineSmoother
from .grouping import InstantGrouper, percentile
from .budget import Budget, BudgetConfig, BudgetController, scaled_backgrounds
from .sources import Packet, resolve


@dataclass(frozen=True)
class LiveConfig:
    """Settings of a live run.

    ``fps``: the cameras' nominal rate (frame numbers in timestamp mode, the default tolerance,
    the background frames kept). ``group_by``: ``"timestamp"`` or ``"index"``. ``tolerance``
    (s): how far apart one instant's timestamps may be (default half a frame period).
    ``max_latency`` (s): how long an instant waits for a missing camera before it goes on
    without it. ``stall`` (s): a camera silent for this long is not waited for until it is
    heard again. ``min_cameras``: fewer and the instant is not tracked. ``max_open``: instants
    held while they fill. ``background_seconds``: the empty scene learnt first;
    ``background_frames``: at most this many of its frames kept per camera (evenly spread).
    ``overlap``: the next instant's front end runs while the tracker steps this one.
    ``report_every`` (s): how often the live figures are printed. ``window``: frames the
    printed latency percentiles cover. ``overlay_every``: frames between overlay images (MJPEG
    stream, preview window), when anyone watches. ``budget``: a :class:`.budget.BudgetConfig` to
    degrade gracefully when the run cannot keep up (fewer particles, hull points, cameras on the
    instants where it is behind; restored when it catches up), ``None`` (default): off, the poses
    are offline ``track``'s.
    """

    fps: float = 30.0
    group_by: str = "timestamp"
    tolerance: float | None = None
    max_latency: float = 0.067
    stall: float = 0.25
    min_cameras: int = 2
    max_open: int = 5
    background_seconds: float = 2.0
    background_frames: int = 15
    overlap: bool = True
    report_every: float = 1.0
    window: int = 300
    overlay_every: int = 3
    budget: BudgetConfig | None = None

    def __post_init__(self) -> None:
        if not (self.fps > 0 and self.max_latency >= 0 and self.stall > 0 and self.background_seconds >= 0):
            raise InputDataError("LiveConfig: fps and stall must be > 0, max_latency and background_seconds >= 0")
        if self.group_by not in ("timestamp", "index"):
            raise InputDataError(f"LiveConfig: group_by must be 'timestamp' or 'index', got {self.group_by!r}")
        if self.tolerance is not None and not self.tolerance > 0:
            raise InputDataError(f"LiveConfig: tolerance must be > 0 seconds, got {self.tolerance}")
        if self.min_cameras < 2:
            raise InputDataError(f"LiveConfig: the hull needs min_cameras >= 2, got {self.min_cameras}")
        if self.max_open < 1 or self.background_frames < 1 or self.window < 1 or self.overlay_every < 1:
            raise InputDataError("LiveConfig: max_open, background_frames, window and overlay_every must be >= 1")

    @property
    def tolerance_seconds(self) -> float:
        return self.tolerance if self.tolerance is not None else 0.5 / self.fps


class LiveFrontEnd:
    """An instant's images -> silhouettes (``background``, a fitted BackgroundModel) -> visual
    hull on ``rig``, the cameras decoded (a :class:`.sources.Deferred` image is decoded here, so
    only tracked instants are) and segmented on ``pool``. The same calls as
    :class:`hybridtrack.pipeline.FrontEnd`, so an instant gives the observation the offline
    front end gives for the same images. ``cameras``: at most this many cameras are used
    (``None``: all; the budget sets fewer), the first of ``order`` (the rig's order unless set)
    that the instant has."""

    def __init__(self, rig, background, hull_config=None, pool=None) -> None:
        from ..hull import HullConfig

        self.rig, self.background = rig, background
        self.hull_config = hull_config or HullConfig()
        self.pool = pool
        self.cameras: int | None = None
        self.order: tuple[str, ...] = tuple(rig.names)

    def _mask(self, name: str, image):
        try:
            image = resolve(image)
            if image is None:
                return name, None, f"camera {name!r} dropped from the instant: its frame could not be decoded"
            return name, self.background.segment_one(name, image), None
        except (InputDataError, SequenceError) as exc:
            return name, None, f"camera {name!r} dropped from the instant: {exc}"

    def observe(self, images: dict) -> tuple[Observation, tuple[str, ...], list[str]]:
        """``(Observation, cameras used, problems)`` for ``images`` (camera -> BGR image or
        Deferred)."""
        from ..hull import visual_hull

        names = [n for n in self.order if n in images and n in self.background.names]
        if self.cameras is not None and len(names) > self.cameras:
            keep = set(names[:self.cameras])
            names = [n for n in self.rig.names if n in keep]
        jobs = (lambda n: self._mask(n, images[n]))
        results = list(self.pool.map(jobs, names)) if self.pool and len(names) > 1 else [jobs(n) for n in names]
        masks = {n: m for n, m, _ in results if m is not None}
        problems = [p for _, _, p in results if p is not None]
        if len(masks) < 2:
            return Observation(np.zeros((0, 3)), np.zeros((0, 3))), tuple(masks), problems
        hull = visual_hull(masks, self.rig, self.hull_config)
        return Observation(hull.points, hull.normals), tuple(masks), problems


class LiveStats:
    """The live figures: instants in and out per second, latency (last image to pose) median and
    95th percentile, drops. ``latencies`` keeps one float per tracked frame (the summary's)."""

    def __init__(self, grouper: InstantGrouper, sources, window: int = 300) -> None:
        self.grouper, self.sources = grouper, sources
        self.latencies: list[float] = []
        self.recent = collections.deque(maxlen=window)
        self.started = time.monotonic()
        self.problems: list[str] = []
        self._problem_counts: collections.Counter = collections.Counter()
        self._last = (self.started, 0, 0, 0)
        self.rss_kb_start = _rss_kb()
        self.cpu_started = time.process_time()

    def problem(self, text: str) -> bool:
        """Record a problem; ``True`` the first time a kind of problem is seen (to print it)."""
        kind = text.split(":")[0]
        self._problem_counts[kind] += 1
        if self._problem_counts[kind] <= 3:
            self.problems.append(text)
        return self._problem_counts[kind] == 1

    def snapshot(self) -> dict:
        c = self.grouper.counts
        elapsed = max(time.monotonic() - self.started, 1e-9)
        lat = np.array(self.latencies)
        return {
            "seconds": elapsed, "packets": sum(s.frames for s in self.sources), "instants_formed": c.formed, "instants_tracked": len(lat),
            "dropped": c.dropped, "incomplete": c.incomplete, "late_packets": c.late, "max_open_instants": c.max_open,
            "drop_rate": c.dropped / max(c.formed, 1),
            "fps_in": c.formed / elapsed, "fps_out": len(lat) / elapsed,
            "latency_ms_median": 1e3 * percentile(lat, 50), "latency_ms_p95": 1e3 * percentile(lat, 95),
            "latency_ms_max": 1e3 * float(lat.max()) if len(lat) else float("nan"),
            "cameras": {s.name: {"frames": s.frames, "alive": not s.done, "error": s.error} for s in self.sources},
            "peak_rss_mb": _rss_kb() / 1024.0,
            # The process's CPU (every thread) since tracking began, per tracked instant.
            "cpu_ms_per_instant": 1e3 * (time.process_time() - self.cpu_started) / max(len(lat), 1),
        }

    def line(self) -> str:
        """One line of the figures since the last line (latency over the last ``window`` frames)."""
        now = time.monotonic()
        c = self.grouper.counts
        t, formed, tracked, dropped = self._last
        dt = max(now - t, 1e-9)
        done = len(self.latencies)
        self._last = (now, c.formed, done, c.dropped)
        lat = np.array(self.recent)
        alive = sum(not s.done for s in self.sources)
        return (f"in {(c.formed - formed) / dt:5.1f}/s  out {(done - tracked) / dt:5.1f}/s  "
                f"latency median {1e3 * percentile(lat, 50):5.0f} ms  p95 {1e3 * percentile(lat, 95):5.0f} ms  "
                f"dropped {c.dropped} ({100 * c.dropped / max(c.formed, 1):.0f}%)  cameras {alive}/{len(self.sources)}")


class PerCameraBackground:
    """One :class:`hybridtrack.silhouettes.BackgroundModel` per camera, fitted in parallel: the
    same models as one fitted on all cameras (each camera's is learnt on its own frames)."""

    def __init__(self, models: dict) -> None:
        self.models = models

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.models)

    def segment_one(self, name: str, image):
        if name not in self.models:
            raise InputDataError(f"no background model for camera {name!r} (fitted: {list(self.models)})")
        return self.models[name].segment_one(name, image)


def fit_background(frames: dict, config=None, pool=None) -> PerCameraBackground:
    """Learn each camera's empty scene from ``frames`` (camera -> list of BGR images), the
    cameras on ``pool`` in parallel (OpenCV releases the GIL)."""
    from ..silhouettes import BackgroundModel

    def fit(name):
        return name, BackgroundModel.fit([name], {name: frames[name]}, config)

    names = list(frames)
    return PerCameraBackground(dict(pool.map(fit, names) if pool else map(fit, names)))


def _ema(old: float, new: float, alpha: float = 0.2) -> float:
    return new if old == 0.0 else (1 - alpha) * old + alpha * new


def _rss_kb() -> int:
    """Peak resident memory of the process so far, kB (Linux's ru_maxrss)."""
    return int(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)


@dataclass
class LiveTake:
    """What the writer's summary describes for a live run in place of a sequence folder:
    ``folder`` (the calibration's), ``n_frames`` (instants formed), ``fps`` (tracked instants per
    second of capture time: the BVH's rate), ``ground_truth`` (``None`` unless given)."""

    folder: str
    n_frames: int
    fps: float
    ground_truth: object = None


class LiveRun:
    """One live run. ``sources``: :class:`.sources.Source` s, one per camera of ``rig`` (by
    name); ``tracker``: a :class:`hybridtrack.tracker.Tracker`; ``background``: a fitted
    BackgroundModel, or ``None`` to learn the empty scene first. ``out_dir``: where
    ``frames.jsonl`` is streamed and ``track.npz``, ``track.bvh``, ``summary.json`` are written at
    the end. ``server``: a :class:`.server.PoseServer` (or ``None``). ``echo``: prints the live
    figures (e.g. to stderr). ``preview``: show the overlay in a window (when a display exists).
    ``calibration``: named in the summary. ``ground_truth``: a GroundTruth whose frames are the
    instants' frame numbers, for metrics in the summary."""

    def __init__(self, sources, rig, tracker, config: LiveConfig | None = None, background=None, out_dir=None,
                 server=None, echo=None, preview: bool = False, calibration: str = "", ground_truth=None) -> None:
        self.config = config or LiveConfig()
        self.sources = list(sources)
        names = [s.name for s in self.sources]
        if len(names) < 2:
            raise InputDataError(f"live tracking needs at least 2 cameras, got {len(names)}")
        if len(set(names)) != len(names):
            raise InputDataError(f"two sources for one camera: {names}")
        unknown = [n for n in names if n not in rig]
        if unknown:
            raise CalibrationError(f"sources for cameras {unknown} that the calibration lacks (it has {list(rig.names)})")
        self.rig = rig.subset(names)
        self.tracker, self.background, self.out_dir = tracker, background, out_dir
        self.server, self.echo, self.calibration, self.ground_truth = server, echo, calibration, ground_truth
        self.preview = preview
        c = self.config
        self.grouper = InstantGrouper(names, c.group_by, c.tolerance_seconds, c.max_latency, c.stall, c.min_cameras,
                                      c.max_open, c.fps)
        self.stats = LiveStats(self.grouper, self.sources, c.window)
        self.results: list = []
        # A causal smoother (the tracker config's, when its lag is 0) for what is published and
        # drawn; the saved track gets the same numbers from the writer (pipeline.TrackWriter).
        sm = tracker.config.smoother
        self._smoother = OnlineSmoother(sm, c.fps, tracker.body, tracker.limits) if sm.enabled and sm.lag == 0 else None
        self.cameras_used: list[tuple[str, ...]] = []  # per tracked instant
        self.tracked_stamps: list[float] = []
        self.tracked_indices: list[dict] = []  # per tracked instant: camera -> its packet's index
        self._phase = "background"
        self._bg_frames: dict[str, list] = {n: [] for n in names}
        self._bg_count: dict[str, int] = dict.fromkeys(names, 0)
        self._stop = threading.Event()
        self._obs: queue.Queue = queue.Queue(maxsize=1)
        # The front end picks the next instant only once the tracker has taken the last one.
        self._credit = threading.Semaphore(1)
        self._fe_est = self._track_est = 0.0  # running estimates of each side's seconds per frame
        self._error: BaseException | None = None
        self.budget: Budget | None = None
        self._scaled: dict = {}  # the budget's background models at lower resolutions
        self.ended = "running"

    # -- packets from the sources -----------------------------------------------------------------
    def _on_packet(self, p: Packet) -> None:
        if self._phase == "live":
            self.grouper.put(p)
        elif self._phase == "background":
            # Keep every stride-th frame: at most background_frames, spread over the period.
            c = self.config
            stride = max(1, int(round(c.background_seconds * c.fps / c.background_frames)))
            k = self._bg_count[p.camera]
            self._bg_count[p.camera] = k + 1
            if k % stride == 0 and len(self._bg_frames[p.camera]) < c.background_frames:
                img = resolve(p.image)  # only the kept frames are decoded
                if img is not None:
                    self._bg_frames[p.camera].append(img)

    def _on_done(self, source) -> None:
        self.grouper.close_camera(source.name)
        if source.error:
            self._say(f"camera {source.name!r} died: {source.error}; going on without it", problem=True)

    def _say(self, text: str, problem: bool = False) -> None:
        first = self.stats.problem(text) if problem else True
        if self.echo is not None and first:
            self.echo(text)

    # -- the background ---------------------------------------------------------------------------
    def _learn_background(self, pool):
        self._stop.wait(self.config.background_seconds)
        self._phase = "fitting"
        frames = {n: f for n, f in self._bg_frames.items() if f}
        # Emptied, not removed: a source thread may still be appending its last frame.
        self._bg_frames = {n: [] for n in self._bg_frames}
        missing = [n for n in self.rig.names if n not in frames]
        if len(frames) < self.config.min_cameras:
            raise SequenceError(f"no frames of the empty scene from cameras {missing} in "
                                f"{self.config.background_seconds} s of background; check the sources")
        if missing:
            self._say(f"cameras {missing} sent no background frames: left out", problem=True)
        self._check_sizes(frames)
        sil = self.tracker.config.silhouettes
        model = fit_background(frames, sil, pool)
        if self.config.budget is not None:
            # The budget's cheaper silhouettes, learnt from the same empty scene.
            self._scaled = scaled_backgrounds(self.config.budget.levels, lambda c: fit_background(frames, c, pool), sil)
        self._go_live()
        return model

    def _go_live(self) -> None:
        self.stats.cpu_started = time.process_time()
        self.stats.started = time.monotonic()
        self.stats._last = (self.stats.started, 0, 0, 0)
        self.grouper.begin()
        self._phase = "live"

    def _check_sizes(self, frames: dict) -> None:
        """Fill in image sizes the calibration lacks; refuse images of another size."""
        cams = []
        for cam in self.rig:
            if cam.name in frames:
                h, w = frames[cam.name][0].shape[:2]
                if cam.size is None:
                    cam = cam.with_size((w, h))
                elif cam.size != (w, h):
                    raise CalibrationError(f"camera {cam.name!r}: its frames are {w}x{h} but the calibration "
                                           f"says {cam.size[0]}x{cam.size[1]}")
            cams.append(cam)
        from ..cameras import Rig

        self.rig = Rig(tuple(cams))

    # -- the front end thread ---------------------------------------------------------------------
    def _observe(self, front_end: LiveFrontEnd, inst) -> tuple:
        """``(instant, observation, cameras used, picked, front end start, front end end)``."""
        t0 = time.monotonic()
        obs, used, problems = front_end.observe(inst.images)
        for text in problems:
            self._say(text, problem=True)
        return inst, obs, used, t0, t0, time.monotonic()

    def _front(self, front_end: LiveFrontEnd) -> None:
        try:
            while not self._stop.is_set():
                if not self._credit.acquire(timeout=0.1):
                    continue
                # Just in time: pick the instant so that its front end ends when the tracker
                # frees up, not earlier (a fresher instant, the same throughput).
                delay = self._track_est - self._fe_est
                if delay > 0 and self._stop.wait(delay):
                    break
                inst = self.grouper.take(timeout=0.1)
                if inst is None:
                    self._credit.release()
                    if self.grouper.finished:
                        break
                    continue
                item = self._observe(front_end, inst)
                self._fe_est = _ema(self._fe_est, item[5] - item[4])
                while not self._stop.is_set():
                    try:
                        self._obs.put(item, timeout=0.1)
                        break
                    except queue.Full:
                        continue
        except BaseException as exc:  # handed to the tracking thread, which raises it
            self._error = exc
        finally:
            self._put_end()

    def _put_end(self) -> None:
        while not self._stop.is_set():
            try:
                self._obs.put(None, timeout=0.1)
                return
            except queue.Full:
                continue

    # -- the run ------------------------------------------------------------------------------------
    def run(self, duration: float | None = None, stop: threading.Event | None = None) -> dict:
        """Run until the sources end, ``duration`` seconds of tracking pass, ``stop`` is set, or
        Ctrl-C; returns the summary (``summary["live"]`` has the live figures)."""
        from ..pipeline import TrackWriter

        writer = TrackWriter(self.out_dir, self.tracker) if self.out_dir is not None else None
        self._writer = writer
        t0 = time.monotonic() + 0.05
        for s in self.sources:
            s.start(self._on_packet, t0, self._on_done)
        front = None
        pool = ThreadPoolExecutor(max_workers=max(1, self.tracker.config.threads or 2),
                                  thread_name_prefix="hybridtrack-live-camera")
        complete = False
        try:
            if self.background is None:
                if self.echo:
                    self.echo(f"learning the empty scene for {self.config.background_seconds:g} s: keep out of view")
                t = time.monotonic()
                self.background = self._learn_background(pool)
                if self.echo:
                    self.echo(f"background learnt from {len(self.background.names)} cameras "
                              f"(fitted in {time.monotonic() - t - self.config.background_seconds:.1f} s): step in")
            else:
                self._go_live()
                self._check_sizes({})
            front_end = LiveFrontEnd(self.rig, self.background, self.tracker.config.hull, pool)
            if self.config.overlap:
                front = threading.Thread(target=self._front, args=(front_end,), daemon=True,
                                         name="hybridtrack-live-frontend")
                front.start()
            self._track(front_end, duration, stop)
            self.ended = self.ended if self.ended != "running" else "sources ended"
            complete = True
        except KeyboardInterrupt:
            self.ended, complete = "interrupted", True
        finally:
            self._stop.set()
            for s in self.sources:
                s.stop()
            if front is not None:
                front.join(timeout=5.0)
            for s in self.sources:
                s.join(timeout=2.0)
            pool.shutdown(wait=True)
            self._close_preview()
            if self.ended == "running":
                self.ended = "error"
            summary = self._finish(writer, complete)
        return summary

    def _next(self, front_end: LiveFrontEnd):
        """The next observed instant, or ``None`` at the end."""
        if self.config.overlap:
            while True:
                try:
                    item = self._obs.get(timeout=0.1)
                    self._credit.release()
                    break
                except queue.Empty:
                    if self._stop.is_set():
                        return None
            if item is None and self._error is not None:
                raise self._error
            return item
        while True:
            inst = self.grouper.take(timeout=0.1)
            if inst is not None:
                return self._observe(front_end, inst)
            if self.grouper.finished or self._stop.is_set():
                return None

    def _track(self, front_end: LiveFrontEnd, duration, stop) -> None:
        started = time.monotonic()
        next_report = started + self.config.report_every
        budget = None
        if self.config.budget is not None:
            budget = Budget(self.tracker, front_end, BudgetController(1.0 / self.config.fps, self.config.budget),
                            self._scaled)
        self.budget = budget
        while True:
            if stop is not None and stop.is_set():
                self.ended = "stopped"
                return
            if duration is not None and time.monotonic() - started >= duration:
                self.ended = "duration"
                return
            item = self._next(front_end)
            if item is None:
                if self.echo and self.grouper.finished:
                    self.echo("the sources ended")
                return
            inst, obs, used, picked, fe_start, fe_end = item
            t_step = time.monotonic()
            r = self.tracker.step(obs, inst.frame)
            done = time.monotonic()
            first = not self.results
            origin = inst.last_arrival
            # The latency's parts, from the instant's last image: waiting to be picked, the front
            # end, waiting for the tracker (busy with the instant before), tracking, output.
            r.timings.update({"assembly": origin - inst.first_arrival, "queue": picked - origin,
                              "front_end": fe_end - fe_start, "handoff": t_step - fe_end, "tracking": done - t_step,
                              "latency": done - origin})
            if budget is not None:
                r.timings["budget_level"] = budget.applied
                budget.count()
            r.seconds += fe_end - fe_start
            self.results.append(r)
            self.cameras_used.append(used)
            self.tracked_indices.append(dict(inst.indices))
            self.tracked_stamps.append(inst.key if self.config.group_by == "timestamp" else min(inst.timestamps.values()))
            if self._writer is not None:
                self._writer.write(r)
            shown = self._smoother.push(r)[-1] if self._smoother is not None else r
            if self.server is not None:
                self.server.publish(pose_record(shown, used, done - origin))
            self._show(inst, shown)
            end = time.monotonic()
            latency = end - origin
            r.timings["output"] = end - done
            self.stats.latencies.append(latency)
            self.stats.recent.append(latency)
            if not first:  # the first (initialisation) frame is no estimate of the next
                self._track_est = _ema(self._track_est, end - t_step)
            if budget is not None and not first:
                fe, back = fe_end - fe_start, end - t_step
                budget.apply(budget.controller.update(max(fe, back) if self.config.overlap else fe + back))
            if self.echo is not None and end >= next_report:
                self.echo(self.stats.line() + (f"  budget level {budget.applied}" if budget is not None else ""))
                next_report = end + self.config.report_every

    # -- overlays ------------------------------------------------------------------------------------
    def _show(self, inst, r) -> None:
        want_stream = self.server is not None and self.server.wants_overlay
        if not (want_stream or self.preview) or len(self.results) % self.config.overlay_every:
            return
        import cv2

        grid = overlay_grid(self.rig, {n: img for n, img in ((n, resolve(i)) for n, i in inst.images.items())
                                       if img is not None}, r.joints)
        if want_stream:
            ok, buf = cv2.imencode(".jpg", grid, [cv2.IMWRITE_JPEG_QUALITY, 80])
            if ok:
                self.server.publish_jpeg(buf.tobytes())
        if self.preview:
            try:
                cv2.imshow("hybridtrack live", grid)
                cv2.waitKey(1)
            except cv2.error as exc:  # an OpenCV built without a GUI (opencv-python-headless)
                self.preview = False
                self._say(f"no preview window: {str(exc).strip().splitlines()[-1]}", problem=True)

    def _close_preview(self) -> None:
        if self.preview:
            import cv2

            try:
                cv2.destroyAllWindows()
            except cv2.error:
                pass

    # -- the end --------------------------------------------------------------------------------------
    def _finish(self, writer, complete: bool) -> dict:
        live = self.stats.snapshot()
        live["ended"] = self.ended
        live["problems"] = self.stats.problems
        live["config"] = dataclasses.asdict(self.config)
        live["latency_parts_ms"] = self.latency_parts()
        if self.budget is not None:
            live["budget"] = self.budget.summary()
        stamps = np.array(self.tracked_stamps)
        fps = (len(stamps) - 1) / (stamps[-1] - stamps[0]) if len(stamps) > 1 and stamps[-1] > stamps[0] else self.config.fps
        if writer is None:
            return {"frames_done": len(self.results), "complete": complete, "live": live}
        writer.extra = {**writer.extra, "live": live}
        take = LiveTake(self.calibration, self.grouper.counts.formed, float(fps), self.ground_truth)
        return writer.close(self.results, take, complete=complete)

    PARTS = ("queue", "front_end", "handoff", "tracking", "output")

    def latency_parts(self) -> dict:
        """Median and 95th percentile (ms) of each part of the latency (:attr:`PARTS`, which add
        up to it, frame by frame) and of ``assembly`` (the first to the last image of an instant,
        before the latency starts), over the tracked instants after the first."""
        rs = self.results[1:]
        out = {}
        for k in ("assembly",) + self.PARTS:
            v = [r.timings[k] for r in rs if k in r.timings]
            out[k] = {"median": 1e3 * percentile(v, 50), "p95": 1e3 * percentile(v, 95)}
        return out

    @property
    def track_result(self) -> TrackResult:
        return TrackResult(self.results)


def pose_record(r, cameras, latency: float) -> dict:
    """The JSON line of one tracked instant (the format :mod:`.server` documents)."""
    def num(x):
        return None if not np.isfinite(x) else float(x)

    return {"type": "pose", "frame": int(r.frame), "time": time.time(), "latency_ms": round(1e3 * latency, 2),
            "cameras": list(cameras), "joints": [[num(v) for v in j] for j in r.joints],
            "pose": [num(v) for v in r.pose], "distance": num(r.distance), "lost": bool(r.lost)}


def hello_record(fps: float) -> dict:
    return {"joint_names": list(JOINT_NAMES), "dof_names": list(DOF_NAMES), "units": "mm", "fps": fps}


def overlay_grid(rig, images: dict, joints, width: int = 320):
    """The cameras' images with the estimate drawn in, each scaled to ``width`` and tiled four
    to a row (BGR uint8)."""
    import cv2

    from ..pipeline import draw_skeleton

    tiles = []
    for cam in rig:
        if cam.name not in images:
            continue
        img = images[cam.name]
        s = width / img.shape[1]
        tile = cv2.resize(img, (width, max(1, int(round(img.shape[0] * s)))))
        if np.all(np.isfinite(joints)):
            draw_skeleton(tile, cam.project(joints) * s, (0, 200, 0))
        cv2.putText(tile, cam.name, (6, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1)
        tiles.append(tile)
    cols = min(4, len(tiles))
    h = max(t.shape[0] for t in tiles)
    grid = np.zeros((h * ((len(tiles) + cols - 1) // cols), width * cols, 3), np.uint8)
    for i, t in enumerate(tiles):
        rr, cc = divmod(i, cols)
        grid[rr * h:rr * h + t.shape[0], cc * width:(cc + 1) * width] = t
    return grid


def has_display() -> bool:
    """Whether a preview window can open (an X or Wayland display on Linux)."""
    import os

    return sys.platform != "linux" or bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


__all__ = ["LiveConfig", "LiveFrontEnd", "PerCameraBackground", "fit_background", "LiveStats", "LiveRun", "LiveTake", "pose_record", "hello_record",
           "overlay_grid", "has_display"]
