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

#: Bones drawn in overlays, as pairs of joint names.
BONES = (("pelvis", "thorax"), ("thorax", "head"), ("r_shoulder", "r_elbow"), ("r_elbow", "r_wrist"),
         ("l_shoulder", "l_elbow"), ("l_elbow", "l_wrist"), ("r_hip", "r_knee"), ("r_knee", "r_ankle"),
         ("l_hip", "l_knee"), ("l_knee", "l_ankle"), ("r_shoulder", "l_shoulder"), ("r_hip", "l_hip"),
         ("thorax", "r_shoulder"), ("thorax", "l_shoulder"), ("pelvis", "r_hip"), ("pelvis", "l_hip"))


class FrontEnd:
    """Silhouettes and visual hull for each frame of a :class:`hybridtrack.sequence.Sequence`."""

    def __init__(self, sequence, silhouettes=None, hull=None):
        from .hull import HullConfig
        from .silhouettes import BackgroundModel, SilhouetteConfig

        self.sequence = sequence
        self.silhouette_config = silhouettes or SilhouetteConfig()
        self.hull_config = hull or HullConfig()
        self.background = None
        self.problems: list[str] = []
        if not getattr(sequence, "has_masks", False):
            backgrounds = {name: sequence.background(name) for name in sequence.camera_names}
            self.background = BackgroundModel.fit(sequence.camera_names, backgrounds, self.silhouette_config)

    def observe(self, frame):
        """``(Observation, seconds)`` for one :class:`hybridtrack.sequence.Frame`."""
        from .hull import visual_hull

        t0 = time.perf_counter()
        masks = frame.masks if frame.masks else self.background.segment(frame.images)
        hull = visual_hull(masks, self.sequence.rig, self.hull_config)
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
        from .hull import visual_hull

        t0 = time.perf_counter()
        names = self.sequence.camera_names
        results = list(pool.map(lambda n: self._camera(i, n), names)) if pool else [self._camera(i, n) for n in names]
        masks = {n: m for n, m, _ in results if m is not None}
        problems = [p for _, _, p in results if p is not None]
        if len(masks) < 2:
            problems.append(f"frame {i}: fewer than two cameras usable; no hull points")
            return Observation(np.zeros((0, 3)), np.zeros((0, 3))), time.perf_counter() - t0, problems
        hull = visual_hull(masks, self.sequence.rig, self.hull_config)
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


class TrackWriter:
    """Writes a run's outputs into ``out_dir`` as frames finish."""

    def __init__(self, out_dir, tracker, extra_config: dict | None = None):
        self.out = Path(out_dir)
        self.out.mkdir(parents=True, exist_ok=True)
        self.tracker = tracker
        self.extra = extra_config or {}
        self.started = time.time()
        self._jsonl = open(self.out / "frames.jsonl", "w")

    def write(self, r) -> None:
        self._jsonl.write(json.dumps(_jsonable(r.to_json())) + "\n")
        self._jsonl.flush()

    def close(self, results, sequence=None, complete: bool = True) -> dict:
        """Complete the outputs from ``results`` (the finished :class:`FrameResult` s) and
        return the summary written to ``summary.json``."""
        self._jsonl.close()
        tr = TrackResult(results)
        summary = {
            "hybridtrack": __version__,
            "config": _jsonable(self.tracker.config.to_dict()),
            "body": self.tracker.body.to_dict(),
            "frames_done": len(results),
            "complete": bool(complete),
            **_jsonable(self.extra),
        }
        if sequence is not None:
            summary["sequence"] = str(Path(getattr(sequence, "folder", "")).resolve())
            summary["frames_total"] = int(sequence.n_frames)
        if len(results):
            arrays = tr.to_arrays()
            np.savez(self.out / "track.npz", **arrays)
            secs = tr.seconds
            front = np.array([r.timings.get("front_end", 0.0) for r in results])
            summary["timing"] = {
                "seconds_per_frame_mean": float(secs.mean()),
                "seconds_per_frame_median": float(np.median(secs)),
                "front_end_seconds_mean": float(front.mean()),
                "tracking_seconds_mean": float((secs - front).mean()),
                "frames_per_second": float(1.0 / max(secs.mean(), 1e-12)),
                "first_frame_seconds": float(secs[0]),
                # Wall clock of the whole run, first (initialisation) frame included; with the
                # front end prefetching, this is less than the sum of the per-frame times.
                "wall_seconds": float(time.time() - self.started),
                "frames_per_second_wall": float(len(results) / max(time.time() - self.started, 1e-12)),
            }
            summary["reinitialisations"] = int(arrays["reinitialised"].sum()) - 1
            fps = float(getattr(sequence, "fps", 60.0) or 60.0) if sequence is not None else 60.0
            try:
                from .mocap import write_bvh

                poses = tr.poses
                ok = np.all(np.isfinite(poses), axis=1)
                if ok.any():
                    # Frames before the person first appeared hold the first estimate.
                    idx = np.maximum.accumulate(np.where(ok, np.arange(len(poses)), -1))
                    idx[idx < 0] = int(np.argmax(ok))
                    write_bvh(self.out / "track.bvh", poses[idx], self.tracker.body, fps)
            except ImportError:  # pragma: no cover - the BVH writer ships with the package
                pass
            gt = getattr(sequence, "ground_truth", None) if sequence is not None else None
            if gt is not None:
                gt_dict = {"joints": np.asarray(gt.joints), "frames": np.asarray(gt.frames)}
                if getattr(gt, "poses", None) is not None:
                    gt_dict["poses"] = np.asarray(gt.poses)
                summary["metrics"] = evaluate_track(arrays, gt_dict).to_dict()
        (self.out / "summary.json").write_text(json.dumps(summary, indent=2))
        return summary


def track(sequence, tracker, out_dir=None, start: int = 0, stop: int | None = None,
          init_from_ground_truth: bool = False, progress: bool = False, front_end=None):
    """Track ``sequence`` (a :class:`hybridtrack.sequence.Sequence`, or an iterable of
    ``(frame_index, Observation)`` or ``(frame_index, Observation, front_end_seconds)``) with
    ``tracker``; returns ``(TrackResult, summary)``, the summary ``None`` without ``out_dir``.

    With ``out_dir``, each frame is written as it finishes (``frames.jsonl``) and the outputs
    are completed at the end, or on an interruption (``summary["complete"]`` says which)."""
    writer = TrackWriter(out_dir, tracker) if out_dir is not None else None
    results: list[FrameResult] = []
    complete = False
    truth = None
    summary = None
    is_sequence = hasattr(sequence, "read_frame")
    try:
        if is_sequence:
            fe = front_end or FrontEnd(sequence, tracker.config.silhouettes, tracker.config.hull)
            gt = sequence.ground_truth
            items = fe.observations(start, stop)
            total = min(stop or sequence.n_frames, sequence.n_frames) - start
        else:
            gt, items, total = None, iter(sequence), None
        bar = _Progress(total, enabled=progress)
        for frame, obs, front_seconds in _with_front_time(items):
            if init_from_ground_truth and tracker.particles is None:
                truth = _truth_pose(gt, frame)
            r = tracker.step(obs, frame, truth=truth)
            r.timings["front_end"] = front_seconds
            r.seconds += front_seconds
            results.append(r)
            if writer:
                writer.write(r)
            bar.update(r)
        bar.close()
        complete = True
    finally:
        if writer:
            summary = writer.close(results, sequence if is_sequence else None, complete=complete)
    return TrackResult(results), summary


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
    """A one-line progress bar on stderr when it is a terminal."""

    def __init__(self, total, enabled: bool):
        self.total, self.n, self.t0 = total, 0, time.perf_counter()
        self.enabled = enabled and sys.stderr.isatty()

    def update(self, r: FrameResult) -> None:
        self.n += 1
        if not self.enabled:
            return
        rate = self.n / max(time.perf_counter() - self.t0, 1e-9)
        if self.total:
            done = int(30 * self.n / self.total)
            bar = "#" * done + "." * (30 - done)
            sys.stderr.write(f"\r[{bar}] {self.n}/{self.total} frames, {rate:.1f} fps, D={r.distance:.1f}  ")
        else:
            sys.stderr.write(f"\r{self.n} frames, {rate:.1f} fps, D={r.distance:.1f}  ")
        sys.stderr.flush()

    def close(self) -> None:
        if self.enabled:
            sys.stderr.write("\n")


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


def write_overlays(sequence, track: dict, out_dir, every: int = 10, gt=None) -> list[Path]:
    """The estimate (green) and the ground truth (red) drawn over every camera's image, tiled
    into one PNG per chosen frame, like the paper's Fig 5."""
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
        frame = sequence.read_frame(f, on_error="skip")
        tiles = []
        for name, img in frame.images.items():
            cam = sequence.rig[name]
            canvas = img.copy()
            if f in gt_lookup:
                draw_skeleton(canvas, cam.project(np.asarray(gt.joints)[gt_lookup[f]]), (0, 0, 255))
            draw_skeleton(canvas, cam.project(track["joints"][k]), (0, 200, 0))
            cv2.putText(canvas, f"{name} frame {f}", (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1)
            tiles.append(canvas)
        if not tiles:
            continue
        cols = min(4, len(tiles))
        h, w = tiles[0].shape[:2]
        grid = np.zeros((h * ((len(tiles) + cols - 1) // cols), w * cols, 3), np.uint8)
        for i, t in enumerate(tiles):
            r, c = divmod(i, cols)
            grid[r * h:(r + 1) * h, c * w:(c + 1) * w] = cv2.resize(t, (w, h))
        path = out / f"{f:06d}.png"
        cv2.imwrite(str(path), grid)
        written.append(path)
    return written


__all__ = ["FrontEnd", "TrackWriter", "track", "write_overlays", "draw_skeleton", "BONES"]
