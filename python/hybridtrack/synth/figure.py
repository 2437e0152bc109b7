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


def _limb(name: str, a: np.ndarray, b: np.ndarray, ra: float, rb: float, material: int, bulge: float) -> list[Primitive]:
    """A limb from ``a`` to ``b``: one round cone, or with ``bulge > 0`` two through a thicker
    middle (a muscle belly 40 % of the way down, radius ``(1 + bulge)`` times the radius a straight
    taper would have there), named ``name`` and ``name + "_2"``."""
    if bulge <= 0.0:
        return [RoundCone(name, a, b, ra, rb, material)]
    m = a + 0.4 * (b - a)
    rm = (1.0 + bulge) * (0.6 * ra + 0.4 * rb)
    return [RoundCone(name, a, m, ra, rm, material), RoundCone(name + "_2", m, b, rm, rb, material)]


def body_primitives(joints, extras: dict | None = None, scale: float = 1.0, build=None) -> list[Primitive]:
    """The body surface at one instant, built around ``joints (15, 3)`` (order
    :data:`JOINT_NAMES`) and the optional landmarks ``extras`` (``r_hand``, ``l_hand``,
    ``r_toe``, ``l_toe`` -> (3,)); missing hands and feet are derived from the limbs.

    Radii are those of an adult (thigh 78 -> knee 52 mm, calf -> ankle 40, upper arm 46 -> elbow
    38 -> wrist 30), times ``scale``, and changed by ``build`` (a
    :class:`hybridtrack.synth.builds.Build`: girths, belly, muscle bulges, trousers, skirt, shoes;
    its skeleton is the caller's business, :func:`hybridtrack.synth.builds.apply_build`). The
    default build gives the default figure exactly. All joints lie strictly inside the surface.
    """
    from .builds import BUILDS

    b = BUILDS["default"] if build is None else build
    ag, lg, tw, td, hd, ng, sh_f = b.arm_girth, b.leg_girth, b.torso_width, b.torso_depth, b.head, b.neck_girth, b.shoes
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
                  np.array([max(hip_half + 55 * s * tw, 140 * s * tw), 102 * s * td, 0.21 * L]), TROUSERS),
        Ellipsoid("waist", pelvis + 0.38 * L * u + 0.5 * b.belly * s * forward, waist_frame,
                  np.array([max(0.72 * shoulder_half, 118 * s) * tw, 95 * s * td + 0.5 * b.belly * s, 0.23 * L]), SHIRT),
        Ellipsoid("chest", pelvis + 0.70 * L * u, chest_frame,
                  np.array([max(shoulder_half - 25 * s, 110 * s) * tw, 108 * s * td, 0.27 * L]), SHIRT),
    ]
    # Shoulder caps: from beside the neck out to each shoulder joint (the deltoid's sphere).
    for side in "rl":
        sh = J[f"{side}_shoulder"]
        top = pelvis + 0.94 * L * u
        inner = top + 0.3 * (sh - top)
        prims.append(RoundCone(f"{side}_shoulder", inner, sh, 60 * s * ag, 52 * s * ag, SHIRT))
    # Neck and head: the head's top sits 10 mm above the head joint (hair).
    head_dir = _unit(head - thorax, u)
    head_len = max(float(np.linalg.norm(head - thorax)), 1.0)
    sv = min(115 * s * hd, 0.46 * head_len * hd)
    head_frame = _frame(head_dir, np.cross(forward, head_dir))
    head_centre = head - (sv - 10 * s) * head_dir + 12 * s * head_frame[:, 1]
    prims.append(RoundCone("neck", pelvis + 0.9 * L * u, head_centre - 0.3 * sv * head_dir, 52 * s * ng, 47 * s * ng, SKIN))
    prims.append(Ellipsoid("head", head_centre, head_frame, np.array([76 * s * hd, 96 * s * hd, sv]), SKIN))
    # Arms and hands.
    for side in "rl":
        sh, el, wr = (J[f"{side}_{n}"] for n in ("shoulder", "elbow", "wrist"))
        prims += _limb(f"{side}_upper_arm", sh, el, 46 * s * ag, 38 * s * ag, SHIRT, b.bulge)
        prims += _limb(f"{side}_lower_arm", el, wr, 38 * s * ag, 30 * s * ag, SKIN, b.bulge)
        hand = extras.get(f"{side}_hand")
        hand = np.asarray(hand, dtype=np.float64) if hand is not None else wr + 85 * s * _unit(wr - el, -u)
        if np.linalg.norm(hand - wr) < 40 * s:  # a hand end too close to the wrist: lengthen it
            hand = wr + 70 * s * _unit(hand - wr, _unit(wr - el, -u))
        prims.append(RoundCone(f"{side}_hand", wr, hand, 31 * s, 27 * s, SKIN))
    # Legs and feet.
    for side in "rl":
        hp, kn, an = (J[f"{side}_{n}"] for n in ("hip", "knee", "ankle"))
        flare = b.trousers_flare * s
        prims += _limb(f"{side}_upper_leg", hp, kn, 78 * s * lg, 52 * s * lg + 0.4 * flare, TROUSERS, b.bulge)
        prims += _limb(f"{side}_lower_leg", kn, an, 52 * s * lg + 0.4 * flare, 40 * s * lg + flare, TROUSERS, b.bulge)
        down = _unit(an - kn, -u)
        toe = extras.get(f"{side}_toe")
        if toe is None:
            fw = forward - np.dot(forward, down) * down
            toe = an + 120 * s * _unit(fw, forward) + 50 * s * down
        toe = np.asarray(toe, dtype=np.float64)
        d = toe - an
        fw = _unit(d - np.dot(d, down) * down, forward)
        # Larger shoes: thicker round the foot with the sole where it was, reaching farther.
        heel = an + (42 * s + 40 * s * (1.0 - sh_f)) * down - 40 * s * sh_f * fw
        toe = toe + (sh_f - 1.0) * 40 * s * fw
        prims.append(RoundCone(f"{side}_foot", heel, toe, 40 * s * sh_f, 30 * s * sh_f, SHOES))
    if b.skirt:
        # A skirt: a bell from the hips to just below the knees, following the thighs' middle.
        knees = 0.5 * (J["r_knee"] + J["l_knee"])
        drop = knees - pelvis
        skirt_frame = _frame(-drop, J["r_hip"] - J["l_hip"])
        prims.append(Ellipsoid("skirt", pelvis + 0.55 * drop, skirt_frame,
                               np.array([hip_half + 120 * s * tw, 150 * s * td, 0.62 * float(np.linalg.norm(drop))]),
                               TROUSERS))
    return prims
