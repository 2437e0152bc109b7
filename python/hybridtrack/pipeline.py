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
    """

    def __init__(self, sequence, silhouettes=None, hull=None, background: str = "auto", consistency=None,
                 keep_masks: bool = False, echo=None):
        from .background import background_for
        from .hull import HullConfig
        from .silhouettes import SilhouetteConfig

        self.sequence = sequence
        self.silhouette_config = silhouettes or SilhouetteConfig()
        self.hull_config = hull or HullConfig()
        self.background = None
        self.background_estimate = None
        self.problems: list[str] = []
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
        """Read and segment one camera's frame ``i``: ``(name, mask or None, problem or None)``."""
        try:
            image, mask = self.sequence.read_camera(i, name)
        except SequenceError as exc:
            return name, None, f"frame {i}: camera {name!r} dropped: {exc}"
        if mask is None:
            mask = self.background.segment_one(name, image)
        return name, mask, None

    def observe_index(self, i: int, pool=None):
        """``(Observation, seconds, problems)`` for frame ``i``, the cameras read and segmented
        on ``pool`` (OpenCV releases the GIL, so two cameras go at once on two cores)."""
        from .occlusion import occlusion_aware_hull

        t0 = time.perf_counter()
        names = self.sequence.camera_names
        results = list(pool.map(lambda n: self._camera(i, n), names)) if pool else [self._camera(i, n) for n in names]
        masks = {n: m for n, m, _ in results if m is not None}
        problems = [p for _, _, p in results if p is not None]
        if len(masks) < 2:
            problems.append(f"frame {i}: fewer than two cameras usable; no hull points")
            return Observation(np.zeros((0, 3)), np.zeros((0, 3))), time.perf_counter() - t0, problems
        masks = self._finish(i, masks)
        hull = occlusion_aware_hull(masks, self.sequence.rig, self.occluders, self.hull_config)
        return Observation(hull.points, hull.normals), time.perf_counter() - t0, problems

    def observations(self, start: int = 0, stop: int | None = None, prefetch: bool = True):
        """Yield ``(frame_index, Observation, seconds)``; a camera whose image is missing or
        unreadable in a frame is dropped from that frame with a warning, and tracking goes on.

        With ``prefetch`` the next frame is read and turned into hull points on a second thread
        while the caller tracks the current one (OpenCV and the Rust core release the GIL, so
        the two overlap on two cores). Only one frame is ever held ahead: memory stays flat.
        """
        n = self.sequence.n_frames
        stop = n if stop is None else min(stop, n)
        if not 0 <= start < stop:
            raise InputDataError(f"frames {start}:{stop} are outside the sequence's 0:{n}")

        from concurrent.futures import ThreadPoolExecutor

        def emit(i, item):
            obs, seconds, problems = item
            for problem in problems:
                self.problems.append(problem)
                warnings.warn(problem, RuntimeWarning, stacklevel=3)
            return i, obs, seconds

        with ThreadPoolExecutor(max_workers=2, thread_name_prefix="hybridtrack-camera") as cameras:
            if not prefetch:
                for i in range(start, stop):
                    yield emit(i, self.observe_index(i, cameras))
                return
            with ThreadPoolExecutor(max_workers=1, thread_name_prefix="hybridtrack-frontend") as ahead:
                pending = ahead.submit(self.observe_index, start, cameras)
                for i in range(start, stop):
                    item = pending.result()
                    if i + 1 < stop:
                        pending = ahead.submit(self.observe_index, i + 1, cameras)
                    yield emit(i, item)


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
          resume: bool = False, run_info: dict | None = None, post_filter=None):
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
                fe = front_end or FrontEnd(sequence, tracker.config.silhouettes, tracker.config.hull)
                items = fe.observations(first, end)
            else:
                items = iter(())
        else:
            gt, items, total = None, iter(sequence), None
        bar = _Progress(total, enabled=progress, done=len(results))
        t0 = time.perf_counter()
        if writer:
            writer.loop_started = t0
        for frame, obs, front_seconds in _with_front_time(items):
            if init_from_ground_truth and tracker.particles is None:
                truth = _truth_pose(gt, frame)
            r = tracker.step(obs, frame, truth=truth)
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
            summary = writer.close(results, sequence if is_sequence else None, complete=complete)
    if writer:
        return TrackResult(writer.final_results), summary
    fps = float(getattr(sequence, "fps", 60.0) or 60.0) if is_sequence else 60.0
    frames = np.array([r.frame for r in results])
    if len(frames) > 1 and np.any(np.diff(frames) != 1):  # as TrackWriter.close: no smoothing across gaps
        return TrackResult(results), summary
    return TrackResult(smooth_results(results, tracker.config.smoother, fps, tracker.body, tracker.limits)), summary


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
    """Yield ``(frame, obs, seconds)`` from ``(frame, obs)`` or ``(frame, obs, seconds)``."""
    for item in items:
        if len(item) == 3:
            yield item
        else:
            yield item[0], item[1], 0.0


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
