"""A rig's calibration checked against the person's silhouettes: epipolar tangency.

For two views ``i`` and ``j`` of one object, the two epipolar lines of view ``i`` tangent to
its outline carry, into view ``j``, the lines through ``j``'s epipole that must be tangent to
``j``'s outline too (the tangent points are images of the same *frontier points*; Sinha and
Pollefeys, "Camera network calibration from dynamic silhouettes", CVPR 2004). Under a true
calibration and exact silhouettes the distance between the carried line and ``j``'s own tangent
point is 0; a camera whose intrinsics or pose are off shows a larger error in every pair it is in.
Unlike a centroid, which moves with the viewpoint, it needs no feature matched across views: the
silhouettes the tracker uses are enough, so it works on any take.

:func:`outline_contours` takes masks to outlines; :func:`epipolar_tangency` gives the errors
per ordered pair; :func:`check_calibration` reports, per camera, the median error of its pairs
and the principal-point shift (px) that would lower it most (a camera with a wrong file, or a
video cut or scaled from the calibrated sensor window, stands out). The shift is a diagnostic,
fitted on some frames and judged on others; nothing here changes the rig unless the caller
applies :func:`shift_principal_point`.

:func:`front_end_fix` is what ``hybridtrack track --calibration-fix auto`` runs: the check on a
front end's silhouettes of a few frames, and :func:`stands_out`'s rule for when one camera's
correction is clear enough to apply (:class:`CalibrationFix`; a rig that agrees is returned as
the same object by :meth:`CalibrationFix.apply`).
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import cv2
import numpy as np

from .cameras import Rig
from .errors import InputDataError, SequenceError


def outline_contours(masks: dict, scale: float | dict = 1.0, min_area_px: float = 2000.0) -> dict:
    """``{(frame, camera): (n, 2)}`` outlines of the largest blob of each mask in ``masks``
    (``{frame: {camera: (h, w) mask}}``, non-zero = person) in full-resolution pixel coordinates
    when the masks are at ``scale`` of it (a number, or camera name -> number; pixel centres:
    ``u = (u' + 0.5) / scale - 0.5``); a blob under ``min_area_px`` full-resolution pixels, or an
    empty mask, gives no outline."""
    scales = scale if isinstance(scale, dict) else None
    for v in (scales.values() if scales is not None else [scale]):
        if not (isinstance(v, (int, float)) and v > 0):
            raise InputDataError(f"outline_contours: scale must be > 0, got {v!r}")
    out = {}
    for f, views in masks.items():
        for name, m in views.items():
            scale = scales.get(name, 1.0) if scales is not None else scale
            m8 = (np.asarray(m) > 0).astype(np.uint8)
            if m8.ndim != 2:
                raise InputDataError(f"outline_contours: frame {f}, camera {name!r}: a mask must be 2-D, got {m8.shape}")
            k, lab, st, _ = cv2.connectedComponentsWithStats(m8)
            if k < 2:
                continue
            b = 1 + int(np.argmax(st[1:, cv2.CC_STAT_AREA]))
            if st[b, cv2.CC_STAT_AREA] < min_area_px * scale * scale:
                continue
            cs, _ = cv2.findContours((lab == b).astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
            out[(int(f), str(name))] = (max(cs, key=len).reshape(-1, 2).astype(float) + 0.5) / scale - 0.5
    return out


def _skew(t: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -t[2], t[1]], [t[2], 0.0, -t[0]], [-t[1], t[0], 0.0]])


def _angle(lines: np.ndarray) -> np.ndarray:
    """The direction angle of image lines ``(..., 3)`` (a, b, c: a u + b v + c = 0)."""
    return np.arctan2(-lines[..., 0], lines[..., 1])


def epipolar_tangency(rig: Rig, contours: dict, frames=None, camera: str | None = None) -> dict:
    """``{"i>j": [px, ...]}``: for each ordered pair of views and each frame both outline, the two
    epipolar lines of view ``i`` tangent to its outline, carried into view ``j`` (``x_j^T E x_i =
    0`` on undistorted normalised points), against view ``j``'s own tangent points: their distance
    in ``j``'s pixels (``fx`` of ``j`` times the normalised distance). ``frames``: the frames to
    use (default every frame in ``contours``); ``camera``: only the pairs it is in."""
    frames = sorted({f for f, _ in contours}) if frames is None else list(frames)
    return _tangency(rig, _normalised(rig, contours, set(frames), set(rig.names)), frames, camera)


def _normalised(rig: Rig, contours: dict, frames: set, names: set) -> dict:
    """``{(frame, camera): (n, 3)}`` undistorted homogeneous normalised outline points."""
    out = {}
    for (f, n), c in contours.items():
        if f in frames and n in names and n in rig.names:
            out[(f, n)] = np.c_[rig[n].pixels_to_normalized(c), np.ones(len(c))]
    return out


def _tangency(rig: Rig, normalised: dict, frames, camera: str | None) -> dict:
    out = {}
    for i, j in ((a, b) for a in rig.names for b in rig.names if a != b and camera in (None, a, b)):
        ci, cj = rig[i], rig[j]
        r_ij = cj.R @ ci.R.T
        E = _skew(cj.T - r_ij @ ci.T) @ r_ij
        e_j = cj.R @ ci.center + cj.T  # view i's centre in j's camera frame: the epipole
        ds = []
        for f in frames:
            if (f, i) not in normalised or (f, j) not in normalised:
                continue
            xi, xj = normalised[(f, i)], normalised[(f, j)]
            li, lj = xi @ E.T, np.cross(e_j[None], xj)  # lines through e_j: from i's outline, through j's
            ref = _angle(np.cross(e_j, xj.mean(0)))
            ai, aj = ((_angle(x) - ref + np.pi / 2) % np.pi - np.pi / 2 for x in (li, lj))
            for pick in (np.argmin, np.argmax):
                line = li[pick(ai)]
                ds.append(float(abs(line @ xj[pick(aj)]) / np.hypot(line[0], line[1]) * cj.K[0, 0]))
        out[f"{i}>{j}"] = ds
    return out


def shift_principal_point(rig: Rig, name: str, shift) -> Rig:
    """``rig`` with camera ``name``'s principal point moved by ``shift = (du, dv)`` px."""
    if name not in rig.names:
        raise InputDataError(f"shift_principal_point: no camera {name!r} (the rig has {', '.join(rig.names)})")
    cams = []
    for c in rig:
        if c.name == name:
            K = c.K.copy()
            K[0, 2] += float(shift[0])
            K[1, 2] += float(shift[1])
            c = replace(c, K=K)
        cams.append(c)
    return Rig(tuple(cams))


def _camera_median(rig: Rig, name: str, contours: dict, frames, base: dict | None = None) -> float:
    """The median tangency of camera ``name``'s pairs on ``frames``; ``base``: the other cameras'
    normalised outlines (:func:`_normalised`, which do not change when ``name``'s intrinsics do)."""
    frames = list(frames)
    if base is None:
        norm = _normalised(rig, contours, set(frames), set(rig.names))
    else:
        norm = dict(base)
        norm.update(_normalised(rig, contours, set(frames), {name}))
    v = [d for ds in _tangency(rig, norm, frames, name).values() for d in ds]
    return float(np.median(v)) if v else float("nan")


@dataclass(frozen=True)
class CameraCheck:
    """One camera's epipolar tangency (median px over its pairs) on the fit and held-out frames,
    as calibrated and with the principal point moved by ``shift`` (the fit's best)."""

    name: str
    median_px: float
    shift_px: tuple[float, float]
    median_fit_shifted_px: float
    held_out_px: float
    held_out_shifted_px: float

    def to_dict(self) -> dict:
        return {"name": self.name, "median_px": self.median_px, "shift_px": list(self.shift_px),
                "median_fit_shifted_px": self.median_fit_shifted_px, "held_out_px": self.held_out_px,
                "held_out_shifted_px": self.held_out_shifted_px}


def check_calibration(rig: Rig, contours: dict, fit_frames=None, held_out_frames=None) -> list[CameraCheck]:
    """Per camera (the others as calibrated): the median epipolar tangency of its pairs, and the
    principal-point shift (px; Nelder-Mead from 0, 10 px first steps) that minimises it on
    ``fit_frames``, with the median it gives on ``held_out_frames`` before and after. Default:
    the first half of the frames in ``contours`` fit, the second half is held out."""
    from scipy.optimize import minimize

    frames = sorted({f for f, _ in contours})
    if len(frames) < 2:
        raise InputDataError(f"check_calibration: needs outlines on at least 2 frames, got {len(frames)}")
    if fit_frames is None or held_out_frames is None:
        half = len(frames) // 2
        fit_frames, held_out_frames = frames[:half], frames[half:]
    base = _normalised(rig, contours, set(fit_frames) | set(held_out_frames), set(rig.names))
    out = []
    for c in rig:
        def cost(d, name=c.name):
            v = _camera_median(shift_principal_point(rig, name, d), name, contours, fit_frames, base)
            return v if np.isfinite(v) else 1e9

        x0 = np.zeros(2)
        r = minimize(cost, x0, method="Nelder-Mead",
                     options=dict(xatol=0.1, fatol=0.01, maxfev=200, initial_simplex=np.vstack([x0, x0 + 10 * np.eye(2)])))
        shift = (float(r.x[0]), float(r.x[1]))
        moved = shift_principal_point(rig, c.name, shift)
        out.append(CameraCheck(c.name, _camera_median(rig, c.name, contours, fit_frames, base), shift, float(r.fun),
                               _camera_median(rig, c.name, contours, held_out_frames, base),
                               _camera_median(moved, c.name, contours, held_out_frames, base)))
    return out


def worst_camera(checks: list[CameraCheck], min_gain: float = 0.5, min_px: float = 8.0) -> CameraCheck | None:
    """The camera whose fitted shift lowers its held-out error most, if that error is over
    ``min_px`` and the shift removes at least ``min_gain`` of it; else None (the rig agrees).
    A looser rule than :func:`stands_out`, which ``check-calibration`` and ``track
    --calibration-fix`` use."""
    best = max(checks, key=lambda c: c.held_out_px - c.held_out_shifted_px, default=None)
    if best is None or not best.held_out_px > min_px or not best.held_out_shifted_px <= (1 - min_gain) * best.held_out_px:
        return None
    return best


def check_sequence(sequence, frames: tuple[int, int | None] | None = None, every: int = 2,
                   threads: int = 0) -> tuple[list[CameraCheck], CameraCheck | None]:
    """:func:`check_calibration` on a sequence (a folder or a
    :class:`hybridtrack.sequence.Sequence`): the front end's silhouettes of every ``every``-th
    frame of ``frames = (A, B)`` (default all; the background from ``background/`` or estimated
    from the take; *no* multi-view pruning, which would use the calibration under test), their
    outlines, the first half of those frames fitted and the second half held out. Returns the
    per-camera checks and the camera that :func:`stands_out` (None: the rig agrees with the
    silhouettes, or no one camera clearly disagrees)."""
    from .overlay import MaskStore
    from .pipeline import FrontEnd
    from .sequence import Sequence

    if every < 1:
        raise InputDataError(f"check_sequence: every must be >= 1, got {every!r}")
    seq = sequence if hasattr(sequence, "read_frame") else Sequence.open(sequence)
    if len(seq.rig.names) < 2:
        raise InputDataError(f"check_sequence: the calibration check needs at least 2 cameras, the rig has {len(seq.rig.names)}")
    start, stop = frames if frames is not None else (0, None)
    stop = seq.n_frames if stop is None else min(stop, seq.n_frames)
    fe = FrontEnd(seq, consistency=False, threads=threads)
    store = MaskStore()  # at most 480 px high: enough for outlines, small for a long take
    for i in range(start, stop, every):
        frame = seq.read_frame(i)
        for n, m in (frame.masks or fe.background.segment(frame.images)).items():
            store.put(i, n, m)
    masks = {i: {n: store.get(i, n) for n in seq.rig.names if (i, n) in store} for i in range(start, stop, every)}
    contours = outline_contours(masks, {n: store.scale(n) or 1.0 for n in seq.rig.names})
    checks = check_calibration(seq.rig, contours)
    return checks, stands_out(checks, sizes={c.name: c.size for c in seq.rig if c.size is not None})[0]


# --- the correction: applied only when one camera clearly stands out ---------------------------

#: ``auto``'s rule (:func:`stands_out`): the worst camera's held-out error must be over
#: ``FIX_MIN_PX`` px (a floor under which a correction is not worth making), at least
#: ``FIX_MIN_RATIO`` times every other camera's, and its fitted shift must divide it by at least
#: ``FIX_MIN_GAIN``; a shift over ``FIX_MAX_SHIFT`` of the image's larger side is refused. On
#: Pose2Sim's demo (24 frames, outlines 480 px high) cam03 gives 18.5 px against 7.6-8.7 (x2.1)
#: and 18.5 -> 4.0 (x4.6); on a render with a true rig every camera is under 0.3 px, and with one
#: principal point 14 px off, 7.6 px against 0.8 (README, "The calibration, checked").
FIX_MIN_PX = 3.0
FIX_MIN_RATIO = 1.8
FIX_MIN_GAIN = 3.0
FIX_MAX_SHIFT = 0.05
CALIBRATION_FIX_MODES = ("auto", "off")


def stands_out(checks: list[CameraCheck], min_px: float = FIX_MIN_PX, min_ratio: float = FIX_MIN_RATIO,
               min_gain: float = FIX_MIN_GAIN, sizes: dict | None = None) -> tuple[CameraCheck | None, str]:
    """``(the camera to correct or None, why)``: the camera with the largest held-out error, if
    that error is over ``min_px``, ``min_ratio`` times every other camera's (one camera, not the
    rig, disagrees), and the fitted shift lowers it by ``min_gain`` times on the held-out frames
    (the shift explains it); ``sizes`` (name -> (w, h)) caps the shift at ``FIX_MAX_SHIFT`` of
    the image's larger side."""
    ok = [c for c in checks if np.isfinite(c.held_out_px) and np.isfinite(c.held_out_shifted_px)]
    if len(checks) < 3:
        return None, f"{len(checks)} cameras: with fewer than 3 the check cannot tell which camera is off"
    if len(ok) < len(checks):
        bad = [c.name for c in checks if c not in ok]
        return None, f"no held-out error for {', '.join(bad)} (too few frames with an outline): nothing changed"
    worst = max(ok, key=lambda c: c.held_out_px)
    others = max(c.held_out_px for c in ok if c is not worst)
    gain = worst.held_out_px / max(worst.held_out_shifted_px, 1e-9)
    head = (f"{worst.name} {worst.held_out_px:.1f} px held out (the others at most {others:.1f}), "
            f"{worst.held_out_shifted_px:.1f} px with its principal point moved by ({worst.shift_px[0]:+.1f}, "
            f"{worst.shift_px[1]:+.1f}) px")
    if not worst.held_out_px > min_px:
        return None, f"no camera stands out: the largest held-out error is {head.partition(' ')[2]} (under {min_px:g} px)"
    if not worst.held_out_px >= min_ratio * others:
        return None, f"no camera stands out: {head}; it is not {min_ratio:g}x every other camera's error"
    if not gain >= min_gain:
        return None, f"no camera stands out: {head}; the shift lowers it only x{gain:.1f} (under x{min_gain:g})"
    size = (sizes or {}).get(worst.name)
    if size is not None and np.hypot(*worst.shift_px) > FIX_MAX_SHIFT * max(size):
        return None, f"{head}: a shift over {100 * FIX_MAX_SHIFT:g} % of the image is not a principal point's error; nothing changed"
    return worst, f"{head}: x{worst.held_out_px / others:.1f} the others' error, x{gain:.1f} lower when shifted"


@dataclass(frozen=True)
class CalibrationFix:
    """What :func:`calibration_fix` found: the per-camera checks, the camera corrected (None:
    nothing changed) and its principal-point shift (full-resolution px), why, and on what."""

    checks: tuple[CameraCheck, ...]
    camera: str | None
    shift_px: tuple[float, float] | None
    reason: str
    fit_frames: tuple[int, ...]
    held_out_frames: tuple[int, ...]
    max_height_px: int
    seconds: float = 0.0

    @property
    def applied(self) -> bool:
        return self.camera is not None

    def apply(self, rig: Rig) -> Rig:
        """``rig`` with the correction (the same object when there is none)."""
        return rig if self.camera is None else shift_principal_point(rig, self.camera, self.shift_px)

    @property
    def message(self) -> str:
        if self.camera is None:
            return f"calibration check: the rig is used as calibrated ({self.reason})"
        return (f"calibration check: camera {self.camera}'s principal point shifted by ({self.shift_px[0]:+.1f}, "
                f"{self.shift_px[1]:+.1f}) px: it disagrees with the other cameras' silhouettes ({self.reason}; "
                f"{len(self.fit_frames)} frames fitted, {len(self.held_out_frames)} held out, outlines at "
                f"{self.max_height_px} px high, {self.seconds:.1f} s); '--calibration-fix off' uses the file as it is")

    def to_dict(self) -> dict:
        return {"applied": self.applied, "camera": self.camera,
                "shift_px": None if self.shift_px is None else list(self.shift_px), "reason": self.reason,
                "message": self.message, "fit_frames": list(self.fit_frames),
                "held_out_frames": list(self.held_out_frames), "max_height_px": self.max_height_px,
                "seconds": self.seconds, "checks": [c.to_dict() for c in self.checks]}


def calibration_fix(rig: Rig, contours: dict, fit_frames=None, held_out_frames=None, max_height_px: int = 0,
                    **rule) -> CalibrationFix:
    """:func:`check_calibration` and :func:`stands_out` on outlines: the correction ``auto``
    applies (or none, with why). ``rule``: :func:`stands_out`'s thresholds."""
    import time

    t0 = time.perf_counter()
    frames = sorted({f for f, _ in contours})
    if fit_frames is None or held_out_frames is None:
        half = len(frames) // 2
        fit_frames, held_out_frames = frames[:half], frames[half:]
    if len(fit_frames) < 2 or len(held_out_frames) < 2:
        return CalibrationFix((), None, None, f"outlines on {len(frames)} frames: too few for the check, nothing changed",
                              tuple(fit_frames), tuple(held_out_frames), int(max_height_px), time.perf_counter() - t0)
    checks = check_calibration(rig, contours, fit_frames, held_out_frames)
    sizes = {c.name: c.size for c in rig if c.size is not None}
    worst, why = stands_out(checks, sizes=sizes, **rule)
    return CalibrationFix(tuple(checks), None if worst is None else worst.name, None if worst is None else worst.shift_px,
                          why, tuple(int(f) for f in fit_frames), tuple(int(f) for f in held_out_frames),
                          int(max_height_px), time.perf_counter() - t0)


def check_frames(start: int, stop: int, n: int = 24) -> list[int]:
    """``n`` frames spread evenly over ``start .. stop - 1`` (all of them when fewer)."""
    if stop - start <= n:
        return list(range(start, stop))
    return sorted({int(round(v)) for v in np.linspace(start, stop - 1, n)})


def front_end_fix(front_end, frames, max_height_px: int = 480, **rule) -> CalibrationFix:
    """:func:`calibration_fix` from a :class:`hybridtrack.pipeline.FrontEnd`'s silhouettes
    (its background model, *before* the multi-view pruning, which uses the calibration under
    test) of ``frames``, outlined at ``max_height_px`` high: the first half of the frames fitted,
    the second half held out. Costs the reading and subtraction of those frames and the fit."""
    import time

    from .overlay import MaskStore

    t0 = time.perf_counter()
    seq = front_end.sequence
    store = MaskStore(max_height_px)
    for i in frames:
        for n in seq.camera_names:
            try:
                image, mask = seq.read_camera(int(i), n)
            except SequenceError:  # a camera missing a frame leaves that frame out of its pairs
                continue
            store.put(int(i), n, mask if mask is not None else front_end.background.segment_one(n, image))
    masks = {int(i): {n: store.get(i, n) for n in seq.camera_names if (int(i), n) in store} for i in frames}
    contours = outline_contours(masks, {n: store.scale(n) or 1.0 for n in seq.camera_names})
    got = sorted({f for f, _ in contours})
    half = len(got) // 2
    fix = calibration_fix(seq.rig, contours, got[:half], got[half:], max_height_px, **rule)
    return replace(fix, seconds=time.perf_counter() - t0)


__all__ = ["CALIBRATION_FIX_MODES", "CalibrationFix", "CameraCheck", "calibration_fix", "check_frames", "front_end_fix", "stands_out", "check_sequence", "check_calibration", "epipolar_tangency", "outline_contours", "shift_principal_point", "worst_camera"]
