"""Procedural motion: walking, jogging and boxing-like cycles with seeded per-cycle variation,
so that the demo and most tests need no outside data.

The joint-angle curves are smooth periodic functions of a gait phase shaped after the classic
sagittal-plane gait curves (hip flexion about a sinusoid, knee flexion with a small loading bump
and a large swing bump, arms swinging against the legs). Each cycle draws its own duration and
amplitudes, interpolated smoothly from cycle to cycle. Position follows from the legs:

* the pelvis height puts the lower ankle on the floor (z = 0; in the cylinder model the sole is
  the lower leg's end, as in :func:`hybridtrack.body.standing_height`);
* the pelvis moves horizontally so that the stance ankle does not slide, so the
  body travels forward (+y at the start) and turns with its slowly curving heading.

Jogging therefore has no flight phase: one foot is always on the floor (a simplification).
Boxing keeps a guard stance (left foot forward, knees bent, fists by the chin) and throws jabs
and crosses: fast elbow extension with shoulder flexion, with a twist of the torso.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.ndimage import gaussian_filter1d

from ..body import DOF_INDEX, N_DOF, BodyDimensions, JointLimits, forward_kinematics
from ..errors import InputDataError
from .clip import MocapClip

KINDS = ("walk", "jog", "box")
_D = DOF_INDEX
_DEG = math.pi / 180.0


def _bump(phase, centre, width):
    """A smooth periodic bump of height 1 at ``centre`` (von Mises shape), period 1."""
    k = 1.0 / (2 * math.pi * width) ** 2
    return np.exp(k * (np.cos(2 * math.pi * (phase - centre)) - 1.0))


def _smooth_knots(values: np.ndarray, knot_pos: np.ndarray, at: np.ndarray) -> np.ndarray:
    """Interpolate per-cycle ``values (K, ...)`` at positions ``knot_pos (K,)`` to ``at`` with a
    smoothstep between knots (continuous with zero slope at the knots)."""
    k = np.clip(np.searchsorted(knot_pos, at, side="right") - 1, 0, len(knot_pos) - 2)
    u = np.clip((at - knot_pos[k]) / (knot_pos[k + 1] - knot_pos[k]), 0.0, 1.0)
    w = u * u * (3 - 2 * u)
    w = w.reshape(w.shape + (1,) * (values.ndim - 1))
    return values[k] * (1 - w) + values[k + 1] * w


def _phase(n_frames: int, fps: float, period: float, jitter: float, rng) -> tuple[np.ndarray, int]:
    """Gait phase per frame (cycles, increasing), each cycle with its own duration."""
    n_cycles = int(n_frames / fps / period * 1.5) + 3
    durations = period * (1.0 + jitter * rng.uniform(-1, 1, n_cycles))
    edges = np.concatenate([[0.0], np.cumsum(durations)])
    t = np.arange(n_frames) / fps
    k = np.searchsorted(edges, t, side="right") - 1
    return k + (t - edges[k]) / durations[k], n_cycles


def _gait(n_frames, fps, rng, jog: bool) -> np.ndarray:
    period = 0.72 if jog else 1.1  # seconds per full gait cycle (two steps)
    phi, K = _phase(n_frames, fps, period, 0.06, rng)
    # Per-cycle amplitude multipliers, smoothly interpolated along the phase.
    amp = 1.0 + 0.08 * rng.uniform(-1, 1, (K + 1, 6))
    a = _smooth_knots(amp, np.arange(K + 1, dtype=float), phi)
    x = np.zeros((n_frames, N_DOF))
    hip_amp, hip_off = (32 * _DEG, 12 * _DEG) if jog else (21 * _DEG, 3 * _DEG)
    # Phases (fractions of the cycle from heel strike): peak hip flexion late in swing, peak
    # knee flexion in early swing, the knee straight again before the heel strikes.
    hip_peak, knee_peak, knee_w = (0.9, 0.66, 0.09) if jog else (0.93, 0.7, 0.075)
    knee_swing, knee_load, knee_base = (95 * _DEG, 30 * _DEG, 12 * _DEG) if jog else (58 * _DEG, 14 * _DEG, 4 * _DEG)
    arm_amp = (35 if jog else 18) * _DEG
    elbow_base = (85 if jog else 18) * _DEG
    for side, shift, sgn in (("r", 0.0, 1.0), ("l", 0.5, -1.0)):
        p = phi + shift
        # Hip flexion leads the cycle: maximal flexion near heel strike (phase 0).
        x[:, _D[f"{side}_hip_rx"]] = hip_off + hip_amp * a[:, 0] * np.cos(2 * math.pi * (p - hip_peak))
        knee = knee_base + knee_load * a[:, 1] * _bump(p, 0.12, 0.06) + knee_swing * a[:, 2] * _bump(p, knee_peak, knee_w)
        x[:, _D[f"{side}_knee_rx"]] = -knee
        x[:, _D[f"{side}_hip_ry"]] = sgn * (-2 * _DEG + 3 * _DEG * np.cos(2 * math.pi * p))
        # The arm swings against its own side's leg.
        x[:, _D[f"{side}_shoulder_rx"]] = 3 * _DEG - arm_amp * a[:, 3] * np.cos(2 * math.pi * p)
        x[:, _D[f"{side}_shoulder_ry"]] = -sgn * 8 * _DEG
        x[:, _D[f"{side}_elbow_rx"]] = elbow_base + 0.5 * arm_amp * a[:, 4] * (1 - np.cos(2 * math.pi * p))
    x[:, _D["torso_rx"]] = -(10 if jog else 3) * _DEG
    x[:, _D["torso_rz"]] += 3 * _DEG * a[:, 5] * np.sin(2 * math.pi * phi)
    x[:, _D["torso_ry"]] = 2 * _DEG * np.sin(2 * math.pi * phi)
    x[:, _D["neck_rx"]] = (6 if jog else 2) * _DEG
    # Heading: a slowly wandering turn rate (at most a few degrees per second).
    t = np.arange(n_frames) / fps
    knots = np.arange(0.0, t[-1] + 4.0, 2.0)
    rate = _smooth_knots(rng.normal(0.0, 4 * _DEG, len(knots)), knots, t)
    x[:, _D["torso_rz"]] += np.cumsum(rate) / fps
    # The right foot pushes back (stance) from its peak hip flexion to its peak extension.
    return x, phi - (hip_peak - 1.0)


def _boxing(n_frames, fps, rng) -> np.ndarray:
    x = np.zeros((n_frames, N_DOF))
    t = np.arange(n_frames) / fps
    bounce = 2 * math.pi * t / 0.8
    # Guard stance: left foot forward, knees bent, fists by the chin.
    x[:, _D["l_hip_rx"]] = 22 * _DEG
    x[:, _D["r_hip_rx"]] = -6 * _DEG
    x[:, _D["l_hip_ry"]] = 8 * _DEG
    x[:, _D["r_hip_ry"]] = -8 * _DEG
    x[:, _D["l_knee_rx"]] = -(30 * _DEG + 4 * _DEG * np.sin(bounce))
    x[:, _D["r_knee_rx"]] = -(22 * _DEG + 4 * _DEG * np.sin(bounce))
    x[:, _D["torso_rx"]] = -8 * _DEG
    x[:, _D["torso_rz"]] = -15 * _DEG  # the right shoulder held back
    x[:, _D["neck_rz"]] = 12 * _DEG
    x[:, _D["neck_rx"]] = 8 * _DEG
    guard_sh, guard_el = 40 * _DEG, 125 * _DEG
    # The guard drifts: slow smooth wandering of the arms, head and torso (a few degrees).
    knots = np.arange(0.0, t[-1] + 1.0, 0.5)
    drift = _smooth_knots(rng.normal(0.0, 1.0, (len(knots), 9)), knots, t) * _DEG
    for side, sgn, k in (("r", 1.0, 0), ("l", -1.0, 3)):
        x[:, _D[f"{side}_shoulder_rx"]] = guard_sh + 5 * drift[:, k]
        x[:, _D[f"{side}_shoulder_ry"]] = sgn * 12 * _DEG + 4 * drift[:, k + 1]
        x[:, _D[f"{side}_shoulder_rz"]] = sgn * 10 * _DEG
        x[:, _D[f"{side}_elbow_rx"]] = guard_el + 6 * drift[:, k + 2]
    x[:, _D["neck_rx"]] += 4 * drift[:, 6]
    x[:, _D["neck_ry"]] += 3 * drift[:, 7]
    x[:, _D["torso_ry"]] += 3 * drift[:, 8]
    x[:, _D["torso_rx"]] += 2 * drift[:, 6]

    def profile(start, rise, hold, fall):
        u = t - start
        return np.where(u < 0, 0.0, np.where(u < rise, np.sin(0.5 * math.pi * np.clip(u / rise, 0, 1)) ** 2,
                        np.where(u < rise + hold, 1.0,
                                 np.cos(0.5 * math.pi * np.clip((u - rise - hold) / fall, 0, 1)) ** 2)))

    # Punches: jabs (left) and crosses (right) at random intervals, each with its own target
    # (height, line, reach); the elbow extends in ~0.11 s slightly ahead of the shoulder,
    # holds briefly and retracts in ~0.2 s.
    time = 0.4 + rng.uniform(0, 0.3)
    while time < t[-1]:
        side = "l" if rng.uniform() < 0.55 else "r"
        sgn = 1.0 if side == "r" else -1.0
        rise, hold, fall = rng.uniform(0.09, 0.13), rng.uniform(0.03, 0.07), rng.uniform(0.17, 0.25)
        lead = rng.uniform(0.01, 0.03)
        p_el = profile(time, rise, hold, fall)
        p_sh = profile(time + lead, rise, hold, fall)
        sh_target = rng.uniform(70, 95) * _DEG  # punch height
        el_target = rng.uniform(4, 20) * _DEG  # reach
        line = rng.uniform(0, 14) * _DEG  # towards the midline
        twist = rng.uniform(-15, 15) * _DEG
        x[:, _D[f"{side}_shoulder_rx"]] += (sh_target - guard_sh) * p_sh
        x[:, _D[f"{side}_elbow_rx"]] += (el_target - guard_el) * p_el
        x[:, _D[f"{side}_shoulder_ry"]] += sgn * line * p_sh
        x[:, _D[f"{side}_shoulder_rz"]] += twist * p_sh
        # A cross turns the torso left (rz > 0 brings the right shoulder forward), a jab less;
        # the other hand tightens its guard, the head slips off the line.
        x[:, _D["torso_rz"]] += (rng.uniform(15, 25) if side == "r" else rng.uniform(4, 10)) * _DEG * p_sh * sgn
        x[:, _D["torso_ry"]] += rng.uniform(0, 6) * _DEG * p_sh * sgn
        x[:, _D["neck_rz"]] -= rng.uniform(5, 15) * _DEG * p_sh * sgn
        other = "l" if side == "r" else "r"
        x[:, _D[f"{other}_elbow_rx"]] += rng.uniform(0, 10) * _DEG * p_sh
        x[:, _D["l_knee_rx" if side == "r" else "r_knee_rx"]] -= rng.uniform(0, 8) * _DEG * p_sh
        time += rise + hold + fall + rng.uniform(0.25, 0.8)
    return x


def _place_on_floor(x: np.ndarray, body: BodyDimensions, travel: bool, smooth_frames: float = 0.0) -> np.ndarray:
    """Pelvis height: the lower ankle on z = 0. With ``travel``, the pelvis moves so that the
    stance ankle does not slide; the stance ankle is the one moving backwards fastest relative
    to the pelvis along the heading (the model has no feet, so the lower ankle is not always the
    stance one: a real rear foot lengthens its leg by lifting the heel). The pelvis therefore
    never moves backwards while a foot pushes. The steps are smoothed over ``smooth_frames``
    (Gaussian sigma), trading a little foot slide for a smooth pelvis speed."""
    x = x.copy()
    x[:, 0:3] = 0.0
    ank = forward_kinematics(x, body).joints[:, [11, 14], :2]  # r_ankle, l_ankle relative to the pelvis
    x[:, 2] = -np.min(forward_kinematics(x, body).joints[:, [11, 14], 2], axis=1)
    if travel and len(x) > 1:
        step = ank[1:] - ank[:-1]  # (T-1, 2 feet, 2)
        heading = x[1:, 5]
        fwd = np.stack([-np.sin(heading), np.cos(heading)], axis=-1)
        stance = np.argmin(np.einsum("tfk,tk->tf", step, fwd), axis=1)
        push = -step[np.arange(len(stance)), stance]
        if smooth_frames > 0:
            push = gaussian_filter1d(push, smooth_frames, axis=0, mode="nearest")
        x[1:, 0:2] = np.cumsum(push, axis=0)
    return x


def generate(kind: str, n_frames: int, fps: float = 60.0, seed: int = 0, body: BodyDimensions | None = None) -> MocapClip:
    """A procedural motion clip of ``kind`` in {"walk", "jog", "box"}: ``n_frames`` at ``fps``,
    reproducible from ``seed``; poses inside :class:`JointLimits`, feet on the floor z = 0."""
    if kind not in KINDS:
        raise InputDataError(f"procedural motion: kind must be one of {KINDS}, got {kind!r}")
    if isinstance(n_frames, bool) or not isinstance(n_frames, (int, np.integer)) or n_frames < 1:
        raise InputDataError(f"procedural motion: n_frames must be a whole number >= 1, got {n_frames!r}")
    if not (isinstance(fps, (int, float)) and math.isfinite(fps) and fps > 0):
        raise InputDataError(f"procedural motion: fps must be positive, got {fps!r}")
    body = body or BodyDimensions()
    rng = np.random.default_rng(seed)
    if kind == "box":
        x = _boxing(int(n_frames), float(fps), rng)
    else:
        x, _ = _gait(int(n_frames), float(fps), rng, jog=(kind == "jog"))
    x = JointLimits().clamp(x)
    x = _place_on_floor(x, body, travel=(kind != "box"), smooth_frames=0.08 * fps)
    return MocapClip.from_poses(x, body, fps=fps, name=f"procedural-{kind}-seed{seed}")


__all__ = ["KINDS", "generate"]
