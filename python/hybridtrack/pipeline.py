"""From a sequence folder to tracker observations, through the filter, to the output folder.

:func:`track` is the run loop: it feeds a :class:`hybridtrack.tracker.Tracker` one frame at a
time, shows progress and writes the outputs; the tracker itself knows frames, not files. The
front end reads one frame at a time (memory stays flat whatever the sequence's length):
images -> silhouettes (background model, or the sequence's own masks) -> visual hull points and
normals. The writer appends each finished frame to ``OUT/frames.jsonl`` at once, so an
interrupted run keeps what it has finished, and completes ``track.npz``, ``track.bvh`` and
``summary.json`` at the end (or at the interruption).
"""

from __future__ import annotations

import dataclasses
import json
import os
import sys
import time
import warnings
from dataclasses import asdict, is_dataclass
from pathlib import Path

import numpy as np

from ._core import __version__
from .body import JOINT_NAMES
from .errors import InputDataError, SequenceError
from .evaluate import evaluate_track
from .frames import FrameResult, Observation, TrackResult
from .smoothing import NoFilter, filter_track, motion_metrics, smooth_results

#: Bones drawn in overlays, as pairs of joint names.
BONES = (("pelvis", "thorax"), ("thorax", "head"), ("r_shoulder", "r_elbow"), ("r_elbow", "r_wrist"),
         ("l_shoulder", "l_elbow"), ("l_elbow", "l_wrist"), ("r_hip", "r_knee"), ("r_knee", "r_ankle"),
         ("l_hip", "l_knee"), ("l_knee", "l_ankle"), ("r_shoulder", "l_shoulder"), ("r_hip", "l_hip"),
         ("thorax", "r_shoulder"), ("thorax", "l_shoulder"), ("pelvis", "r_hip"), ("pelvis", "l_hip"))


class FrontEnd:
    """Silhouettes and visual hull for each frame of a :class:`hybridtrack.sequence.Sequence`.

    ``background``: ``"auto"`` (the empty scene from ``background/``, or estimated from the take
    when there is none: :func:`hybridtrack.background.background_for`, which ``echo`` tells),
    ``"plate"`` or ``"estimate"``. ``consistency``: multi-view pruning of the masks
    (:class:`hybridtrack.consistency.MultiViewConsistency`): ``None`` turns it on when the
    background was estimated (real footage), ``True``/``False`` or a ``ConsistencyConfig``.
    ``keep_masks``: keep every frame's masks small (:attr:`masks`, a
    :class:`hybridtrack.overlay.MaskStore`) for the model-to-mask IoU and overlays.
    ``threads``: the cores the front end may use (0 = one per core; :func:`track` and
    :func:`hybridtrack.api.track_sequence` pass the tracker's), see :meth:`observations`.
    """

    def __init__(self, sequence, silhouettes=None, hull=None, background: str = "auto", consistency=None,
                 keep_masks: bool = False, echo=None, threads: int = 0):
        from .background import background_for
        from .hull import HullConfig
        from .silhouettes import SilhouetteConfig

        self.sequence = sequence
        self.silhouette_config = silhouettes or SilhouetteConfig()
        self.hull_config = hull or HullConfig()
        self.background = None
        self.background_estimate = None
        self.problems: list[str] = []
        self.threads = int(threads) if threads else (os.cpu_count() or 1)
        if not getattr(sequence, "has_masks", False):
            self.background, self.background_estimate = background_for(sequence, self.silhouette_config, background,
                                                                       echo=echo)
        self.consistency = None
        if consistency is None:
            consistency = self.background_estimate is not None
        if consistency is not False:
            from .consistency import ConsistencyConfig, MultiViewConsistency

            config = consistency if isinstance(consistency, ConsistencyConfig) else None
            self.consistency = MultiViewConsistency(sequence.rig, config)
        from .occlusion import load_occluders
        from .overlay import MaskStore

        self.masks = MaskStore() if keep_masks else None
        # SEQ/occluders/<cam>.png: where a camera cannot see the person (the occlusion-aware hull).
        folder = getattr(sequence, "folder", None)
        self.occluders = load_occluders(folder, sequence.rig) if folder is not None else {}

    def _finish(self, i: int, masks: dict) -> dict:
        """The masks of frame ``i`` pruned across views (when on) and kept (when asked)."""
        if self.consistency is not None and len(masks) >= 2:
            masks = self.consistency.prune(masks)
        if self.masks is not None:
            for n, m in masks.items():
                self.masks.put(i, n, m)
        return masks

    def observe(self, frame):
        """``(Observation, seconds)`` for one :class:`hybridtrack.sequence.Frame`."""
        from .occlusion import occlusion_aware_hull

        t0 = time.perf_counter()
        masks = frame.masks if frame.masks else self.background.segment(frame.images)
        masks = self._finish(frame.index, masks)
        hull = occlusion_aware_hull(masks, self.sequence.rig, self.occluders, self.hull_config)
        return Observation(hull.points, hull.normals), time.perf_counter() - t0

    def _camera(self, i: int, name: str):
        """Read and segment one camera's frame ``i``: ``(name, mask or None, problem or None,
        read CPU seconds, segmentation CPU seconds, perf_counter when the image was in, the
        view's hull preparation or None, its CPU seconds)``. The hull's per-view part runs here
        too when no multi-view step changes the masks first (no consistency pruning)."""
        from .hull import prepare_view

        c0 = time.thread_time()
        try:
            image, mask = self.sequence.read_camera(i, name)
        except SequenceError as exc:
            c1 = time.thread_time()
            return name, None, f"frame {i}: camera {name!r} dropped: {exc}", c1 - c0, 0.0, time.perf_counter(), None, 0.0
        read_at = time.perf_counter()
        c1 = time.thread_time()
        if mask is None:
            mask = self.background.segment_one(name, image)
        c2 = time.thread_time()
        view = prepare_view(name, mask, self.sequence.rig, self.hull_config) if self.consistency is None else None
        return name, mask, None, c1 - c0, c2 - c1, read_at, view, time.thread_time() - c2

    def observe_index(self, i: int, pool=None, with_stages: bool = False):
        """``(Observation, seconds, problems)`` for frame ``i``, the cameras read and segmented
        on ``pool`` (OpenCV and the core release the GIL, so cameras go side by side on several
        cores).

        ``with_stages``: a fourth item, ``stages``: the CPU seconds of reading and of the
        silhouettes (summed over cameras) and of the hull, and ``images_read_at``, the
        ``time.perf_counter()`` at which the frame's last image was in (for the latency)."""
        t0 = time.perf_counter()
        names = self.sequence.camera_names
        results = list(pool.map(lambda n: self._camera(i, n), names)) if pool else [self._camera(i, n) for n in names]
        # The cameras are done: every thread is free for the hull's crossings.
        item = self._hull(i, results, self.threads if pool else 1)
        item = (item[0], time.perf_counter() - t0, item[1], item[2])
        return item if with_stages else item[:3]

    def _hull(self, i: int, results: list, threads: int = 1):
        """``(Observation, problems, stages)`` of frame ``i`` from its cameras' :meth:`_camera`
        results; the crossings on ``threads`` of the core's workers (the scheduler's choice: the
        threads that would otherwise idle; the same points for any number)."""
        from dataclasses import replace

        from .occlusion import occlusion_aware_hull

        masks = {r[0]: r[1] for r in results if r[1] is not None}
        problems = [r[2] for r in results if r[2] is not None]
        stages = {"read": sum(r[3] for r in results), "silhouettes": sum(r[4] for r in results),
                  "hull": sum(r[7] for r in results), "images_read_at": max(r[5] for r in results)}
        if len(masks) < 2:
            problems.append(f"frame {i}: fewer than two cameras usable; no hull points")
            return Observation(np.zeros((0, 3)), np.zeros((0, 3))), problems, stages
        c1 = time.thread_time()
        masks = self._finish(i, masks)
        prepared = {r[0]: r[6] for r in results if r[1] is not None} if self.consistency is None else None
        config = self.hull_config if self.hull_config.threads == threads else replace(self.hull_config, threads=threads)
        hull = occlusion_aware_hull(masks, self.sequence.rig, self.occluders, config, prepared=prepared)
        # Thread CPU: with threads > 1 the core's workers' share of the crossings is not counted.
        stages["hull"] += time.thread_time() - c1
        return Observation(hull.points, hull.normals), problems, stages

    def observations(self, start: int = 0, stop: int | None = None, prefetch: bool = True,
                     with_stages: bool = False):
        """Yield ``(frame_index, Observation, seconds)`` (and ``stages``, as in
        :meth:`observe_index`, with ``with_stages``); a camera whose image is missing or
        unreadable in a frame is dropped from that frame with a warning, and tracking goes on.

        The scheduler (README, "Speed"): OpenCV's own threads are off while this runs (its
        parallel loops would compete with the workers below and the core's rayon pool). With
        one thread everything runs in the caller's thread, one thing at a time, so ``threads=1``
        uses one core. With ``threads`` >= 2 and ``prefetch``, the next frame's cameras are
        shared out (:class:`_FrameWork`): ``threads // 2`` helper threads start on them while the
        caller tracks the current frame (with 2 threads, the tracking's own workers and one
        helper: never more than one thread over the cores), and the caller, back for the next
        frame, takes the cameras still left, side by side with the helpers; whoever finishes the
        last camera builds the hull while the others take the following frame's cameras (its
        crossings on all ``threads`` when the caller waits for the frame and no camera is left,
        else on one: ``HullConfig.threads`` is the scheduler's). The run's first frame is the
        exception: the next frame is read only once the caller is back from it (its tracking is
        the tracker's global search). Without ``prefetch`` a frame's cameras go to ``threads``
        workers. At most the frame asked for and the next are open: memory stays flat, and a
        frame's pose follows its last image by at most about two frame periods. The
        observations are the same for any thread count.
        """
        n = self.sequence.n_frames
        stop = n if stop is None else min(stop, n)
        if not 0 <= start < stop:
            raise InputDataError(f"frames {start}:{stop} are outside the sequence's 0:{n}")

        import cv2

        def emit(i, item):
            obs, seconds, problems, stages = item
            for problem in problems:
                self.problems.append(problem)
                warnings.warn(problem, RuntimeWarning, stacklevel=3)
            return (i, obs, seconds, stages) if with_stages else (i, obs, seconds)

        cv_threads, switch = cv2.getNumThreads(), sys.getswitchinterval()
        cv2.setNumThreads(1)
        try:
            if self.threads == 1:
                for i in range(start, stop):
                    yield emit(i, self.observe_index(i, with_stages=True))
                return
            # A shorter GIL switch interval: the threads hand the GIL back and forth around every
            # OpenCV and core call, and at Python's 5 ms a hand-over can leave a core idle.
            sys.setswitchinterval(_SWITCH_INTERVAL)
            yield from (self._shared(start, stop, emit) if prefetch else self._pooled(start, stop, emit))
        finally:
            cv2.setNumThreads(cv_threads)
            sys.setswitchinterval(switch)

    def _pooled(self, start: int, stop: int, emit):
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(max_workers=self.threads, thread_name_prefix="hybridtrack-camera") as cameras:
            for i in range(start, stop):
                yield emit(i, self.observe_index(i, cameras, with_stages=True))

    def _shared(self, start: int, stop: int, emit):
        from concurrent.futures import ThreadPoolExecutor

        helpers = max(1, self.threads // 2)   # beside the tracking's own threads workers
        work = _FrameWork(self, start, stop)
        with ThreadPoolExecutor(max_workers=helpers, thread_name_prefix="hybridtrack-camera") as pool:
            running = [pool.submit(work.help) for _ in range(helpers)]
            try:
                for i in range(start, stop):
                    item = work.finish(i)            # the caller joins in, then takes the frame
                    yield emit(i, item)
            finally:
                work.close()
                for r in running:
                    r.result()                       # the helpers' errors are the caller's


class _FrameWork:
    """The frames' front end shared between threads: :meth:`help` (a helper, ahead of time) and
    :meth:`finish` (the caller, when it needs frame ``i``) take cameras one at a time, the
    earliest frame's first, from a window of at most two frames: the one the caller has asked
    for and the next (the run's first frame alone, until the caller comes back from its tracking,
    the tracker's global search). Whichever thread finishes a frame's last camera builds its hull,
    while the other threads go on with the next frame's cameras (no core idles through the hull's
    serial step); :meth:`finish` returns ``(Observation, seconds, problems, stages)``. The cameras'
    results are kept in the rig's order, so the observation does not depend on who did what."""

    def __init__(self, front_end: FrontEnd, start: int, stop: int) -> None:
        import threading

        self.fe, self.start, self.stop = front_end, start, stop
        self.names = front_end.sequence.camera_names
        self.frames: dict[int, dict] = {}    # the open frames: results, taken, finished, t0, item
        self.cond = threading.Condition()
        self.error: BaseException | None = None
        self.closed = False
        self.asked = start        # the frame the caller has asked for (or tracks)
        self.limit = start        # the last frame anybody may work on
        self.waiting = False      # the caller is in finish(): no tracking runs beside a hull

    def _frame(self, j: int) -> dict:
        f = self.frames.get(j)
        if f is None:
            f = self.frames[j] = {"results": [None] * len(self.names), "taken": 0, "finished": 0,
                                  "t0": time.perf_counter(), "item": None}
        return f

    def _pick(self):
        """The next camera ``(frame, k)`` anybody may take, or None (under the lock)."""
        for j in range(self.asked, min(self.limit, self.stop - 1) + 1):
            f = self._frame(j)
            if f["taken"] < len(self.names):
                f["taken"] += 1
                return j, f["taken"] - 1
        return None

    def _camera(self, j: int, k: int) -> None:
        """Camera ``k`` of frame ``j`` (outside the lock), and frame ``j``'s hull when it was the
        last; any error goes to the caller."""
        try:
            result = self.fe._camera(j, self.names[k])
        except BaseException as exc:
            with self.cond:
                self.error = exc
                self.cond.notify_all()
            return
        with self.cond:
            f = self.frames[j]
            f["results"][k] = result
            f["finished"] += 1
            if f["finished"] < len(self.names):
                return
            # The hull's crossings take all the threads only when the caller waits for this
            # frame and no camera is left for the others; else one (the others read on).
            idle = self.waiting and self.asked == j and not any(
                self.frames.get(x, {"taken": 0})["taken"] < len(self.names)
                for x in range(j + 1, min(self.limit, self.stop - 1) + 1))
            threads = self.fe.threads if idle else 1
        try:
            obs, problems, stages = self.fe._hull(j, f["results"], threads)
            item = (obs, time.perf_counter() - f["t0"], problems, stages)
        except BaseException as exc:
            item = None
            with self.cond:
                self.error = exc
        with self.cond:
            f["item"] = item
            self.cond.notify_all()

    def help(self) -> None:
        while True:
            with self.cond:
                while True:
                    if self.closed or self.error is not None:
                        return
                    job = self._pick()
                    if job is not None:
                        break
                    self.cond.wait()
            self._camera(*job)

    def finish(self, i: int):
        with self.cond:
            self.asked, self.waiting = i, True
            # Not during the run's first frame: its tracking is the tracker's global search (many
            # frame periods), and a frame read meanwhile would wait through it (README, "Speed").
            self.limit = i if i == self.start else i + 1
            self.cond.notify_all()
        try:
            while True:
                with self.cond:
                    while True:
                        if self.error is not None:
                            raise self.error
                        f = self.frames.get(i)
                        if f is not None and f["item"] is not None:
                            del self.frames[i]
                            self.asked = i + 1     # frame i is the caller's: nobody opens it again
                            return f["item"]
                        job = self._pick()
                        if job is not None:
                            break
                        self.cond.wait()
                self._camera(*job)
        finally:
            with self.cond:
                self.waiting = False

    def close(self) -> None:
        with self.cond:
            self.closed = True
            self.cond.notify_all()


#: The GIL's switch interval while the scheduler runs two or more threads (Python's is 5 ms).
_SWITCH_INTERVAL = 0.0005


#: The per-stage timings each frame records (``FrameResult.timings``), in ``--profile``'s order.
STAGES = ("read", "silhouettes", "hull", "front_end", "tracking", "latency")
#: Stages only some runs have (``mask_refine``: the tracker's refinement to the masks, wall seconds).
OPTIONAL_STAGES = ("mask_refine",)


def _jsonable(v):
    if is_dataclass(v):
        return {k: _jsonable(x) for k, x in asdict(v).items()}
    if isinstance(v, dict):
        return {k: _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    if isinstance(v, float) and not np.isfinite(v):
        return None if np.isnan(v) else ("inf" if v > 0 else "-inf")
    return v


def frame_from_json(row: dict) -> FrameResult:
    """A :class:`FrameResult` from its ``frames.jsonl`` line (NaN was written as null)."""
    def num(v):
        return float("nan") if v is None else float(v)

    return FrameResult(frame=int(row["frame"]), pose=np.array(row["pose"], dtype=np.float64),
                       joints=np.array(row["joints"], dtype=np.float64), distance=num(row["distance"]),
                       seconds=num(row["seconds"]), n_points=int(row["n_points"]), ess=num(row["ess"]),
                       reinitialised=bool(row.get("reinitialised", False)), lost=bool(row.get("lost", False)),
                       timings=dict(row.get("timings") or {}))


class TrackWriter:
    """Writes a run's outputs into ``out_dir`` as frames finish. ``kept``: the lines of an
    interrupted run's ``frames.jsonl`` that a resumed run keeps (the file is rewritten with them,
    then appended to).

    ``frames.jsonl`` holds the filter's own estimates, frame by frame (what a resume restarts
    from); ``track.npz``, ``track.bvh`` and the metrics hold them smoothed by the tracker config's
    fixed-lag smoother (:func:`hybridtrack.smoothing.smooth_results`: each frame from its ``lag``
    later frames, the numbers the smoother gives as the frames come) and then filtered by
    ``post_filter`` (a :mod:`hybridtrack.smoothing` filter config), the filter's own kept as
    ``pose_raw`` and ``joints_raw`` when either changed them."""

    def __init__(self, out_dir, tracker, extra_config: dict | None = None, kept: list[str] = (), post_filter=None):
        self.out = Path(out_dir)
        self.post_filter = post_filter if post_filter is not None else NoFilter()
        #: The results as written to track.npz (smoothed and filtered), once :meth:`close` ran.
        self.final_results: list[FrameResult] | None = None
        #: ``frame -> FrameMasks | None``: the smoothed track refined to these masks before it is
        #: written (:func:`refine_written`; :func:`track` sets it when the tracker refines to masks).
        self.masks_for = None
        self.out.mkdir(parents=True, exist_ok=True)
        self.tracker = tracker
        self.extra = extra_config or {}
        self.started = time.time()
        self.loop_started: float | None = None   # perf_counter when the first frame began
        self.loop_seconds = 0.0
        self.session_frames = 0
        self._jsonl = open(self.out / "frames.jsonl", "w")
        for line in kept:
            self._jsonl.write(line.rstrip("\n") + "\n")
        self._jsonl.flush()

    def write(self, r) -> None:
        self._jsonl.write(json.dumps(_jsonable(r.to_json())) + "\n")
        self._jsonl.flush()

    def close(self, results, sequence=None, complete: bool = True) -> dict:
        """Complete the outputs from ``results`` (the finished :class:`FrameResult` s) and
        return the summary written to ``summary.json``."""
        self._jsonl.close()
        tr = TrackResult(results)
        config = _jsonable(self.tracker.config.to_dict())
        # The particles actually used, not None for "the method's default".
        config["filter"]["n_particles"] = int(self.tracker.proposal.n_particles)
        summary = {
            "hybridtrack": __version__,
            "config": config,
            "body": self.tracker.body.to_dict(),
            "frames_done": len(results),
            "complete": bool(complete),
            **_jsonable(self.extra),
        }
        fps = float(getattr(sequence, "fps", 60.0) or 60.0) if sequence is not None else 60.0
        if sequence is not None:
            summary["sequence"] = str(Path(getattr(sequence, "folder", "")).resolve())
            summary["frames_total"] = int(sequence.n_frames)
            summary["fps"] = fps
        smoother = self.tracker.config.smoother
        summary["smoothing"] = {"lag": smoother.lag, "filter": self.post_filter.to_dict()}
        self.final_results = list(results)
        if len(results):
            raw = tr.to_arrays()
            frames = np.array([r.frame for r in results])
            if len(frames) > 1 and np.any(np.diff(frames) != 1):
                # Frames dropped (a live run): no smoothing across gaps, and the written track
                # is the filter's own (what the live stream's causal smoother did is its own).
                summary["smoothing"]["lag"] = None
                summary["smoothing"]["skipped"] = "the frames are not consecutive"
            else:
                self.final_results = smooth_results(results, smoother, fps, self.tracker.body, self.tracker.limits)
            if self.masks_for is not None:
                self.final_results, refined = refine_written(results, self.final_results, self.tracker, self.masks_for)
                if refined is not None:
                    summary["smoothing"]["mask_refined"] = refined
            arrays, summary["smoothing"]["filter"] = filter_track(TrackResult(self.final_results).to_arrays(),
                                                                  self.post_filter, fps, self.tracker.body)
            if arrays.pop("pose_unfiltered", None) is not None:
                arrays.pop("joints_unfiltered", None)
                self.final_results = [dataclasses.replace(r, pose=p, joints=j) for r, p, j in
                                      zip(self.final_results, arrays["pose"], arrays["joints"])]
            if summary["smoothing"]["lag"] is not None or not isinstance(self.post_filter, NoFilter):
                arrays["pose_raw"], arrays["joints_raw"] = raw["pose"], raw["joints"]
            arrays["fps"] = np.array(fps)
            np.savez(self.out / "track.npz", **arrays)
            secs = tr.seconds
            front = np.array([r.timings.get("front_end", 0.0) for r in results])
            wall = self.loop_seconds
            n = max(self.session_frames, 0)
            summary["timing"] = {
                # The one frames/s of a run (README, "Speed"): frames tracked in this session over
                # the wall clock from the start of its first frame to the end of its last (the
                # first frame's global search included, the background model's learning not).
                # The progress bar and the final line show the same figure.
                "frames_per_second": float(n / wall) if n and wall > 0 else float("nan"),
                "seconds_per_frame": float(wall / n) if n else float("nan"),
                "wall_seconds": float(wall),
                "frames_this_session": int(n),
                "frames_per_second_wall": float(n / wall) if n and wall > 0 else float("nan"),  # older name
                # Per-frame work, front end + tracking of each frame: more than the wall time per
                # frame, since the next frame's front end runs while this one is tracked.
                "seconds_per_frame_mean": float(secs.mean()),
                "seconds_per_frame_median": float(np.median(secs)),
                "front_end_seconds_mean": float(front.mean()),
                "tracking_seconds_mean": float((secs - front).mean()),
                "first_frame_seconds": float(secs[0]),
                # Per stage, ms per frame (what `hybridtrack track --profile` prints): CPU time
                # of reading and of the silhouettes (summed over cameras) and of the hull; the
                # front end's and the tracking's wall clock; from a frame's last image to its pose.
                "stages_ms_mean": {k: float(1e3 * np.mean([r.timings[k] for r in results if k in r.timings]))
                                   for k in STAGES + OPTIONAL_STAGES if any(k in r.timings for r in results)},
            }
            summary["reinitialisations"] = int(arrays["reinitialised"].sum()) - 1
            try:
                from .mocap import write_bvh

                poses = arrays["pose"]
                ok = np.all(np.isfinite(poses), axis=1)
                if ok.any():
                    # Frames before the person first appeared hold the first estimate.
                    idx = np.maximum.accumulate(np.where(ok, np.arange(len(poses)), -1))
                    idx[idx < 0] = int(np.argmax(ok))
                    write_bvh(self.out / "track.bvh", poses[idx], self.tracker.body, fps)
            except ImportError:  # pragma: no cover - the BVH writer ships with the package
                pass
            gt = getattr(sequence, "ground_truth", None) if sequence is not None else None
            summary["motion"] = _motion(arrays, gt, fps)
            if gt is not None:
                gt_dict = {"joints": np.asarray(gt.joints), "frames": np.asarray(gt.frames)}
                if getattr(gt, "poses", None) is not None:
                    gt_dict["poses"] = np.asarray(gt.poses)
                summary["metrics"] = evaluate_track(arrays, gt_dict).to_dict()
                if "pose_raw" in arrays:
                    summary["metrics_raw"] = evaluate_track(raw, gt_dict).to_dict()
        (self.out / "summary.json").write_text(json.dumps(summary, indent=2))
        return summary


def _motion(arrays: dict, gt, fps: float) -> dict:
    """Jitter (and, against the ground truth where every frame has one, its jitter, the
    joint-velocity RMSE and the lag) of the written joints: :func:`hybridtrack.smoothing.motion_metrics`."""
    truth = None
    if gt is not None:
        lookup = {int(f): i for i, f in enumerate(np.asarray(gt.frames).astype(int))}
        frames = [int(f) for f in arrays["frames"]]
        if all(f in lookup for f in frames):
            truth = np.asarray(gt.joints)[[lookup[f] for f in frames]]
    return motion_metrics(arrays["joints"], fps, truth)


def track(sequence, tracker, out_dir=None, start: int = 0, stop: int | None = None,
          init_from_ground_truth: bool = False, progress: bool = False, front_end=None,
          resume: bool = False, run_info: dict | None = None, post_filter=None, masks=None):
    """Track ``sequence`` (a :class:`hybridtrack.sequence.Sequence`, or an iterable of
    ``(frame_index, Observation)`` or ``(frame_index, Observation, front_end_seconds)``) with
    ``tracker``; returns ``(TrackResult, summary)``, the summary ``None`` without ``out_dir``.

    With ``out_dir``, each frame is written as it finishes (``frames.jsonl``, then the filter's
    state in ``state.npz``, see :mod:`hybridtrack.checkpoint`) and the outputs are completed at
    the end, or on an interruption (``summary["complete"]`` says which). ``resume``: continue
    the interrupted run in ``out_dir`` after its last finished frame; the results are those of
    an uninterrupted run. ``run_info``: what else the summary records (model path, frame range).

    The results returned, and written to ``track.npz``, are smoothed by ``tracker.config.smoother``
    (a fixed-lag Kalman smoother, on by default, ``lag`` frames) and filtered by ``post_filter``
    (see :class:`TrackWriter`); ``frames.jsonl`` keeps the filter's own estimates.

    ``masks``: a function ``frame -> hybridtrack.mask_refine.FrameMasks | None`` for the
    tracker's refinement to the masks (``tracker.config.refine_masks``; e.g.
    :func:`hybridtrack.mask_refine.mask_source`); for a sequence it defaults to the front end's
    masks when the refinement is ``"on"``, or ``"auto"`` and the background was estimated.
    """
    from .checkpoint import load_checkpoint, restore_tracker, save_checkpoint

    is_sequence = hasattr(sequence, "read_frame")
    run_key = _run_key(tracker, start, stop, init_from_ground_truth, run_info)
    results: list[FrameResult] = []
    kept: list[str] = []
    first = start
    if resume and out_dir is not None and (Path(out_dir) / "frames.jsonl").exists():
        state = load_checkpoint(out_dir, run_key)
        lines = [l for l in (Path(out_dir) / "frames.jsonl").read_text().splitlines() if l.strip()]
        n_done = int(state["frames_done"])
        if len(lines) < n_done:
            raise InputDataError(f"{out_dir}: frames.jsonl has {len(lines)} frames, the checkpoint {n_done}; "
                                 "use --overwrite to start again")
        kept = lines[:n_done]          # a line after the checkpoint (killed in between) is done again
        results = [frame_from_json(json.loads(l)) for l in kept]
        restore_tracker(tracker, state)
        first = int(state["frame"]) + 1
    writer = TrackWriter(out_dir, tracker, extra_config=run_info, kept=kept,
                         post_filter=post_filter) if out_dir is not None else None
    if writer is not None and kept:
        writer.extra = {**(run_info or {}), "resumed_at_frame": first}
    complete = False
    truth = None
    summary = None
    try:
        if is_sequence:
            end = sequence.n_frames if stop is None else min(stop, sequence.n_frames)
            gt = sequence.ground_truth
            total = end - start
            if first < end:
                mode = tracker.config.refine_masks.mode
                # The sampled frames' choice by the masks (few cameras) needs them too.
                choice = tracker.config.mask_choice.wanted(len(sequence.rig))
                fe = front_end or FrontEnd(sequence, tracker.config.silhouettes, tracker.config.hull,
                                           keep_masks=mode != "off" or choice, threads=tracker.config.threads)
                if masks is None and fe.masks is not None and (
                        choice or mode == "on" or (mode == "auto" and fe.background_estimate is not None)):
                    from .mask_refine import mask_source

                    masks = mask_source(fe.masks, sequence.rig)
                items = fe.observations(first, end, with_stages=True)
            else:
                items = iter(())
        else:
            gt, items, total = None, iter(sequence), None
        bar = _Progress(total, enabled=progress, done=len(results))
        t0 = time.perf_counter()
        if writer:
            writer.loop_started = t0
        for frame, obs, front_seconds, stages in _with_front_time(items):
            if init_from_ground_truth and tracker.particles is None:
                truth = _truth_pose(gt, frame)
            t1 = time.perf_counter()
            frame_masks = masks(frame) if masks is not None and (tracker.config.refine_masks.mode != "off" or
                                                                  tracker.config.mask_choice.mode != "off") else None
            t_masks = time.perf_counter() - t1
            r = tracker.step(obs, frame, truth=truth, masks=frame_masks)
            t2 = time.perf_counter()
            if "mask_refine" in r.timings:
                r.timings["mask_refine"] += t_masks
            # Per stage: CPU seconds of reading, silhouettes (summed over cameras) and hull; the
            # tracking's wall clock; the latency from the frame's last image to its pose.
            r.timings.update({k: v for k, v in stages.items() if k != "images_read_at"})
            r.timings["tracking"] = t2 - t1
            if "images_read_at" in stages:
                r.timings["latency"] = t2 - stages["images_read_at"]
            r.timings["front_end"] = front_seconds
            r.seconds += front_seconds
            results.append(r)
            if writer:
                writer.write(r)
                save_checkpoint(out_dir, tracker, frame, len(results), run_key)
                writer.session_frames += 1
                writer.loop_seconds = time.perf_counter() - t0
            bar.update(r)
        bar.close()
        complete = True
    finally:
        if writer:
            writer.masks_for = masks if tracker.config.refine_masks.mode != "off" else None
            summary = writer.close(results, sequence if is_sequence else None, complete=complete)
    if writer:
        return TrackResult(writer.final_results), summary
    fps = float(getattr(sequence, "fps", 60.0) or 60.0) if is_sequence else 60.0
    frames = np.array([r.frame for r in results])
    if len(frames) > 1 and np.any(np.diff(frames) != 1):  # as TrackWriter.close: no smoothing across gaps
        return TrackResult(results), summary
    smoothed = smooth_results(results, tracker.config.smoother, fps, tracker.body, tracker.limits)
    if masks is not None and tracker.config.refine_masks.mode != "off":
        smoothed, _ = refine_written(results, smoothed, tracker, masks)
    return TrackResult(smoothed), summary


def refine_written(results, smoothed, tracker, masks_for):
    """The smoothed track ``smoothed`` (what track.npz holds) refined to the masks once more
    (:func:`hybridtrack.mask_refine.refine_track_to_masks`, the filter's own ``results`` as the
    alternative starts), when ``tracker.config.refine_masks`` refines and ``after_smoother`` is
    on: the fixed-lag smoother pulls the in-loop refined poses back towards each other (on the
    real take 0.006-0.012 of IoU, README "Real footage"). Returns ``(results, info | None)``."""
    from .body import forward_kinematics
    from .mask_refine import refine_track_to_masks

    c = tracker.config.refine_masks
    if c.mode == "off" or not c.after_smoother or not smoothed or len(smoothed) != len(results) or any(
            a.frame != b.frame for a, b in zip(results, smoothed)):
        return smoothed, None
    t0 = time.perf_counter()
    P = np.stack([r.pose for r in smoothed])
    raw = np.stack([r.pose for r in results])
    out, info = refine_track_to_masks(P, masks_for, [r.frame for r in smoothed], tracker.body, tracker.limits,
                                      dataclasses.replace(c, balance=c.after_smoother_balance),
                                      alternatives=[raw], threads=c.threads or tracker.config.threads)
    new = []
    for r, p, q in zip(smoothed, P, out):
        new.append(r if np.array_equal(p, q) else dataclasses.replace(r, pose=q, joints=forward_kinematics(q, tracker.body).joints))
    b, a = info["iou_before"], info["iou_after"]
    done = np.isfinite(a)
    return new, {"frames": int(done.sum()), "changed": info["changed"],
                 "mean_iou_before": float(np.mean(b[done])) if done.any() else None,
                 "mean_iou_after": float(np.mean(a[done])) if done.any() else None,
                 "seconds": time.perf_counter() - t0}


def _run_key(tracker, start, stop, init_from_ground_truth, run_info) -> dict:
    """What makes two runs the same run (a resume must match it); the thread count is left out,
    since results are identical for any number of threads."""
    config = _jsonable(tracker.config.to_dict())
    config.pop("threads", None)
    key = {"config": config, "body": tracker.body.to_dict(), "start": int(start),
           "stop": None if stop is None else int(stop), "init_from_ground_truth": bool(init_from_ground_truth)}
    if run_info and run_info.get("model") is not None:
        key["model"] = run_info["model"]
    return json.loads(json.dumps(key))


def _with_front_time(items):
    """Yield ``(frame, obs, seconds, stages)`` from ``(frame, obs)``, ``(frame, obs, seconds)``
    or ``(frame, obs, seconds, stages)``."""
    for item in items:
        if len(item) == 4:
            yield item
        elif len(item) == 3:
            yield (*item, {})
        else:
            yield item[0], item[1], 0.0, {}


def _truth_pose(gt, frame):
    if gt is None or getattr(gt, "poses", None) is None:
        raise InputDataError("--init-from-ground-truth needs ground_truth.npz with 'poses' (T, 25)")
    frames = list(np.asarray(gt.frames).astype(int))
    return np.asarray(gt.poses)[frames.index(int(frame)) if int(frame) in frames else 0]


class _Progress:
    """A one-line progress bar on stderr (when it is a terminal, or ``stream`` is given):
    frames done of the total, frames/s (the run's one definition: frames over the wall clock
    since the first frame began), the time left at that rate, and the frame's D (Eq. 30: the
    mean truncated squared distance, mm^2, of the hull points to the fitted model; lower fits
    better, 2500 is the truncation)."""

    def __init__(self, total, enabled: bool, done: int = 0, stream=None):
        self.total, self.n, self.done0, self.t0 = total, 0, done, time.perf_counter()
        self.stream = stream or sys.stderr
        self.enabled = enabled and (stream is not None or sys.stderr.isatty())

    def line(self, r: FrameResult) -> str:
        rate = self.n / max(time.perf_counter() - self.t0, 1e-9)
        done = self.done0 + self.n
        d = "D n/a" if not np.isfinite(r.distance) else f"D {r.distance:.0f} mm^2"
        if self.total:
            left = max(self.total - done, 0) / max(rate, 1e-9)
            filled = int(30 * done / self.total)
            bar = "#" * filled + "." * (30 - filled)
            return (f"[{bar}] {done}/{self.total} frames, {rate:.1f} frames/s, ETA {_clock(left)}, "
                    f"fit {d}  ")
        return f"{done} frames, {rate:.1f} frames/s, fit {d}  "

    def update(self, r: FrameResult) -> None:
        self.n += 1
        if self.enabled:
            self.stream.write("\r" + self.line(r))
            self.stream.flush()

    def close(self) -> None:
        if self.enabled and self.n:
            self.stream.write("\n")


def _clock(seconds: float) -> str:
    seconds = int(round(seconds))
    return f"{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}" if seconds >= 3600 else f"{seconds // 60}:{seconds % 60:02d}"


def draw_skeleton(image, pixels, color, thickness=2):
    import cv2

    idx = {n: i for i, n in enumerate(JOINT_NAMES)}
    for a, b in BONES:
        pa, pb = pixels[idx[a]], pixels[idx[b]]
        if np.all(np.isfinite(pa)) and np.all(np.isfinite(pb)):
            cv2.line(image, tuple(int(v) for v in pa), tuple(int(v) for v in pb), color, thickness, cv2.LINE_AA)
    for p in pixels:
        if np.all(np.isfinite(p)):
            cv2.circle(image, tuple(int(v) for v in p), 3, color, -1, cv2.LINE_AA)
    return image


#: Overlay colours (BGR) and the tile width overlays are drawn at.
ESTIMATE_BGR, TRUTH_BGR = (0, 200, 0), (0, 0, 255)
OVERLAY_TILE_WIDTH = 320


def _legend(width: int, height: int, with_truth: bool) -> np.ndarray:
    """A panel saying which colour is which."""
    import cv2

    panel = np.full((height, width, 3), 32, np.uint8)
    rows = [(ESTIMATE_BGR, "estimate (track)")] + ([(TRUTH_BGR, "ground truth")] if with_truth else [])
    scale = max(0.35, min(0.6, width / 600))
    for k, (color, text) in enumerate(rows):
        y = int(height * (k + 1) / (len(rows) + 1))
        cv2.line(panel, (10, y), (40, y), color, 3, cv2.LINE_AA)
        cv2.putText(panel, text, (48, y + 5), cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), 1, cv2.LINE_AA)
    return panel


def write_overlays(sequence, track: dict, out_dir, every: int = 10, gt=None) -> list[Path]:
    """The estimate (green) and the ground truth (red) drawn over every camera's image, tiled
    into one PNG per chosen frame, like the paper's Fig 5, with a legend (in the grid's spare
    cell, else in a strip below). Tiles are drawn at :data:`OVERLAY_TILE_WIDTH` pixels wide
    (7 cameras at 640 x 480: 1280 x 480, 0.8 MB), not at full size (3.6 MB)."""
    import cv2

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    frames = np.asarray(track["frames"]).astype(int)
    gt_lookup = {}
    if gt is not None:
        gt_lookup = {int(f): k for k, f in enumerate(np.asarray(gt.frames).astype(int))}
    written = []
    for k in range(0, len(frames), max(1, every)):
        f = int(frames[k])
        if not np.all(np.isfinite(track["joints"][k])):
            continue   # no estimate in this frame (nobody seen yet)
        frame = sequence.read_frame(f, on_error="skip")
        tiles = []
        for name, img in frame.images.items():
            cam = sequence.rig[name]
            h0, w0 = img.shape[:2]
            s = min(1.0, OVERLAY_TILE_WIDTH / w0)
            canvas = cv2.resize(img, (max(1, round(w0 * s)), max(1, round(h0 * s))), interpolation=cv2.INTER_AREA)
            if canvas.ndim == 2:
                canvas = cv2.cvtColor(canvas, cv2.COLOR_GRAY2BGR)
            if f in gt_lookup:
                draw_skeleton(canvas, cam.project(np.asarray(gt.joints)[gt_lookup[f]]) * s, TRUTH_BGR)
            draw_skeleton(canvas, cam.project(track["joints"][k]) * s, ESTIMATE_BGR)
            cv2.putText(canvas, f"{name} frame {f}", (6, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1,
                        cv2.LINE_AA)
            tiles.append(canvas)
        if not tiles:
            continue
        cols = min(4, len(tiles))
        rows = (len(tiles) + cols - 1) // cols
        h, w = tiles[0].shape[:2]
        legend_in_grid = rows * cols > len(tiles)
        grid = np.zeros((h * rows + (0 if legend_in_grid else 40), w * cols, 3), np.uint8)
        for i, t in enumerate(tiles):
            r, c = divmod(i, cols)
            grid[r * h:(r + 1) * h, c * w:(c + 1) * w] = cv2.resize(t, (w, h))
        with_truth = f in gt_lookup
        if legend_in_grid:   # the spare cells hold the legend instead of staying black
            r, c = divmod(len(tiles), cols)
            grid[r * h:(r + 1) * h, c * w:] = _legend(w * (cols - c), h, with_truth)
        else:
            grid[h * rows:] = _legend(w * cols, 40, with_truth)
        path = out / f"{f:06d}.png"
        cv2.imwrite(str(path), grid)
        written.append(path)
    return written


__all__ = ["FrontEnd", "TrackWriter", "track", "write_overlays", "draw_skeleton", "BONES"]
