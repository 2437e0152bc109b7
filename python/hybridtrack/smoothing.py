"""Post-hoc smoothing of a pose track: zero-phase Butterworth, Kalman / Rauch-Tung-Striebel, and
Savitzky-Golay filters on the pose vector ``x`` (``(T, 25)``, :data:`hybridtrack.DOF_NAMES`).

The filters run on the pose vector, never on joint positions: the joints of the smoothed track
come from forward kinematics of the smoothed poses, so every bone keeps its length exactly. Each
pose entry is filtered as its own time series, translation in mm and angles in radians. Angles
are unwrapped along time before filtering (a heading turning through +-180 degrees is a
continuous series, not a jump of 360) and brought back afterwards to within half a turn of the
input's own value (so a heading of 7 rad after a full turn stays near 7 rad, and angles the
tracker gives in (-pi, pi] stay there except where the filtered value crosses the boundary).
The result is clamped to the joint limits (Eq. 41), since a smoother may overshoot a limit
where the input sits on it (a straight elbow at 0).

Filter parameters are in the units a user thinks in: Hz for a cut-off, frames for a window, mm
and degrees for noise. Each filter has a typed frozen config; :func:`filter_config` builds one
from a name (``none``, ``butterworth``, ``kalman``, ``savgol``) and keyword parameters, as the
command line does.

Motion metrics of a joint track (jitter, joint-velocity RMSE, delay against a truth) live here
too, so that the benchmark, the tests and ``summary.json`` measure the same thing.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import ClassVar, Union

import numpy as np

from ._validate import as_float_array
from .body import N_DOF, BodyDimensions, JointLimits, forward_kinematics
from .errors import InputDataError

#: Names of the filters, as ``track --filter`` takes them.
FILTERS = ("none", "butterworth", "kalman", "savgol")

#: Pose entries that are positions (mm); the rest are angles (radians).
TRANSLATION_DOFS = (0, 1, 2)
ANGLE_DOFS = tuple(range(3, N_DOF))


def _real(owner: str, name: str, v, ok, what: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) or not math.isfinite(v) or not ok(v):
        raise InputDataError(f"{owner}.{name} must be {what}, got {v!r}")
    return float(v)


def _whole(owner: str, name: str, v, lo: int, hi: int) -> int:
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not lo <= v <= hi:
        raise InputDataError(f"{owner}.{name} must be a whole number in [{lo}, {hi}], got {v!r}")
    return int(v)


class _FilterBase:
    """What every filter config has: a ``name``, the fewest frames it can filter, a dict."""

    name: ClassVar[str] = ""

    def min_frames(self) -> int:
        return 1

    def to_dict(self) -> dict:
        return {"filter": self.name, **asdict(self)}


@dataclass(frozen=True)
class NoFilter(_FilterBase):
    """The track as it came out of the tracker."""

    name: ClassVar[str] = "none"


@dataclass(frozen=True)
class ButterworthConfig(_FilterBase):
    """A low-pass Butterworth filter run forwards and backwards (``filtfilt``): no phase lag,
    the magnitude response squared (-6 dB at ``cutoff_hz``), the effective order doubled.

    ``cutoff_hz``: the cut-off frequency in Hz, below the Nyquist frequency ``fps / 2``.
    ``order``: the order of the filter run in each direction (Winter's biomechanics default is
    a 2nd-order filter run twice; 6 Hz is the usual cut-off for gait).
    """

    name: ClassVar[str] = "butterworth"
    cutoff_hz: float = 6.0
    order: int = 2

    def __post_init__(self) -> None:
        object.__setattr__(self, "cutoff_hz", _real("ButterworthConfig", "cutoff_hz", self.cutoff_hz,
                                                    lambda v: v > 0, "a frequency > 0 in Hz"))
        object.__setattr__(self, "order", _whole("ButterworthConfig", "order", self.order, 1, 8))

    def min_frames(self) -> int:
        # sosfiltfilt's default odd extension: 3 * (2 * sections + 1) samples, which must be
        # fewer than the signal's.
        return 3 * (2 * ((self.order + 1) // 2) + 1) + 1


#: Default process noise (mm, deg) per model: white acceleration (/s^2) or jerk (/s^3).
_KALMAN_PROCESS_NOISE = {"velocity": (20000.0, 2000.0), "acceleration": (900000.0, 50000.0)}


@dataclass(frozen=True)
class KalmanConfig(_FilterBase):
    """A Kalman filter with a Rauch-Tung-Striebel backward pass (the fixed-interval smoother),
    each pose entry its own constant-velocity or constant-acceleration model.

    ``model``: ``"velocity"`` (state: value, rate; the acceleration is white noise held over a
    frame) or ``"acceleration"`` (value, rate, acceleration; the jerk is white noise).
    ``process_noise_mm`` / ``process_noise_deg``: the standard deviation of that white
    acceleration (mm/s^2, deg/s^2) or jerk (mm/s^3, deg/s^3); left out (``None``), the model's
    default, chosen so that both models pass motion up to about 4-7 Hz (the smoother's
    response falls to a half at ``sqrt(process / measurement)`` rad/s for the velocity model,
    at the cube root for the acceleration model). ``measurement_noise_mm`` /
    ``measurement_noise_deg``: the standard deviation of a tracked value about the truth.
    ``causal``: the forward filter only (each frame from the past alone, for live use; it lags).
    ``weight_by_distance``: with a track's D per frame, a frame's measurement variance is scaled
    by ``D / median(D)`` (clipped to [0.1, 10]): frames that fit the hull worse count less.
    """

    name: ClassVar[str] = "kalman"
    model: str = "velocity"
    process_noise_mm: float | None = None
    process_noise_deg: float | None = None
    measurement_noise_mm: float = 10.0
    measurement_noise_deg: float = 3.0
    causal: bool = False
    weight_by_distance: bool = False

    def __post_init__(self) -> None:
        if self.model not in ("velocity", "acceleration"):
            raise InputDataError(f"KalmanConfig.model must be 'velocity' or 'acceleration', got {self.model!r}")
        for n, default in zip(("process_noise_mm", "process_noise_deg"), _KALMAN_PROCESS_NOISE[self.model]):
            if getattr(self, n) is None:
                object.__setattr__(self, n, default)
        for n in ("process_noise_mm", "process_noise_deg", "measurement_noise_mm", "measurement_noise_deg"):
            object.__setattr__(self, n, _real("KalmanConfig", n, getattr(self, n), lambda v: v > 0,
                                              "a standard deviation > 0"))
        for n in ("causal", "weight_by_distance"):
            if not isinstance(getattr(self, n), (bool, np.bool_)):
                raise InputDataError(f"KalmanConfig.{n} must be true or false, got {getattr(self, n)!r}")
            object.__setattr__(self, n, bool(getattr(self, n)))


@dataclass(frozen=True)
class SavgolConfig(_FilterBase):
    """A Savitzky-Golay filter: each frame the value at the centre of a least-squares polynomial
    fitted over ``window`` frames (odd, so it is centred: no lag), of degree ``polyorder``
    (``< window``). The first and last ``window // 2`` frames take the polynomial fitted to the
    first or last window."""

    name: ClassVar[str] = "savgol"
    window: int = 15
    polyorder: int = 2

    def __post_init__(self) -> None:
        w = _whole("SavgolConfig", "window", self.window, 1, 100_001)
        if w % 2 == 0:
            raise InputDataError(f"SavgolConfig.window must be odd (a centred window of frames), got {w}")
        p = _whole("SavgolConfig", "polyorder", self.polyorder, 0, 100_000)
        if p >= w:
            raise InputDataError(f"SavgolConfig.polyorder must be below the window ({w} frames), got {p}")
        object.__setattr__(self, "window", w)
        object.__setattr__(self, "polyorder", p)

    def min_frames(self) -> int:
        return self.window


PoseFilter = Union[NoFilter, ButterworthConfig, KalmanConfig, SavgolConfig]
_CONFIGS = {c.name: c for c in (NoFilter, ButterworthConfig, KalmanConfig, SavgolConfig)}


def filter_config(name: str, **params) -> PoseFilter:
    """The config of filter ``name`` (one of :data:`FILTERS`) with ``params`` (its fields;
    ``None`` values mean the default)."""
    if name not in _CONFIGS:
        raise InputDataError(f"filter must be one of {FILTERS}, got {name!r}")
    cls = _CONFIGS[name]
    allowed = {f.name for f in fields(cls)}
    params = {k: v for k, v in params.items() if v is not None}
    unknown = sorted(set(params) - allowed)
    if unknown:
        raise InputDataError(f"the {name} filter takes {sorted(allowed) or 'no parameters'}, not {unknown}")
    return cls(**params)


def filter_from_dict(d: dict) -> PoseFilter:
    """The inverse of ``config.to_dict()`` (as recorded in ``summary.json``)."""
    d = dict(d)
    return filter_config(d.pop("filter", "none"), **d)


# -- angles ------------------------------------------------------------------------------------

def _wrap(a):
    """Radians to (-pi, pi]."""
    return -((-np.asarray(a) + np.pi) % (2 * np.pi) - np.pi)


def _unwrapped(poses: np.ndarray) -> np.ndarray:
    out = poses.copy()
    out[:, ANGLE_DOFS] = np.unwrap(poses[:, ANGLE_DOFS], axis=0)
    return out


def _rewrapped(filtered: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """Filtered (unwrapped) angles brought back to within half a turn of the input's."""
    out = filtered.copy()
    a = list(ANGLE_DOFS)
    out[:, a] = poses[:, a] + _wrap(filtered[:, a] - poses[:, a])
    return out


# -- the filters, on (T, n) series -----------------------------------------------------------

def _butterworth(y: np.ndarray, cfg: ButterworthConfig, fps: float) -> np.ndarray:
    from scipy.signal import butter, sosfiltfilt

    nyquist = fps / 2.0
    if cfg.cutoff_hz >= nyquist:
        raise InputDataError(f"butterworth cut-off {cfg.cutoff_hz:g} Hz must be below the Nyquist frequency "
                             f"{nyquist:g} Hz (half of {fps:g} frames/s)")
    sos = butter(cfg.order, cfg.cutoff_hz / nyquist, btype="low", output="sos")
    return sosfiltfilt(sos, y, axis=0, padtype="odd")


def _savgol(y: np.ndarray, cfg: SavgolConfig) -> np.ndarray:
    from scipy.signal import savgol_filter

    return savgol_filter(y, cfg.window, cfg.polyorder, axis=0, mode="interp")


def _kalman_model(order: int, dt: float):
    """``F (k, k)`` and the unit-variance ``Q (k, k)`` of a white ``k``-th derivative held over a
    frame (the discrete white-noise model: ``Q = G G^T`` with ``G`` the effect of a unit step)."""
    if order == 2:
        F = np.array([[1.0, dt], [0.0, 1.0]])
        G = np.array([dt**2 / 2, dt])
    else:
        F = np.array([[1.0, dt, dt**2 / 2], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
        G = np.array([dt**3 / 6, dt**2 / 2, dt])
    return F, np.outer(G, G)


class _Kalman:
    """The per-entry linear-Gaussian model of :class:`KalmanConfig`, vectorised over the ``n``
    pose entries: state ``x (n, k)`` (value, rate[, acceleration]), covariance ``P (n, k, k)``,
    measured value ``H x = x[:, 0]`` with variance ``r / w``."""

    def __init__(self, cfg: KalmanConfig, fps: float, n: int = N_DOF):
        deg = math.pi / 180.0
        if n != N_DOF:
            raise InputDataError(f"the Kalman smoother runs on {N_DOF} pose entries, got {n}")
        sq = np.r_[[cfg.process_noise_mm] * 3, [cfg.process_noise_deg * deg] * (N_DOF - 3)]
        sr = np.r_[[cfg.measurement_noise_mm] * 3, [cfg.measurement_noise_deg * deg] * (N_DOF - 3)]
        self.k = 2 if cfg.model == "velocity" else 3
        self.fps = fps
        self.F, Q1 = _kalman_model(self.k, 1.0 / fps)
        self.Q = (sq**2)[:, None, None] * Q1[None]       # (n, k, k)
        self.r = sr**2                                   # (n,)

    def start(self, y0: np.ndarray):
        """A (nearly) diffuse start: value, rate and acceleration unknown, 10^4 measurement
        spreads (per frame, per frame squared) about ``y0``; the first updates fix them."""
        n = len(y0)
        x = np.zeros((n, self.k))
        x[:, 0] = y0
        P = np.zeros((n, self.k, self.k))
        spread = np.sqrt(self.r)
        for j in range(self.k):
            P[:, j, j] = (1e4 * spread * self.fps**j) ** 2
        return x, P

    def predict(self, x, P):
        # x- = F x ; P- = F P F^T + Q
        return x @ self.F.T, self.F @ P @ self.F.T + self.Q

    def update(self, x, P, y, w):
        """``w``: a weight per entry (or one for all), dividing the measurement variance; entries
        with ``w = 0`` are not measured."""
        w = np.broadcast_to(np.asarray(w, dtype=np.float64), (len(x),))
        m = w > 0
        if not m.any():
            return x, P
        x, P = x.copy(), P.copy()
        # S = H P- H^T + R with H = [1, 0, ...]; K = P- H^T / S
        S = P[m, 0, 0] + self.r[m] / w[m]
        K = P[m, :, 0] / S[:, None]
        # x = x- + K (y - H x-) ; P = (I - K H) P-
        x[m] = x[m] + K * (y[m] - x[m, 0])[:, None]
        Pm = P[m] - K[:, :, None] * P[m][:, None, 0, :]
        P[m] = 0.5 * (Pm + np.swapaxes(Pm, 1, 2))
        return x, P

    def rts(self, x, P, x_pred_next, P_pred_next, x_s_next, P_s_next):
        """One Rauch-Tung-Striebel step back: the smoothed state of frame t from the filtered
        one (``x, P``), frame t+1's prediction and frame t+1's smoothed state."""
        # C = P F^T (P-_{t+1})^-1
        C = np.linalg.solve(P_pred_next, (P @ self.F.T).transpose(0, 2, 1)).transpose(0, 2, 1)
        # x_s = x + C (x_s,t+1 - x-_{t+1}) ; P_s = P + C (P_s,t+1 - P-_{t+1}) C^T
        xs = x + np.einsum("nij,nj->ni", C, x_s_next - x_pred_next)
        Ps = P + C @ (P_s_next - P_pred_next) @ np.swapaxes(C, 1, 2)
        return xs, Ps


def _kalman(y: np.ndarray, cfg: KalmanConfig, fps: float, weights: np.ndarray | None) -> np.ndarray:
    """Kalman filter (and RTS smoother unless causal) of ``y (T, 25)``; ``weights (T,)`` divide
    the measurement variance (0 = no measurement that frame)."""
    T, n = y.shape
    kf = _Kalman(cfg, fps, n)
    w = np.ones(T) if weights is None else weights
    x, P = kf.start(y[int(np.argmax(w > 0))])
    pred, filt = [], []
    for t in range(T):
        if t > 0:
            x, P = kf.predict(x, P)
        pred.append((x, P))
        x, P = kf.update(x, P, y[t], w[t])
        filt.append((x, P))
    if cfg.causal:
        return np.array([f[0][:, 0] for f in filt])
    out = np.empty((T, n))
    xs, Ps = filt[-1]
    out[-1] = xs[:, 0]
    for t in range(T - 2, -1, -1):
        xs, Ps = kf.rts(*filt[t], *pred[t + 1], xs, Ps)
        out[t] = xs[:, 0]
    return out


class FixedLagSmoother:
    """The Kalman smoother of :class:`KalmanConfig` run online with a fixed lag: each
    :meth:`push` of frame t's pose returns the smoothed pose of frame ``t - lag`` (from every
    frame up to t), or ``None`` while the first ``lag`` frames come in; :meth:`flush` returns
    the last ``lag`` frames at the end. ``lag = 0`` is the causal Kalman filter.

    The output of frame ``t - lag`` equals the fixed-interval smoother's (:func:`smooth_poses`)
    run on the frames up to t: the backward pass needs only the forward filter's states, so
    the last ``lag + 1`` of them are kept and the pass re-run over them each frame (``lag``
    small 25 x k x k solves). Angles are unwrapped as they come (each change wrapped to half a
    turn) and the output brought back to within half a turn of the input, and clamped to
    ``limits``, as :func:`smooth_poses` does. A pose of NaN before the first finite one passes
    through as NaN; after it, a NaN pose (or a weight of 0) is a frame without a measurement.
    """

    def __init__(self, config: KalmanConfig | None = None, fps: float = 60.0, lag: int = 5,
                 limits: JointLimits | None = None):
        config = config or KalmanConfig()
        if not isinstance(config, KalmanConfig):
            raise InputDataError(f"the fixed-lag smoother takes a KalmanConfig, got {type(config).__name__}")
        self.config = config
        self.fps = _real("FixedLagSmoother", "fps", fps, lambda v: v > 0, "a frame rate > 0")
        self.lag = _whole("FixedLagSmoother", "lag", lag, 0, 10_000)
        self.limits = limits or JointLimits()
        self._kf = _Kalman(config, self.fps)
        self.reset()

    def reset(self) -> None:
        self._state = None        # (x, P) of the forward filter at the last frame
        self._prev_in = None      # the last finite input (25,), and its unwrapped twin
        self._prev_unwrapped = None
        self._buffer: list = []   # per frame: (input or None, pred (x, P) or None, filt (x, P) or None)

    def _unwrap(self, pose: np.ndarray) -> np.ndarray:
        u = pose.copy()
        if self._prev_in is not None:
            a = list(ANGLE_DOFS)
            u[a] = self._prev_unwrapped[a] + _wrap(pose[a] - self._prev_in[a])
        self._prev_in, self._prev_unwrapped = pose.copy(), u.copy()
        return u

    def push(self, pose, weight=1.0) -> np.ndarray | None:
        """Frame t's pose ``(25,)`` (NaN: no estimate) and its measurement ``weight`` (>= 0,
        one number or one per entry, dividing the measurement variance); returns frame
        ``t - lag`` smoothed, or ``None``."""
        p = np.asarray(pose, dtype=np.float64).reshape(-1)
        if p.shape != (N_DOF,):
            raise InputDataError(f"pose: expected shape ({N_DOF},), got {p.shape}")
        w = np.broadcast_to(np.asarray(weight, dtype=np.float64), (N_DOF,)).copy()
        if not np.all(np.isfinite(w)) or np.any(w < 0):
            raise InputDataError(f"weight must be finite and >= 0, got {weight!r}")
        finite = bool(np.all(np.isfinite(p)))
        if self._state is None and not (finite and np.any(w > 0)):
            self._buffer.append((p if finite else None, None, None))
        else:
            u = self._unwrap(p) if finite else None
            if self._state is None:
                x, P = self._kf.start(u)
            else:
                x, P = self._kf.predict(*self._state)
            pred = (x, P)
            if finite:
                x, P = self._kf.update(x, P, u, w)
            self._state = (x, P)
            self._buffer.append((p if finite else None, pred, (x, P)))
        if len(self._buffer) <= self.lag:
            return None
        out = self._smoothed(len(self._buffer) - 1)[0]
        self._buffer.pop(0)
        return out

    def flush(self) -> list[np.ndarray]:
        """The frames still held (the last ``lag``), smoothed with everything pushed; resets."""
        n = len(self._buffer)
        out = self._smoothed(n - 1, count=n) if n else []
        self.reset()
        return out

    def _smoothed(self, last: int, count: int = 1) -> list[np.ndarray]:
        """Frames ``0 .. count - 1`` of the buffer, smoothed by a backward pass from ``last``."""
        xs = Ps = None
        smoothed: list = [None] * (last + 1)
        for t in range(last, -1, -1):
            _, pred, filt = self._buffer[t]
            if filt is None:
                break
            if xs is None or self.config.causal:
                xs, Ps = filt
            else:
                xs, Ps = self._kf.rts(*filt, *self._buffer[t + 1][1], xs, Ps)
            smoothed[t] = xs[:, 0]
        out = []
        for t in range(count):
            raw, _, _ = self._buffer[t]
            s = smoothed[t]
            if s is None:
                out.append(np.full(N_DOF, np.nan) if raw is None else raw.copy())
                continue
            ref = raw if raw is not None else s
            v = s.copy()
            a = list(ANGLE_DOFS)
            v[a] = ref[a] + _wrap(s[a] - ref[a])
            out.append(self.limits.clamp(v))
        return out


#: The in-filter smoother's default Kalman model (chosen on the tuning sequences of
#: bench/bench_smooth.py: the lowest joint-velocity RMSE).
_ONLINE_KALMAN = KalmanConfig(process_noise_mm=20000.0, process_noise_deg=2000.0)


@dataclass(frozen=True)
class SmootherConfig:
    """The tracker's own smoother: a fixed-lag Kalman smoother (:class:`FixedLagSmoother`) of
    the filter's estimates, run as the frames come.

    ``lag``: frames of delay (each frame's output waits for ``lag`` later frames; 0 = the causal
    Kalman filter, for live use; ``None`` = off, the filter's raw estimates). ``kalman``: the
    model. The filter's own state (its particles and its prediction) is never smoothed: only
    what it reports.
    """

    lag: int | None = 5
    kalman: KalmanConfig = _ONLINE_KALMAN

    def __post_init__(self) -> None:
        if self.lag is not None:
            object.__setattr__(self, "lag", _whole("SmootherConfig", "lag", self.lag, 0, 10_000))
        if isinstance(self.kalman, dict):
            object.__setattr__(self, "kalman", filter_config("kalman", **{k: v for k, v in self.kalman.items()
                                                                         if k != "filter"}))
        if not isinstance(self.kalman, KalmanConfig) or self.kalman.causal:
            raise InputDataError("SmootherConfig.kalman must be a KalmanConfig without causal (set lag=0 instead)")

    @property
    def enabled(self) -> bool:
        return self.lag is not None

    @classmethod
    def causal(cls) -> "SmootherConfig":
        """For live use: no delay (lag 0, the Kalman filter alone) with a looser model (process
        noise 8000 deg/s^2, 80000 mm/s^2), which on the held-out sequences of
        bench/bench_smooth.py keeps the mean joint error of the raw estimates (31.5 against 31.7
        mm) and cuts the jitter from 5.9 to 3.8 times the truth's; the offline model (2000)
        smooths more but lags, and costs 1-3 mm."""
        return cls(lag=0, kalman=KalmanConfig(process_noise_mm=80000.0, process_noise_deg=8000.0))


class OnlineSmoother:
    """Frame results in, smoothed frame results out, ``lag`` frames later.

    Each :meth:`push` takes one frame's result (anything with ``pose (25,)`` and
    ``reinitialised``; the tracker's ``FrameResult``) and returns the results now finished
    (none while the first ``lag`` frames come in, then one a frame), each a copy
    (``dataclasses.replace``) whose ``pose`` is smoothed, ``joints`` its forward kinematics
    with ``body``, and ``raw_pose`` the filter's own estimate (when the result type has that
    field). A re-initialised frame (the track was lost and found again), or a frame that does
    not follow the last one (``frame`` not one more: frames dropped, live), starts a new
    stretch: the frames before it are finished from what came before, so that a real jump is
    not smeared over its neighbours and the model's time step stays one frame. :meth:`flush`
    finishes the rest at the end.
    """

    def __init__(self, config: SmootherConfig, fps: float, body: BodyDimensions | None = None,
                 limits: JointLimits | None = None):
        if not config.enabled:
            raise InputDataError("the smoother is off (lag None); use the filter's results as they are")
        self.config, self.body = config, body or BodyDimensions()
        self._fl = FixedLagSmoother(config.kalman, fps, config.lag, limits)
        self._pending: list = []
        self._last_frame = None

    def push(self, result) -> list:
        done = []
        frame = getattr(result, "frame", None)
        gap = frame is not None and self._last_frame is not None and frame != self._last_frame + 1
        self._last_frame = frame
        if (getattr(result, "reinitialised", False) or gap) and self._pending:
            done = self.flush()
        self._pending.append(result)
        out = self._fl.push(result.pose)
        if out is not None:
            done.append(self._finish(self._pending.pop(0), out))
        return done

    def flush(self) -> list:
        done = [self._finish(r, p) for r, p in zip(self._pending, self._fl.flush())]
        self._pending = []
        return done

    def _finish(self, result, pose):
        import dataclasses

        joints = np.full_like(np.asarray(result.joints, dtype=np.float64), np.nan)
        if np.all(np.isfinite(pose)):
            joints = forward_kinematics(pose, self.body).joints
        extra = {}
        if dataclasses.is_dataclass(result) and "raw_pose" in {f.name for f in dataclasses.fields(result)}:
            extra["raw_pose"] = np.asarray(result.pose).copy()
        return dataclasses.replace(result, pose=pose, joints=joints, **extra)


def smooth_results(results, config: SmootherConfig, fps: float, body: BodyDimensions | None = None,
                   limits: JointLimits | None = None) -> list:
    """A run's frame results (in order) through :class:`OnlineSmoother`: the same results,
    the same numbers, as the frames would come out of it one by one (each from its ``lag``
    later frames), all at once. ``config`` off: the results as they are."""
    if not config.enabled:
        return list(results)
    sm = OnlineSmoother(config, fps, body, limits)
    out: list = []
    for r in results:
        out += sm.push(r)
    return out + sm.flush()


def distance_weights(distance) -> np.ndarray:
    """Measurement weights from a track's D per frame ``(T,)``: ``median(D) / D`` clipped to
    [0.1, 10]; frames with no D (NaN) get the median's weight, 1."""
    d = np.asarray(distance, dtype=np.float64).reshape(-1)
    ok = np.isfinite(d) & (d > 0)
    if not ok.any():
        return np.ones(len(d))
    w = np.ones(len(d))
    w[ok] = np.clip(np.median(d[ok]) / d[ok], 0.1, 10.0)
    return w


def smooth_poses(poses, config: PoseFilter, fps: float, *, weights=None,
                 limits: JointLimits | None = None) -> np.ndarray:
    """Smooth a pose track ``poses (T, 25)`` (mm and radians, at ``fps`` frames/s) with
    ``config``; returns ``(T, 25)``, clamped to ``limits`` (default :class:`JointLimits`).

    ``weights (T,)``: per-frame measurement weights, >= 0, for the Kalman filter only (see
    :func:`distance_weights`). NaN or infinite poses are refused: filter each finite stretch on
    its own (:func:`smooth_track` does).
    """
    if not isinstance(config, _FilterBase):
        raise InputDataError(f"config must be a filter config ({', '.join(FILTERS)}), got {type(config).__name__}")
    fps = _real("smooth_poses", "fps", fps, lambda v: v > 0, "a frame rate > 0")
    x = as_float_array(poses, "poses", (-1, N_DOF))
    T = len(x)
    if T < config.min_frames():
        raise InputDataError(f"the {config.name} filter needs at least {config.min_frames()} frames, "
                             f"got {T}; shorten its window or lower its order")
    w = None
    if weights is not None:
        if not isinstance(config, KalmanConfig):
            raise InputDataError(f"per-frame weights apply to the kalman filter only, not {config.name}")
        w = as_float_array(weights, "weights", (T,))
        if np.any(w < 0) or not np.any(w > 0):
            raise InputDataError("weights must be >= 0 with at least one frame above 0")
    if isinstance(config, NoFilter):
        return x.copy()
    y = _unwrapped(x)
    if isinstance(config, ButterworthConfig):
        f = _butterworth(y, config, fps)
    elif isinstance(config, SavgolConfig):
        f = _savgol(y, config)
    else:
        f = _kalman(y, config, fps, w)
    out = _rewrapped(f, x)
    return (limits or JointLimits()).clamp(out)


def finite_runs(poses) -> list[tuple[int, int]]:
    """``[(start, stop), ...]``: the stretches of frames whose poses are all finite."""
    ok = np.all(np.isfinite(np.asarray(poses, dtype=np.float64)), axis=1)
    runs, start = [], None
    for t, good in enumerate(ok):
        if good and start is None:
            start = t
        elif not good and start is not None:
            runs.append((start, t))
            start = None
    if start is not None:
        runs.append((start, len(ok)))
    return runs


@dataclass(frozen=True)
class SmoothedTrack:
    """A smoothed track: ``poses (T, 25)``, ``joints (T, 15, 3)`` by forward kinematics, and
    the frames left as they were (``unfiltered``: stretches shorter than the filter needs)."""

    poses: np.ndarray
    joints: np.ndarray
    unfiltered: tuple[tuple[int, int], ...]


def smooth_track(poses, config: PoseFilter, fps: float, body: BodyDimensions | None = None, *, distance=None,
                 limits: JointLimits | None = None) -> SmoothedTrack:
    """Smooth a tracker's output ``poses (T, 25)``, which may hold NaN frames (before the person
    appeared): each finite stretch is filtered on its own, a stretch too short for the filter is
    left as it was (and listed). ``distance (T,)``: the track's D, for a Kalman filter with
    ``weight_by_distance``. The joints come from forward kinematics with ``body``."""
    p = np.asarray(poses, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != N_DOF:
        raise InputDataError(f"poses: expected shape (T, {N_DOF}), got {p.shape}")
    out = p.copy()
    skipped = []
    for a, b in finite_runs(p):
        if b - a < config.min_frames():
            skipped.append((a, b))
            continue
        w = None
        if isinstance(config, KalmanConfig) and config.weight_by_distance and distance is not None:
            w = distance_weights(np.asarray(distance, dtype=np.float64)[a:b])
        out[a:b] = smooth_poses(p[a:b], config, fps, weights=w, limits=limits)
    joints = forward_kinematics(np.nan_to_num(out), body).joints
    joints[~np.all(np.isfinite(out), axis=1)] = np.nan
    return SmoothedTrack(out, joints, tuple(skipped))


def filter_track(track: dict, config: PoseFilter, fps: float, body: BodyDimensions | None = None) -> tuple[dict, dict]:
    """Filter a track's arrays (``track.npz`` as :func:`hybridtrack.evaluate.load_track` gives
    them: ``pose (T, 25)``, ``joints (T, 15, 3)``, ``distance (T,)`` ...) with ``config``.

    Returns the arrays with ``pose`` and ``joints`` filtered (the joints by forward kinematics
    with ``body``, so bones keep their lengths) and the unfiltered ones kept as
    ``pose_unfiltered`` and ``joints_unfiltered``, and a record for ``summary.json``: the
    filter and its parameters, the frame rate, and the frame stretches left unfiltered
    (too short for the filter). The ``none`` filter returns the arrays unchanged.
    """
    if "pose" not in track:
        raise InputDataError("the track has no 'pose' array (T, 25) to filter")
    record = {**config.to_dict(), "fps": float(fps), "unfiltered_frames": []}
    if isinstance(config, NoFilter):
        return dict(track), record
    s = smooth_track(track["pose"], config, fps, body, distance=track.get("distance"))
    out = dict(track)
    out["pose_unfiltered"] = np.asarray(track["pose"])
    if "joints" in track:
        out["joints_unfiltered"] = np.asarray(track["joints"])
    out["pose"], out["joints"] = s.poses, s.joints
    frames = np.asarray(track.get("frames", np.arange(len(s.poses))))
    record["unfiltered_frames"] = [[int(frames[a]), int(frames[b - 1])] for a, b in s.unfiltered]
    return out, record


# -- motion metrics ------------------------------------------------------------------------------

def _joints(a, name: str) -> np.ndarray:
    a = np.asarray(a, dtype=np.float64)
    if a.ndim != 3 or a.shape[2] != 3:
        raise InputDataError(f"{name}: expected joints of shape (T, J, 3), got {a.shape}")
    return a


def jitter(joints) -> float:
    """Mean ``|x[t+1] - 2 x[t] + x[t-1]|`` over joints and frames (mm/frame^2) of ``joints
    (T, J, 3)``; frames next to a NaN are left out."""
    j = _joints(joints, "joints")
    if len(j) < 3:
        raise InputDataError(f"jitter needs at least 3 frames, got {len(j)}")
    acc = np.linalg.norm(j[2:] - 2 * j[1:-1] + j[:-2], axis=2)
    return float(np.nanmean(acc))


def velocity_rmse(joints, truth, fps: float) -> float:
    """Root-mean-square difference of joint velocities (mm/s; first differences times fps)
    between ``joints`` and ``truth`` (both ``(T, J, 3)``)."""
    j, g = _joints(joints, "joints"), _joints(truth, "truth")
    if j.shape != g.shape:
        raise InputDataError(f"joints {j.shape} and truth {g.shape} differ in shape")
    dv = np.diff(j, axis=0) - np.diff(g, axis=0)
    sq = np.sum(dv**2, axis=2)
    return float(np.sqrt(np.nanmean(sq)) * fps)


def motion_metrics(joints, fps: float, truth=None) -> dict:
    """The smoothness figures of a joint track ``(T, J, 3)`` for ``summary.json``: its jitter
    (mm/frame^2), and with ``truth`` (the same shape) the truth's jitter, the joint-velocity
    RMSE (mm/s) and the lag (frames). Figures a short track cannot give are ``None``."""
    j = _joints(joints, "joints")

    def runs(a, k):
        # Windows of k consecutive frames with every value finite.
        ok = np.all(np.isfinite(a), axis=(1, 2)).astype(int)
        return int(np.sum(np.convolve(ok, np.ones(k, dtype=int), mode="valid") == k)) if len(ok) >= k else 0

    out = {"jitter_mm_per_frame2": jitter(j) if runs(j, 3) else None}
    if truth is not None:
        g = _joints(truth, "truth")
        both = np.where(np.isfinite(g), j, np.nan)
        out["truth_jitter_mm_per_frame2"] = jitter(g) if runs(g, 3) else None
        out["velocity_rmse_mm_per_s"] = velocity_rmse(j, g, fps) if runs(both, 2) else None
        out["lag_frames"] = delay_frames(j, g) if runs(both, 6) >= len(j) - 5 and len(j) >= 6 else None
    return out


def delay_frames(joints, truth, max_lag: int = 15) -> float:
    """How many frames ``joints`` lags ``truth`` (``(T, J, 3)``; > 0: late), between frames:
    the shift ``d`` that best fits ``joints[t] ~ truth[t - d]`` in least squares, each joint's
    mean offset removed (a model that sits 10 mm off a joint is not late; so the timing comes
    from how the velocities change, not from a steady drift). The whole frames by
    search, the fraction by the first-order expansion ``truth[t - k - e] ~ truth[t - k] - e v[t - k]``
    (``v``: the truth's central-difference velocity). Centred smoothers give about 0, a causal
    filter a positive lag."""
    j, g = _joints(joints, "joints"), _joints(truth, "truth")
    if j.shape != g.shape:
        raise InputDataError(f"joints {j.shape} and truth {g.shape} differ in shape")
    n = len(j)
    max_lag = min(max_lag, (n - 3) // 3)
    if max_lag < 1:
        raise InputDataError(f"delay needs at least 6 frames, got {n}")

    def pairs(k):
        # est[t] against truth[t - k] for t in [max_lag, n - max_lag): the same frames for every k,
        # away from the ends (where the velocity's central difference is missing).
        t = np.arange(max_lag + 1, n - max_lag - 1)
        e = j[t] - g[t - k]
        v = 0.5 * (g[t - k + 1] - g[t - k - 1])
        ok = np.all(np.isfinite(e), axis=(1, 2)) & np.all(np.isfinite(v), axis=(1, 2))
        e, v = e[ok], v[ok]
        # Means removed from both: a constant offset, and a constant velocity's delay (which is
        # a constant offset too), say nothing about timing.
        return e - e.mean(axis=0), v - v.mean(axis=0)

    mse = [np.mean(pairs(k)[0] ** 2) for k in range(-max_lag, max_lag + 1)]
    k = int(np.argmin(mse)) - max_lag
    e, v = pairs(k)
    # e ~ -eps v  =>  eps = -sum(e . v) / sum(v . v)
    eps = -float(np.sum(e * v)) / max(float(np.sum(v * v)), 1e-12)
    return float(k + np.clip(eps, -1.0, 1.0))


__all__ = [
    "FILTERS", "FixedLagSmoother", "SmootherConfig", "OnlineSmoother", "smooth_results", "NoFilter", "ButterworthConfig", "KalmanConfig", "SavgolConfig", "PoseFilter", "filter_config",
    "filter_from_dict", "filter_track", "smooth_poses", "smooth_track", "SmoothedTrack", "finite_runs", "distance_weights",
    "jitter", "velocity_rmse", "delay_frames", "motion_metrics", "TRANSLATION_DOFS", "ANGLE_DOFS",
]
