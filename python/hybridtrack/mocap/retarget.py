"""Retargeting mocap joints to the 10-part cylinder model: body dimensions and 25-D poses.

The input is what every reader gives, the 15 named joints ``(T, 15, 3)`` in world mm z up (and
the toe tips, when known), so the same code serves BVH, ASF/AMC and any other source.

1. :func:`estimate_body`: part lengths are the medians of the joint-to-joint distances (exact
   bone lengths for rigid chains); the shoulder and hip attachment points are the medians of
   those joints in the torso frame; radii from the default model's proportions (limbs by
   their lengths, the torso by the stature).
2. Analytic poses: the torso frame from the pelvis -> thorax axis and the hip and shoulder lines;
   each limb's frame from its bone direction (local -z) and its bend plane (the elbow bends
   towards local +y, the knee towards -y); for a straight leg the foot (toe) direction fixes the
   twist, for a straight arm the torso's forward direction.
3. A few damped Gauss-Newton iterations of all frames at once on the joint residuals
   ``FK(x_t) - J_t`` (finite-difference Jacobian from batched Rust forward kinematics), with a
   weak pull towards the analytic pose (it settles the twist of straight limbs, which the joints
   do not determine) and projection onto :class:`JointLimits` after each step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from ..body import (
    DOF_INDEX, JOINT_INDEX, JOINT_NAMES, N_DOF, BodyDimensions, JointLimits, forward_kinematics,
)
from ..errors import InputDataError

_J = JOINT_INDEX
_DEFAULT = BodyDimensions()


@dataclass(frozen=True)
class RetargetError:
    """Model FK joints against the mocap joints, in mm: the mean and max over frames and joints,
    the mean per joint (order of ``JOINT_NAMES``), and the mean before least squares."""

    mean_mm: float
    max_mm: float
    per_joint_mean_mm: tuple[float, ...]
    analytic_mean_mm: float
    n_frames: int

    def __str__(self) -> str:
        worst = JOINT_NAMES[int(np.argmax(self.per_joint_mean_mm))]
        return (f"mean {self.mean_mm:.1f} mm, max {self.max_mm:.1f} mm over {self.n_frames} frames "
                f"(analytic {self.analytic_mean_mm:.1f} mm; worst joint {worst} "
                f"{max(self.per_joint_mean_mm):.1f} mm)")


def _unit(v):
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)


def _perp(v, d):
    """Component of ``v`` orthogonal to unit ``d`` (row-wise)."""
    return v - np.sum(v * d, axis=-1, keepdims=True) * d


def torso_frames(joints: np.ndarray) -> np.ndarray:
    """``(T, 3, 3)`` torso rotations (columns: right, forward, up) from the 15 joints."""
    j = joints
    z = _unit(j[:, _J["thorax"]] - j[:, _J["pelvis"]])
    across = (j[:, _J["r_hip"]] - j[:, _J["l_hip"]]) + (j[:, _J["r_shoulder"]] - j[:, _J["l_shoulder"]])
    x = _unit(_perp(across, z))
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=-1)


def estimate_body(joints: np.ndarray) -> BodyDimensions:
    """Body dimensions from mocap joints ``(T, 15, 3)`` mm (see the module notes)."""
    j = joints

    def seg(a, b):
        return float(np.median(np.linalg.norm(j[:, _J[a]] - j[:, _J[b]], axis=-1)))

    L0 = seg("thorax", "pelvis")
    lengths = (L0, seg("r_shoulder", "r_elbow"), seg("r_elbow", "r_wrist"), seg("l_shoulder", "l_elbow"),
               seg("l_elbow", "l_wrist"), seg("r_hip", "r_knee"), seg("r_knee", "r_ankle"),
               seg("l_hip", "l_knee"), seg("l_knee", "l_ankle"), seg("head", "thorax"))
    R0 = torso_frames(j)
    pel = j[:, _J["pelvis"]]

    def attach(name):
        local = np.einsum("tji,tj->ti", R0, j[:, _J[name]] - pel)
        return tuple(np.median(local, axis=0))

    rs, ls = attach("r_shoulder"), attach("l_shoulder")
    # Radii from the default model's proportions: each limb's radius scales with its length; the
    # torso's semi-axes with the stature (torso + head + leg), not with the shoulder span, since
    # skeletons place the shoulder joints anywhere from 10 to 23 cm from the midline.
    ratio = [lengths[k] / _DEFAULT.lengths[k] for k in range(10)]
    radii = [_DEFAULT.radii[k] * ratio[k] for k in range(10)]
    stature = (lengths[0] + lengths[9] + 0.5 * (lengths[5] + lengths[6] + lengths[7] + lengths[8])) / (
        _DEFAULT.lengths[0] + _DEFAULT.lengths[9] + _DEFAULT.lengths[5] + _DEFAULT.lengths[6])
    radii[0] = _DEFAULT.radii[0] * stature
    return BodyDimensions(
        lengths=lengths, radii=tuple(radii), torso_radius_y=_DEFAULT.torso_radius_y * stature,
        r_shoulder=rs, l_shoulder=ls, r_hip=attach("r_hip"), l_hip=attach("l_hip"), neck=(0.0, 0.0, L0),
    )


def _euler_in_limits(R: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """``R = Rz Ry Rx`` -> (rx, ry, rz), picking of the two Euler solutions the one that breaks
    the limits least (then the smaller angles)."""
    a = Rotation.from_matrix(R).as_euler("xyz")
    b = np.stack([a[:, 0] + np.pi, np.pi - a[:, 1], a[:, 2] + np.pi], axis=-1)
    b = (b + np.pi) % (2 * np.pi) - np.pi

    def cost(e):
        viol = np.sum(np.maximum(lo - e, 0) + np.maximum(e - hi, 0), axis=-1)
        return viol * 1e3 + np.sum(e * e, axis=-1) * 1e-3

    return np.where((cost(b) < cost(a))[:, None], b, a)


def analytic_poses(joints: np.ndarray, body: BodyDimensions, extras: dict | None = None,
                   limits: JointLimits | None = None) -> np.ndarray:
    """Closed-form 25-D poses ``(T, 25)`` from the joints (step 2 of the module notes)."""
    limits = limits or JointLimits()
    lo, hi = limits.lower_array, limits.upper_array
    j = joints
    T = j.shape[0]
    x = np.zeros((T, N_DOF))
    R0 = torso_frames(j)
    x[:, 0:3] = j[:, _J["pelvis"]]
    e0 = Rotation.from_matrix(R0).as_euler("xyz")
    e0[:, 2] = np.unwrap(e0[:, 2])
    x[:, 3:6] = e0
    to_local = lambda v: np.einsum("tji,tj->ti", R0, v)  # noqa: E731  torso-frame coordinates
    fwd_torso = np.broadcast_to(np.array([0.0, 1.0, 0.0]), (T, 3))

    def limb(base, mid, end, first, arm, toe=None):
        d = _unit(to_local(j[:, _J[mid]] - j[:, _J[base]]))
        f = _unit(to_local(j[:, _J[end]] - j[:, _J[mid]]))
        bend = _perp(f, d)
        if arm:
            ref = _perp(np.broadcast_to(np.array([0.0, 1.0, 0.5]), (T, 3)), d)
            y = bend + 0.05 * _unit(ref)
        else:
            ref = _perp(to_local(toe - j[:, _J[end]]), d) if toe is not None else _perp(fwd_torso, d)
            y = -bend + 0.3 * _unit(ref)
        zl = -d
        y = _unit(_perp(y, zl))
        xl = np.cross(y, zl)
        R = np.stack([xl, y, zl], axis=-1)
        x[:, first:first + 3] = _euler_in_limits(R, lo[first:first + 3], hi[first:first + 3])
        theta = np.arctan2(np.linalg.norm(np.cross(d, f), axis=-1), np.sum(d * f, axis=-1))
        x[:, first + 3] = theta if arm else -theta

    extras = extras or {}
    limb("r_shoulder", "r_elbow", "r_wrist", DOF_INDEX["r_shoulder_rx"], True)
    limb("l_shoulder", "l_elbow", "l_wrist", DOF_INDEX["l_shoulder_rx"], True)
    limb("r_hip", "r_knee", "r_ankle", DOF_INDEX["r_hip_rx"], False, extras.get("r_toe"))
    limb("l_hip", "l_knee", "l_ankle", DOF_INDEX["l_hip_rx"], False, extras.get("l_toe"))
    # Head: its axis (local +z) points at the head top; the face turned as the torso's front.
    zh = _unit(to_local(j[:, _J["head"]] - j[:, _J["thorax"]]))
    yh = _unit(_perp(fwd_torso, zh))
    Rh = np.stack([np.cross(yh, zh), yh, zh], axis=-1)
    k = DOF_INDEX["neck_rx"]
    x[:, k:k + 3] = _euler_in_limits(Rh, lo[k:k + 3], hi[k:k + 3])
    return x


def joint_errors(poses: np.ndarray, joints: np.ndarray, body: BodyDimensions) -> np.ndarray:
    """``(T, 15)`` distances in mm between the model's FK joints and ``joints``."""
    return np.linalg.norm(forward_kinematics(poses, body).joints - joints, axis=-1)


def refine_poses(poses: np.ndarray, joints: np.ndarray, body: BodyDimensions, *, iterations: int = 8,
                 anchor_mm_per_rad: float = 20.0, limits: JointLimits | None = None) -> np.ndarray:
    """Step 3: damped Gauss-Newton on ``sum ||FK(x_t) - J_t||^2 + w^2 ||x_t - x0_t||^2`` for all
    frames at once (``w = anchor_mm_per_rad`` on the angles, 0 on the translation)."""
    limits = limits or JointLimits()
    lo, hi = limits.lower_array, limits.upper_array
    x0 = limits.clamp(np.ascontiguousarray(poses))
    x = x0.copy()
    T = x.shape[0]
    target = joints.reshape(T, -1)
    w = np.full(N_DOF, anchor_mm_per_rad)
    w[0:3] = 0.0
    w[5] = 0.0  # the heading is as free as the position

    def residual(xx):
        r = forward_kinematics(xx, body).joints.reshape(T, -1) - target
        return np.concatenate([r, w * (xx - x0)], axis=1)

    r = residual(x)
    cost = np.sum(r * r, axis=1)
    lam = np.full(T, 1e-3)
    h = np.full(N_DOF, 1e-6)
    h[0:3] = 1e-3
    for _ in range(iterations):
        Jac = np.empty((T, r.shape[1], N_DOF))
        for k in range(N_DOF):
            xp = x.copy()
            xp[:, k] += h[k]
            Jac[:, :, k] = (residual(xp) - r) / h[k]
        JtJ = np.einsum("tik,til->tkl", Jac, Jac)
        Jtr = np.einsum("tik,ti->tk", Jac, r)
        diag = np.einsum("tkk->tk", JtJ)
        A = JtJ + (lam[:, None] * diag + 1e-9)[:, :, None] * np.eye(N_DOF)
        step = -np.linalg.solve(A, Jtr[:, :, None])[:, :, 0]
        xn = np.clip(x + step, lo, hi)
        rn = residual(xn)
        cn = np.sum(rn * rn, axis=1)
        better = cn < cost
        x = np.where(better[:, None], xn, x)
        r = np.where(better[:, None], rn, r)
        cost = np.where(better, cn, cost)
        lam = np.where(better, lam * 0.3, lam * 10.0)
    return x


def retarget(joints, extras: dict | None = None, *, body: BodyDimensions | None = None,
             iterations: int = 8, limits: JointLimits | None = None) -> tuple[np.ndarray, BodyDimensions, RetargetError]:
    """Retarget mocap ``joints (T, 15, 3)`` (world mm, z up; ``extras`` may give ``r_toe`` and
    ``l_toe``) to the cylinder model: ``(poses (T, 25), body, error)``. ``body`` defaults to
    :func:`estimate_body`; poses stay inside ``limits``."""
    joints = np.asarray(joints, dtype=np.float64)
    if joints.ndim != 3 or joints.shape[1:] != (len(JOINT_NAMES), 3) or joints.shape[0] == 0:
        raise InputDataError(f"retarget: joints must be (T, {len(JOINT_NAMES)}, 3) with T >= 1, got {joints.shape}")
    if not np.all(np.isfinite(joints)):
        raise InputDataError("retarget: joints contain non-finite values")
    body = body or estimate_body(joints)
    x_a = analytic_poses(joints, body, extras, limits)
    err_a = joint_errors(JointLimits().clamp(x_a) if limits is None else limits.clamp(x_a), joints, body)
    x = refine_poses(x_a, joints, body, iterations=iterations, limits=limits) if iterations > 0 else \
        (limits or JointLimits()).clamp(x_a)
    err = joint_errors(x, joints, body)
    figures = RetargetError(
        mean_mm=float(err.mean()), max_mm=float(err.max()),
        per_joint_mean_mm=tuple(float(v) for v in err.mean(axis=0)),
        analytic_mean_mm=float(err_a.mean()), n_frames=int(joints.shape[0]),
    )
    return x, body, figures


__all__ = ["RetargetError", "retarget", "estimate_body", "analytic_poses", "refine_poses", "torso_frames", "joint_errors"]
