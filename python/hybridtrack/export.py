"""A run's joints in the formats biomechanics tools read: TRC, C3D, CSV, and BVH.

:func:`read_track` reads a track folder (``OUT/track.npz``, or ``OUT/frames.jsonl`` of an
interrupted run) into a :class:`TrackData`; :func:`export_track` writes one format of it.

What each format holds, and in which frame (the project's world is right-handed, millimetres,
z up; see the README's Conventions):

* **TRC** (:func:`write_trc`), as OpenSim's ``TRCFileAdapter`` and Pose2Sim read it: the
  ``PathFileType 4 (X/Y/Z)`` line, the ``DataRate CameraRate NumFrames NumMarkers Units
  OrigDataRate OrigDataStartFrame OrigNumFrames`` header, one marker per joint named as
  :data:`~hybridtrack.body.JOINT_NAMES`, tab-separated, ``Frame#`` from 1 and ``Time`` in seconds.
  **Y up**: OpenSim's ground frame and its musculoskeletal models are Y up (and Pose2Sim turns
  its own z-up triangulations to Y up before writing TRC), so a z-up TRC would lay the person on
  their back in OpenSim's viewer and its inverse kinematics. The world is turned by the proper
  rotation ``(x, y, z) -> (x, z, -y)`` (the BVH writer's, :data:`~hybridtrack.mocap.bvh.Y_UP_TO_Z_UP`
  transposed), which keeps handedness. Millimetres by default (OpenSim scales by the ``Units``
  field); ``units="m"`` for tools that assume metres. A joint not known in a frame is ``NaN``.
* **C3D** (:func:`write_c3d`), through the ``c3d`` package (pure Python, depends only on NumPy):
  3-D points labelled with the joint names, ``POINT:UNITS = mm``, ``POINT:RATE`` the frame rate,
  float storage (no quantisation), a joint not known in a frame marked invalid (residual -1, the
  C3D convention). **Z up**, the project's world as it is: C3D stores lab coordinates and its
  readers (Visual3D, Mokka, ezc3d, c3d) take the lab's axes from the file; gait labs use z up.
* **CSV** (:func:`write_csv`): a header row ``frame,time_s,pelvis_x_mm,pelvis_y_mm,...``, then
  one row per frame; world millimetres, **z up**; a joint not known in a frame is empty.
* **BVH** (:func:`write_bvh` of :mod:`hybridtrack.mocap`): the body model's joint angles, metres,
  Y up (what Blender's importer expects), as ``track`` writes it.

Why ``c3d`` and not ``ezc3d``: both install from PyPI wheels on Python 3.11 here, and both write
and read what we need. ``c3d`` is one pure-Python wheel of 31 kB that needs only NumPy, so it
installs wherever hybridtrack does (any OS, any Python >= 3.10, no compiler, no platform wheel
to wait for); ``ezc3d`` is a compiled C++ extension of 1.2 MB whose wheels exist for fewer
platforms. Points and labels, units and rate are all this export needs of the format.
"""

from __future__ import annotations

import json
import math
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .body import DOF_NAMES, JOINT_NAMES, N_DOF, BodyDimensions
from .errors import HybridTrackError, InputDataError, ModelFileError

#: The formats :func:`export_track` writes, and each one's file suffix.
FORMATS = {"trc": ".trc", "c3d": ".c3d", "csv": ".csv", "bvh": ".bvh"}

#: World (z up) -> TRC frame (Y up): ``(x, y, z) -> (x, z, -y)``, a proper rotation (Rx(-90 deg)).
Z_UP_TO_Y_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])

_MM_PER = {"mm": 1.0, "m": 1000.0}


@dataclass(frozen=True, eq=False)
class TrackData:
    """What the exports need of a run.

    ``joints (T, 15, 3)`` world mm, z up (NaN where a frame has no estimate); ``frames (T,)`` the
    sequence frame index of each row; ``fps`` the sequence's frame rate; ``poses (T, 25)`` the
    model's joint angles when known; ``body`` the body dimensions the run used, when known.
    """

    joints: np.ndarray
    frames: np.ndarray
    fps: float
    poses: np.ndarray | None = None
    body: BodyDimensions | None = None
    joint_names: tuple[str, ...] = JOINT_NAMES

    def __post_init__(self) -> None:
        joints = np.asarray(self.joints, dtype=np.float64)
        if joints.ndim != 3 or joints.shape[1:] != (len(self.joint_names), 3) or joints.shape[0] == 0:
            raise InputDataError(f"joints must be (T, {len(self.joint_names)}, 3) with T >= 1, got {joints.shape}")
        if np.any(np.isinf(joints)) or np.nanmax(np.abs(joints), initial=0.0) > 1e9:
            raise InputDataError("joints contain infinite values or values over 1e9 mm")
        frames = np.asarray(self.frames)
        if frames.shape != (joints.shape[0],) or frames.dtype.kind not in "iu":
            raise InputDataError(f"frames must be ({joints.shape[0]},) whole numbers, got {frames.shape} {frames.dtype}")
        if np.any(frames < 0) or np.any(np.diff(frames) <= 0):
            raise InputDataError("frames must be increasing frame indices >= 0")
        fps = float(self.fps)
        if not (math.isfinite(fps) and fps > 0):
            raise InputDataError(f"fps must be a positive number, got {self.fps}")
        object.__setattr__(self, "joints", joints)
        object.__setattr__(self, "frames", frames.astype(np.int64))
        object.__setattr__(self, "fps", fps)
        if self.poses is not None:
            poses = np.asarray(self.poses, dtype=np.float64)
            if poses.shape != (joints.shape[0], N_DOF) or np.any(np.isinf(poses)) or np.nanmax(np.abs(poses), initial=0.0) > 1e9:
                raise InputDataError(f"poses must be ({joints.shape[0]}, {N_DOF}) without infinities, got {poses.shape}")
            object.__setattr__(self, "poses", poses)

    @property
    def n_frames(self) -> int:
        return int(self.joints.shape[0])

    @property
    def times(self) -> np.ndarray:
        """``(T,)`` seconds from the sequence's frame 0."""
        return self.frames / self.fps


# --- reading a track folder ---------------------------------------------------------------------

def _load_npz(path: Path) -> dict:
    """The arrays of ``path``, which must be a real ``.npz`` (never unpickled)."""
    try:
        with open(path, "rb") as fh:
            magic = fh.read(4)
    except OSError as exc:
        raise InputDataError(f"{path}: cannot read ({exc})") from None
    if magic != b"PK\x03\x04":
        raise InputDataError(f"{path}: not an .npz archive (it does not start like a zip file)")
    try:
        # np.load on a path leaves the file open when the archive is damaged: own the handle.
        with open(path, "rb") as fh, np.load(fh, allow_pickle=False) as f:
            return {k: f[k] for k in f.files}
    except ValueError as exc:
        if "pickle" in str(exc):
            raise InputDataError(f"{path}: holds Python objects; a track holds numeric arrays only") from None
        raise InputDataError(f"{path}: corrupt .npz ({exc})") from None
    except Exception as exc:  # OSError, EOFError, BadZipFile, zlib.error: a damaged archive
        raise InputDataError(f"{path}: corrupt .npz ({type(exc).__name__}: {exc})") from None


def _rows_from_jsonl(path: Path) -> dict:
    try:
        text = path.read_bytes().decode("utf-8")
    except OSError as exc:
        raise InputDataError(f"{path}: cannot read ({exc})") from None
    except UnicodeDecodeError:
        raise InputDataError(f"{path}: not UTF-8 text; frames.jsonl is one JSON object per line") from None
    rows = []
    lines = text.splitlines()

    def num(v):
        return np.nan if v is None else float(v)

    for n, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
            rows.append((int(row["frame"]), np.asarray(row["joints"], dtype=np.float64),
                         np.asarray(row["pose"], dtype=np.float64), num(row.get("distance")), num(row.get("seconds"))))
        except (ValueError, KeyError, TypeError, OverflowError) as exc:
            if n == len(lines):  # the last line of an interrupted run may be cut short
                break
            raise InputDataError(f"{path}, line {n}: not a frame record ({type(exc).__name__}: {exc})") from None
    if not rows:
        raise InputDataError(f"{path}: no finished frame")
    try:
        return {"frames": np.array([r[0] for r in rows], dtype=np.int64), "joints": np.stack([r[1] for r in rows]),
                "pose": np.stack([r[2] for r in rows]), "distance": np.array([r[3] for r in rows]),
                "seconds": np.array([r[4] for r in rows]), "joint_names": np.array(JOINT_NAMES),
                "dof_names": np.array(DOF_NAMES)}
    except ValueError as exc:
        raise InputDataError(f"{path}: frame records of different shapes ({exc})") from None


def _fps_from_summary(out_dir: Path) -> tuple[float | None, BodyDimensions | None]:
    path = out_dir / "summary.json"
    if not path.is_file():
        return None, None
    try:
        summary = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise InputDataError(f"{path}: not readable JSON ({exc})") from None
    if not isinstance(summary, dict):
        raise InputDataError(f"{path}: not a run summary (a JSON object)")
    body = None
    if isinstance(summary.get("body"), dict):
        try:
            body = BodyDimensions.from_dict(summary["body"], source=str(path))
        except ModelFileError as exc:
            raise InputDataError(str(exc)) from None
    fps = summary.get("fps")
    if fps is None and summary.get("sequence"):
        gt = Path(str(summary["sequence"])) / "ground_truth.npz"
        if gt.is_file():
            try:
                fps = float(_load_npz(gt).get("fps", np.nan))
            except (InputDataError, TypeError, ValueError):
                fps = None
    try:
        fps = None if fps is None else float(fps)
    except (TypeError, ValueError):
        raise InputDataError(f"{path}: fps {fps!r} is not a number") from None
    return (fps if fps is not None and math.isfinite(fps) and fps > 0 else None), body


def read_track_arrays(out_dir) -> tuple[dict, Path]:
    """The arrays of the run in ``out_dir`` (``track.npz``, else ``frames.jsonl``), checked:
    ``joints (T, 15, 3)`` numbers (NaN allowed, no infinities), ``frames (T,)`` increasing
    whole numbers, ``pose (T, 25)`` when present, the project's joint and DoF names. Returns
    the arrays and the file read. Raises :class:`InputDataError` naming the file."""
    out_dir = Path(out_dir)
    npz, jsonl = out_dir / "track.npz", out_dir / "frames.jsonl"
    if npz.is_file():
        data, source = _load_npz(npz), npz
    elif jsonl.is_file():
        data, source = _rows_from_jsonl(jsonl), jsonl
    elif not out_dir.is_dir():
        raise InputDataError(f"{out_dir}: no such folder (the --out folder of 'hybridtrack track')")
    else:
        raise InputDataError(f"{out_dir}: no track.npz or frames.jsonl here; is this the --out folder of 'hybridtrack track'?")
    for key in ("joints", "frames"):
        if key not in data:
            raise InputDataError(f"{source}: no {key!r} array")
    if "joint_names" in data:
        names = tuple(str(n) for n in np.asarray(data["joint_names"]).reshape(-1))
        if names != JOINT_NAMES:
            raise InputDataError(f"{source}: joint_names {list(names)[:16]} are not the project's {list(JOINT_NAMES)}")
    if "dof_names" in data and "pose" in data:
        dofs = tuple(str(n) for n in np.asarray(data["dof_names"]).reshape(-1))
        if dofs != DOF_NAMES:
            raise InputDataError(f"{source}: dof_names are not the project's {N_DOF} DoF names")
    for key in ("joints", "frames", "pose", "distance", "seconds"):
        if key in data and np.asarray(data[key]).dtype.kind not in "iuf":
            raise InputDataError(f"{source}: {key} has dtype {np.asarray(data[key]).dtype}, expected numbers")
    frames = np.asarray(data["frames"])
    if frames.dtype.kind == "f":
        if not np.all(np.isfinite(frames)) or np.any(frames != np.round(frames)) or np.any(np.abs(frames) > 2**53):
            raise InputDataError(f"{source}: frames are not whole numbers")
        data["frames"] = frames.astype(np.int64)
    try:   # shapes, ranges and order, as TrackData checks them
        TrackData(joints=data["joints"], frames=data["frames"], fps=1.0, poses=data.get("pose"))
    except InputDataError as exc:
        raise InputDataError(f"{source}: {exc}") from None
    T = len(data["frames"])
    for key in ("distance", "seconds"):
        if key in data and np.asarray(data[key]).shape != (T,):
            raise InputDataError(f"{source}: {key} has shape {np.asarray(data[key]).shape}, expected ({T},)")
    return data, source


def read_track(out_dir, fps: float | None = None) -> TrackData:
    """Read the run in ``out_dir``: ``track.npz`` (or the ``frames.jsonl`` of an interrupted run).

    The frame rate is ``fps`` if given, else the run's own (``track.npz`` or ``summary.json``
    ``fps``, or the sequence's ``ground_truth.npz``); a run that records none needs ``fps``.
    Raises :class:`InputDataError` naming the file and what is wrong.
    """
    out_dir = Path(out_dir)
    data, source = read_track_arrays(out_dir)
    run_fps, body = _fps_from_summary(out_dir)
    if "fps" in data:
        try:
            run_fps = float(np.asarray(data["fps"]).reshape(-1)[0])
        except (TypeError, ValueError, IndexError):
            raise InputDataError(f"{source}: fps is not a number") from None
    rate = fps if fps is not None else run_fps
    if rate is None:
        raise InputDataError(f"{out_dir}: the run records no frame rate; give it (--fps)")
    try:
        return TrackData(joints=data["joints"], frames=data["frames"], fps=rate, poses=data.get("pose"), body=body)
    except InputDataError as exc:
        raise InputDataError(f"{source}: {exc}") from None


# --- writers ------------------------------------------------------------------------------------

def _check_units(units: str) -> float:
    try:
        return _MM_PER[units]
    except KeyError:
        raise InputDataError(f"units must be 'mm' or 'm', got {units!r}") from None


def _fmt(v: float) -> str:
    return "NaN" if not math.isfinite(v) else f"{v:.6f}"


def write_trc(path, track: TrackData, *, units: str = "mm") -> Path:
    """Write ``track``'s joints as an OpenSim / Pose2Sim TRC: Y up (see the module docstring),
    ``units`` ``"mm"`` (default) or ``"m"``. Returns the path."""
    path = Path(path)
    scale = 1.0 / _check_units(units)
    names = track.joint_names
    T, J = track.n_frames, len(names)
    xyz = track.joints @ Z_UP_TO_Y_UP.T * scale                      # (T, J, 3) TRC frame
    rate = f"{track.fps:g}"
    lines = [
        f"PathFileType\t4\t(X/Y/Z)\t{path.name}",
        "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames",
        f"{rate}\t{rate}\t{T}\t{J}\t{units}\t{rate}\t{int(track.frames[0]) + 1}\t{T}",
        "Frame#\tTime\t" + "\t\t\t".join(names) + "\t\t",
        "\t\t" + "\t".join(f"X{k}\tY{k}\tZ{k}" for k in range(1, J + 1)),
        "",
    ]
    for f, t, row in zip(track.frames, track.times, xyz.reshape(T, 3 * J)):
        lines.append(f"{int(f) + 1}\t{t:.6f}\t" + "\t".join(_fmt(v) for v in row))
    path.write_text("\n".join(lines) + "\n", encoding="ascii")
    return path


def read_trc(path) -> dict:
    """Read a TRC written by :func:`write_trc` (or any 4-column-header TRC) back: ``names``,
    ``fps``, ``units``, ``frames (T,)`` (0-based), ``joints (T, J, 3)`` in the project's world
    (mm, z up). Raises :class:`InputDataError` naming the file and line."""
    path = Path(path)
    try:
        lines = path.read_text(encoding="ascii").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise InputDataError(f"{path}: cannot read as TRC text ({exc})") from None
    if len(lines) < 5 or not lines[0].startswith("PathFileType"):
        raise InputDataError(f"{path}, line 1: not a TRC file (expected 'PathFileType')")
    keys, vals = lines[1].split("\t"), lines[2].split("\t")
    header = dict(zip(keys, vals))
    try:
        fps, n_frames, n_markers = float(header["DataRate"]), int(header["NumFrames"]), int(header["NumMarkers"])
        units = header["Units"]
    except (KeyError, ValueError) as exc:
        raise InputDataError(f"{path}, line 3: bad TRC header ({exc})") from None
    names = [n for n in lines[3].split("\t")[2:] if n]
    if len(names) != n_markers:
        raise InputDataError(f"{path}, line 4: {len(names)} marker names, the header says {n_markers}")
    rows = [l for l in lines[5:] if l.strip()]
    if len(rows) != n_frames:
        raise InputDataError(f"{path}: {len(rows)} frame lines, the header says {n_frames}")
    try:
        data = np.array([[float(v) for v in r.split("\t")] for r in rows], dtype=np.float64)
    except ValueError as exc:
        raise InputDataError(f"{path}: a frame line is not numbers ({exc})") from None
    if data.ndim != 2 or data.shape[1] != 2 + 3 * n_markers:
        raise InputDataError(f"{path}: frame lines must have {2 + 3 * n_markers} columns")
    if np.any(np.isinf(data)) or np.nanmax(np.abs(data), initial=0.0) > 1e12:
        raise InputDataError(f"{path}: values must be finite numbers (or NaN for a missing marker)")
    joints = data[:, 2:].reshape(n_frames, n_markers, 3) * _check_units(units) @ Z_UP_TO_Y_UP
    return {"names": names, "fps": fps, "units": units, "frames": data[:, 0].astype(np.int64) - 1,
            "times": data[:, 1], "joints": joints}


def _c3d_module():
    try:
        import c3d
    except ModuleNotFoundError:
        raise HybridTrackError("C3D export needs the 'c3d' package: pip install c3d") from None
    return c3d


def write_c3d(path, track: TrackData) -> Path:
    """Write ``track``'s joints as C3D points (labels = joint names, mm, z up, float storage;
    NaN joints invalid). Returns the path."""
    c3d = _c3d_module()
    path = Path(path)
    writer = c3d.Writer(point_rate=track.fps, analog_rate=0.0, point_scale=-1.0, point_units="mm  ")
    writer.set_point_labels(list(track.joint_names))
    writer.set_start_frame(int(track.frames[0]) + 1)
    no_analog = np.zeros((0, 0), dtype=np.float32)
    frames = []
    for joints in track.joints:
        pts = np.zeros((len(track.joint_names), 5), dtype=np.float32)
        known = np.all(np.isfinite(joints), axis=1)
        pts[:, :3] = np.where(known[:, None], joints, np.nan)   # the writer marks NaN invalid
        frames.append((pts, no_analog))
    writer.add_frames(frames)
    with open(path, "wb") as fh, warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)        # "No analog data found in file."
        writer.write(fh)
    return path


def read_c3d(path) -> dict:
    """Read a C3D's 3-D points back with the ``c3d`` package: ``names``, ``fps``, ``units``,
    ``first_frame`` (1-based, as C3D counts), ``joints (T, J, 3)`` (NaN where invalid)."""
    c3d = _c3d_module()
    path = Path(path)
    with open(path, "rb") as fh, warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)        # "No analog data found in file."
        reader = c3d.Reader(fh)
        names = [str(n).strip() for n in reader.point_labels]
        units = reader.get("POINT:UNITS").string_value.strip()
        pts = [p for _, p, _ in reader.read_frames()]
        out = {"names": names, "fps": float(reader.point_rate), "units": units, "first_frame": int(reader.first_frame)}
    arr = np.array(pts, dtype=np.float64)
    joints = arr[:, :, :3].copy()
    joints[arr[:, :, 3] < 0] = np.nan
    out["joints"] = joints
    return out


def write_csv(path, track: TrackData) -> Path:
    """Write ``track``'s joints as CSV: a header row, one row per frame, world mm, z up; a joint
    not known in a frame is left empty. Returns the path."""
    path = Path(path)
    head = ["frame", "time_s"] + [f"{n}_{a}_mm" for n in track.joint_names for a in "xyz"]
    lines = [",".join(head)]
    for f, t, row in zip(track.frames, track.times, track.joints.reshape(track.n_frames, -1)):
        lines.append(f"{int(f)},{t:.6f}," + ",".join("" if not math.isfinite(v) else f"{v:.6f}" for v in row))
    path.write_text("\n".join(lines) + "\n", encoding="ascii")
    return path


def write_track_bvh(path, track: TrackData) -> Path:
    """The body model's motion as BVH (metres, Y up), from ``track``'s poses and body. A frame
    without a pose holds the last known one (the first known before it), as ``track`` does."""
    from .mocap import write_bvh

    if track.poses is None:
        raise InputDataError("BVH export needs the run's poses (track.npz 'pose'); this track has joints only")
    ok = np.all(np.isfinite(track.poses), axis=1)
    if not ok.any():
        raise InputDataError("BVH export: no frame of this track has a pose")
    idx = np.maximum.accumulate(np.where(ok, np.arange(track.n_frames), -1))
    idx[idx < 0] = int(np.argmax(ok))
    path = Path(path)
    write_bvh(path, track.poses[idx], track.body, track.fps)
    return path


def export_track(track: TrackData, to: str, path, *, units: str = "mm") -> Path:
    """Write ``track`` as ``to`` (one of :data:`FORMATS`) to ``path``; ``units`` applies to TRC."""
    if to not in FORMATS:
        raise InputDataError(f"unknown export format {to!r}; choose from {', '.join(FORMATS)}")
    if to != "trc" and units != "mm":
        raise InputDataError(f"units={units!r} applies to TRC only ({to} is written in mm)")
    path = Path(path)
    if to == "trc":
        return write_trc(path, track, units=units)
    if to == "c3d":
        return write_c3d(path, track)
    if to == "csv":
        return write_csv(path, track)
    return write_track_bvh(path, track)


def export_run(out_dir, to: str, path=None, *, fps: float | None = None, units: str = "mm",
               post_filter=None) -> Path:
    """Read the run in ``out_dir`` and write it as ``to``: to ``path``, by default
    ``out_dir/track.<suffix>`` (``track.bvh`` already exists after a run: it is rewritten the
    same way). ``post_filter``: a :mod:`hybridtrack.smoothing` filter config applied to the run's
    poses first, as ``track --filter`` does (the joints then come from forward kinematics).
    Returns the path written."""
    if to not in FORMATS:
        raise InputDataError(f"unknown export format {to!r}; choose from {', '.join(FORMATS)}")
    track = read_track(out_dir, fps=fps)
    if post_filter is not None and post_filter.name != "none":
        from .smoothing import filter_track

        if track.poses is None:
            raise InputDataError(f"{out_dir}: a filter needs the run's poses (track.npz 'pose'); this run has joints only")
        arrays, _ = filter_track({"pose": track.poses, "joints": track.joints, "frames": track.frames}, post_filter,
                                 track.fps, track.body)
        track = TrackData(joints=arrays["joints"], frames=track.frames, fps=track.fps, poses=arrays["pose"], body=track.body)
    path = Path(out_dir) / f"track{FORMATS[to]}" if path is None else Path(path)
    if path.parent and not path.parent.is_dir():
        raise InputDataError(f"{path}: the folder {path.parent} does not exist")
    return export_track(track, to, path, units=units)


__all__ = ["FORMATS", "TrackData", "read_track", "read_track_arrays", "write_trc", "read_trc", "write_c3d", "read_c3d", "write_csv",
           "write_track_bvh", "export_track", "export_run", "Z_UP_TO_Y_UP"]
