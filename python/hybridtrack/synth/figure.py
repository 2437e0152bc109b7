"""The rendered person: primitives built around the clip's joints."""

from __future__ import annotations

import numpy as np

from ..body import JOINT_INDEX, JOINT_NAMES, N_JOINTS
from ..errors import InputDataError
from .primitives import HAIR, SHIRT, SHOES, SKIN, TROUSERS, Ellipsoid, Primitive, RoundCone, _frame, _unit  # noqa: F401


def body_scale(joints: np.ndarray) -> float:
    """A size factor for the body's girth: the clip's leg length over an 850 mm adult's.

    ``joints``: (T, 15, 3). Clamped to [0.75, 1.3] so that odd skeletons stay plausible.
    """
    j = np.asarray(joints, dtype=np.float64)
    legs = []
    for side in "rl":
        hip, knee, ankle = (j[:, JOINT_INDEX[f"{side}_{n}"]] for n in ("hip", "knee", "ankle"))
        legs.append(np.linalg.norm(hip - knee, axis=-1) + np.linalg.norm(knee - ankle, axis=-1))
    return float(np.clip(np.median(np.concatenate(legs)) / 850.0, 0.75, 1.3))


def body_primitives(joints, extras: dict | None = None, scale: float = 1.0) -> list[Primitive]:
    """The body surface at one instant, built around ``joints (15, 3)`` (order
    :data:`JOINT_NAMES`) and the optional landmarks ``extras`` (``r_hand``, ``l_hand``,
    ``r_toe``, ``l_toe`` -> (3,)); missing hands and feet are derived from the limbs.

    Radii are those of an adult (thigh 78 -> knee 52 mm, calf -> ankle 40, upper arm 46 -> elbow
    38 -> wrist 30), times ``scale``. All joints lie strictly inside the surface.
    """
    j = np.asarray(joints, dtype=np.float64)
    if j.shape != (N_JOINTS, 3) or not np.all(np.isfinite(j)):
        raise InputDataError(f"joints: expected ({N_JOINTS}, 3) finite values, got shape {j.shape}")
    extras = extras or {}
    s = float(scale)
    J = {name: j[i] for i, name in enumerate(JOINT_NAMES)}
    pelvis, thorax, head = J["pelvis"], J["thorax"], J["head"]
    spine = thorax - pelvis
    # Sources disagree on where "thorax" is (the cylinder model: the neck's base, CMU: mid-chest
    # below the shoulders), so the torso reaches at least 50 mm above the shoulders' midpoint.
    up = _unit(spine, (0.0, 0.0, 1.0))
    shoulder_mid = 0.5 * (J["r_shoulder"] + J["l_shoulder"])
    L = max(float(np.linalg.norm(spine)), float((shoulder_mid - pelvis) @ up) + 50.0 * s, 1.0)
    hips_frame = _frame(spine, J["r_hip"] - J["l_hip"])
    chest_frame = _frame(spine, J["r_shoulder"] - J["l_shoulder"])
    waist_frame = _frame(spine, (J["r_shoulder"] - J["l_shoulder"]) + (J["r_hip"] - J["l_hip"]))
    u = waist_frame[:, 2]
    forward = waist_frame[:, 1]
    shoulder_half = 0.5 * float(np.linalg.norm(J["r_shoulder"] - J["l_shoulder"]))
    hip_half = 0.5 * float(np.linalg.norm(J["r_hip"] - J["l_hip"]))

    prims: list[Primitive] = [
        # Torso: hips, waist and chest ellipsoids (right, forward, up semi-axes).
        Ellipsoid("hips", pelvis + 0.02 * L * u, hips_frame,
                  np.array([max(hip_half + 55 * s, 140 * s), 102 * s, 0.21 * L]), TROUSERS),
        Ellipsoid("waist", pelvis + 0.38 * L * u, waist_frame,
                  np.array([max(0.72 * shoulder_half, 118 * s), 95 * s, 0.23 * L]), SHIRT),
        Ellipsoid("chest", pelvis + 0.70 * L * u, chest_frame,
                  np.array([max(shoulder_half - 25 * s, 110 * s), 108 * s, 0.27 * L]), SHIRT),
    ]
    # Shoulder caps: from beside the neck out to each shoulder joint (the deltoid's sphere).
    for side in "rl":
        sh = J[f"{side}_shoulder"]
        top = pelvis + 0.94 * L * u
        inner = top + 0.3 * (sh - top)
        prims.append(RoundCone(f"{side}_shoulder", inner, sh, 60 * s, 52 * s, SHIRT))
    # Neck and head: the head's top sits 10 mm above the head joint (hair).
    head_dir = _unit(head - thorax, u)
    head_len = max(float(np.linalg.norm(head - thorax)), 1.0)
    sv = min(115 * s, 0.46 * head_len)
    head_frame = _frame(head_dir, np.cross(forward, head_dir))
    head_centre = head - (sv - 10 * s) * head_dir + 12 * s * head_frame[:, 1]
    prims.append(RoundCone("neck", pelvis + 0.9 * L * u, head_centre - 0.3 * sv * head_dir, 52 * s, 47 * s, SKIN))
    prims.append(Ellipsoid("head", head_centre, head_frame, np.array([76 * s, 96 * s, sv]), SKIN))
    # Arms and hands.
    for side in "rl":
        sh, el, wr = (J[f"{side}_{n}"] for n in ("shoulder", "elbow", "wrist"))
        prims.append(RoundCone(f"{side}_upper_arm", sh, el, 46 * s, 38 * s, SHIRT))
        prims.append(RoundCone(f"{side}_lower_arm", el, wr, 38 * s, 30 * s, SKIN))
        hand = extras.get(f"{side}_hand")
        hand = np.asarray(hand, dtype=np.float64) if hand is not None else wr + 85 * s * _unit(wr - el, -u)
        if np.linalg.norm(hand - wr) < 40 * s:  # a hand end too close to the wrist: lengthen it
            hand = wr + 70 * s * _unit(hand - wr, _unit(wr - el, -u))
        prims.append(RoundCone(f"{side}_hand", wr, hand, 31 * s, 27 * s, SKIN))
    # Legs and feet.
    for side in "rl":
        hp, kn, an = (J[f"{side}_{n}"] for n in ("hip", "knee", "ankle"))
        prims.append(RoundCone(f"{side}_upper_leg", hp, kn, 78 * s, 52 * s, TROUSERS))
        prims.append(RoundCone(f"{side}_lower_leg", kn, an, 52 * s, 40 * s, TROUSERS))
        down = _unit(an - kn, -u)
        toe = extras.get(f"{side}_toe")
        if toe is None:
            fw = forward - np.dot(forward, down) * down
            toe = an + 120 * s * _unit(fw, forward) + 50 * s * down
        toe = np.asarray(toe, dtype=np.float64)
        d = toe - an
        fw = _unit(d - np.dot(d, down) * down, forward)
        heel = an + 42 * s * down - 40 * s * fw
        prims.append(RoundCone(f"{side}_foot", heel, toe, 40 * s, 30 * s, SHOES))
    return prims
