"""BVH (Biovision hierarchy) reading and writing.

The reader keeps the file's own units and axes (:class:`BvhMotion`); :func:`bvh_joints_world`
turns it into the project's 15 named joints in world millimetres, z up. The writer exports the
cylinder model's motion in a form Blender's importer shows upright and at the right scale
(metres, Y up, the BVH convention).

Conventions, as the format and Blender's importer use them:

* A joint's position channels, when present, replace its OFFSET (Bandai Namco files carry
  six channels on every joint, with positions equal to the offsets).
* Rotation channels compose in the order listed, intrinsically: ``Zrotation Xrotation
  Yrotation`` gives ``R = Rz @ Rx @ Ry`` (scipy ``from_euler("ZXY", ...)``), degrees.
* ``G_child = G_parent @ Trans(t_child) @ R_child``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from ..body import N_DOF, PART_DOF_SLICE, BodyDimensions
from ..errors import MocapFormatError

_POS = ("Xposition", "Yposition", "Zposition")
_ROT = ("Xrotation", "Yrotation", "Zrotation")

#: Rotation taking the BVH / Acclaim frame (Y up) to the project's world (z up): x stays,
#: y (up) -> z, z -> -y. A proper rotation (Rx(+90 deg)), so handedness is kept.
Y_UP_TO_Z_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


@dataclass
class BvhJoint:
    """One joint of the hierarchy. ``end_site`` is the End Site offset of a leaf, else None."""

    name: str
    parent: int
    offset: np.ndarray
    channels: tuple[str, ...]
    end_site: np.ndarray | None = None
    line: int = 0


@dataclass
class BvhMotion:
    """A BVH file as read: ``joints`` (parents before children), ``frames (T, C)`` with the
    channels of every joint in file order, ``frame_time`` seconds, in the file's units."""

    path: str
    joints: list[BvhJoint]
    frame_time: float
    frames: np.ndarray
    channel_start: list[int] = field(default_factory=list)

    @property
    def fps(self) -> float:
        return 1.0 / self.frame_time

    @property
    def n_frames(self) -> int:
        return int(self.frames.shape[0])

    def index(self, name: str) -> int:
        for i, j in enumerate(self.joints):
            if j.name == name:
                return i
        raise KeyError(name)

    def global_transforms(self) -> np.ndarray:
        """``(T, J, 4, 4)`` joint-to-file-frame transforms, file units."""
        T = self.n_frames
        out = np.zeros((T, len(self.joints), 4, 4))
        for k, j in enumerate(self.joints):
            start = self.channel_start[k]
            vals = self.frames[:, start:start + len(j.channels)]
            local = np.zeros((T, 4, 4))
            local[:, 3, 3] = 1.0
            local[:, :3, 3] = j.offset
            rot_axes, rot_cols = [], []
            for c, ch in enumerate(j.channels):
                if ch in _POS:
                    local[:, _POS.index(ch), 3] = vals[:, c]
                else:
                    rot_axes.append(ch[0])
                    rot_cols.append(c)
            if rot_axes:
                ang = np.deg2rad(vals[:, rot_cols])
                local[:, :3, :3] = Rotation.from_euler("".join(rot_axes).upper(), ang).as_matrix()
            else:
                local[:, :3, :3] = np.eye(3)
            out[:, k] = local if j.parent < 0 else out[:, j.parent] @ local
        return out

    def end_sites(self, transforms: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """End Site positions ``name -> (T, 3)`` keyed by the leaf joint's name, file units."""
        G = self.global_transforms() if transforms is None else transforms
        out = {}
        for k, j in enumerate(self.joints):
            if j.end_site is not None:
                out[j.name] = G[:, k, :3, :3] @ j.end_site + G[:, k, :3, 3]
        return out


class _Tokens:
    """Whitespace tokens with their line numbers, for error messages."""

    def __init__(self, path: str, lines: list[str]):
        self.path = path
        self.items: list[tuple[str, int]] = []
        for n, line in enumerate(lines, 1):
            for tok in line.split():
                self.items.append((tok, n))
        self.pos = 0
        self.last_line = len(lines)

    def error(self, reason: str, line: int | None = None) -> MocapFormatError:
        if line is None:
            line = self.items[self.pos][1] if self.pos < len(self.items) else self.last_line
        return MocapFormatError(f"{self.path}, line {line}: {reason}")

    def next(self, what: str) -> tuple[str, int]:
        if self.pos >= len(self.items):
            raise self.error(f"file ends early: expected {what}")
        tok = self.items[self.pos]
        self.pos += 1
        return tok

    def expect(self, word: str) -> int:
        tok, line = self.next(repr(word))
        if tok != word:
            raise self.error(f"expected {word!r}, found {tok!r}", line)
        return line

    def number(self, what: str) -> float:
        tok, line = self.next(what)
        try:
            v = float(tok)
        except ValueError:
            raise self.error(f"expected a number for {what}, found {tok!r}", line) from None
        if not math.isfinite(v):
            raise self.error(f"{what} is {tok}", line)
        return v

    def peek(self) -> str | None:
        return self.items[self.pos][0] if self.pos < len(self.items) else None


def _read_lines(path: Path) -> list[str]:
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise MocapFormatError(f"{path}: file not found") from None
    except OSError as exc:
        raise MocapFormatError(f"{path}: cannot read ({exc})") from None
    # Latin-1 decodes any byte; comments in some exports carry non-ASCII characters.
    return data.decode("latin-1").splitlines()


def _parse_joint(tok: _Tokens, joints: list[BvhJoint], parent: int, line: int, name: str) -> None:
    tok.expect("{")
    tok.expect("OFFSET")
    offset = np.array([tok.number(f"the OFFSET of {name}") for _ in range(3)])
    channels: tuple[str, ...] = ()
    if tok.peek() == "CHANNELS":
        tok.next("CHANNELS")
        count_tok, cline = tok.next("the channel count")
        if not (count_tok.isascii() and count_tok.isdigit()):
            raise tok.error(f"joint {name}: channel count {count_tok!r} is not a whole number", cline)
        chans = []
        for _ in range(int(count_tok)):
            ch, chl = tok.next(f"a channel name of {name}")
            if ch not in _POS + _ROT:
                raise tok.error(f"joint {name}: unknown channel {ch!r} (expected one of {_POS + _ROT})", chl)
            chans.append(ch)
        if len(set(chans)) != len(chans):
            raise tok.error(f"joint {name}: a channel is listed twice", cline)
        channels = tuple(chans)
    me = len(joints)
    joints.append(BvhJoint(name=name, parent=parent, offset=offset, channels=channels, line=line))
    while True:
        word, wline = tok.next(f"JOINT, End Site or '}}' in joint {name}")
        if word == "}":
            return
        if word == "JOINT":
            child, cl = tok.next("a joint name")
            _parse_joint(tok, joints, me, cl, child)
        elif word == "End":
            tok.expect("Site")
            tok.expect("{")
            tok.expect("OFFSET")
            joints[me].end_site = np.array([tok.number(f"the End Site OFFSET of {name}") for _ in range(3)])
            tok.expect("}")
        else:
            raise tok.error(f"unexpected {word!r} in joint {name}", wline)


def read_bvh(path) -> BvhMotion:
    """Read a BVH file. Raises :class:`MocapFormatError` naming the file, line and reason."""
    path = Path(path)
    lines = _read_lines(path)
    motion_line = next((i for i, l in enumerate(lines) if l.strip() == "MOTION"), None)
    if motion_line is None:
        raise MocapFormatError(f"{path}, line {len(lines)}: no MOTION section (truncated or not a BVH file)")
    tok = _Tokens(str(path), lines[:motion_line])
    tok.expect("HIERARCHY")
    tok.expect("ROOT")
    name, line = tok.next("the root joint's name")
    joints: list[BvhJoint] = []
    _parse_joint(tok, joints, -1, line, name)
    if tok.peek() is not None:
        raise tok.error(f"unexpected {tok.peek()!r} after the hierarchy (only one ROOT is supported)")
    starts, c = [], 0
    for j in joints:
        starts.append(c)
        c += len(j.channels)
    n_channels = c

    # MOTION: "Frames: N", "Frame Time: dt", then N lines of n_channels numbers.
    head = []
    i = motion_line + 1
    while len(head) < 2 and i < len(lines):
        if lines[i].strip():
            head.append((i + 1, lines[i].strip()))
        i += 1
    if len(head) < 2:
        raise MocapFormatError(f"{path}, line {len(lines)}: file ends before 'Frames:' and 'Frame Time:'")
    (fl, ftext), (tl, ttext) = head
    try:
        key, val = ftext.split(":", 1)
        assert key.strip() == "Frames"
        n_frames = int(val)
        assert n_frames >= 0
    except (ValueError, AssertionError):
        raise MocapFormatError(f"{path}, line {fl}: expected 'Frames: <count>', found {ftext!r}") from None
    try:
        key, val = ttext.split(":", 1)
        assert key.strip() == "Frame Time"
        frame_time = float(val)
        assert math.isfinite(frame_time) and frame_time > 0
    except (ValueError, AssertionError):
        raise MocapFormatError(f"{path}, line {tl}: expected 'Frame Time: <seconds>' (positive), found {ttext!r}") from None
    frames = np.zeros((n_frames, n_channels))
    f = 0
    while i < len(lines) and f < n_frames:
        text = lines[i]
        i += 1
        if not text.strip():
            continue
        parts = text.split()
        if len(parts) != n_channels:
            raise MocapFormatError(
                f"{path}, line {i}: frame {f + 1} has {len(parts)} values, the hierarchy has {n_channels} channels"
                + (" (the file looks truncated)" if i >= len(lines) else ""))
        try:
            row = np.array([float(p) for p in parts])
        except ValueError:
            bad = next(p for p in parts if not _is_float(p))
            raise MocapFormatError(f"{path}, line {i}: frame {f + 1}: {bad!r} is not a number") from None
        if not np.all(np.isfinite(row)):
            raise MocapFormatError(f"{path}, line {i}: frame {f + 1} has a non-finite value")
        frames[f] = row
        f += 1
    if f < n_frames:
        raise MocapFormatError(f"{path}, line {len(lines)}: file ends after {f} of {n_frames} frames (truncated)")
    rest = [k + 1 for k in range(i, len(lines)) if lines[k].strip()]
    if rest:
        raise MocapFormatError(f"{path}, line {rest[0]}: more frame lines than the {n_frames} the header announces")
    return BvhMotion(path=str(path), joints=joints, frame_time=frame_time, frames=frames, channel_start=starts)


def _is_float(s: str) -> bool:
    try:
        float(s)
        return True
    except ValueError:
        return False


# --- Naming schemes: which BVH joint is which of our 15 joints --------------------------------
#: For each supported naming scheme: our joint name -> BVH joint name, or (BVH leaf, "end") for an
#: End Site. ``head`` may be None: the top of the head is then estimated (see below).
BVH_SCHEMES: dict[str, dict[str, str | tuple[str, str] | None]] = {
    "hybridtrack": {
        "pelvis": "pelvis", "thorax": "thorax", "head": ("neck", "end"),
        "r_shoulder": "r_shoulder", "r_elbow": "r_elbow", "r_wrist": "r_wrist",
        "l_shoulder": "l_shoulder", "l_elbow": "l_elbow", "l_wrist": "l_wrist",
        "r_hip": "r_hip", "r_knee": "r_knee", "r_ankle": "r_ankle",
        "l_hip": "l_hip", "l_knee": "l_knee", "l_ankle": "l_ankle",
        "r_hand": ("r_wrist", "end"), "l_hand": ("l_wrist", "end"),
        "r_toe": ("r_ankle", "end"), "l_toe": ("l_ankle", "end"),
    },
    "bandai": {
        "pelvis": "Hips", "thorax": "Neck", "head": ("Head", "end"),
        "r_shoulder": "UpperArm_R", "r_elbow": "LowerArm_R", "r_wrist": "Hand_R",
        "l_shoulder": "UpperArm_L", "l_elbow": "LowerArm_L", "l_wrist": "Hand_L",
        "r_hip": "UpperLeg_R", "r_knee": "LowerLeg_R", "r_ankle": "Foot_R",
        "l_hip": "UpperLeg_L", "l_knee": "LowerLeg_L", "l_ankle": "Foot_L",
        "r_hand": ("Hand_R", "end"), "l_hand": ("Hand_L", "end"),
        "r_toe": "Toes_R", "l_toe": "Toes_L",
    },
    "cmu-bvh": {
        "pelvis": "Hips", "thorax": "Neck", "head": ("Head", "end"),
        "r_shoulder": "RightArm", "r_elbow": "RightForeArm", "r_wrist": "RightHand",
        "l_shoulder": "LeftArm", "l_elbow": "LeftForeArm", "l_wrist": "LeftHand",
        "r_hip": "RightUpLeg", "r_knee": "RightLeg", "r_ankle": "RightFoot",
        "l_hip": "LeftUpLeg", "l_knee": "LeftLeg", "l_ankle": "LeftFoot",
        "r_toe": "RightToeBase", "l_toe": "LeftToeBase",
    },
}

#: Head top, when the file's head End Site has zero length (Bandai Namco): this fraction of the
#: head joint's height above the feet, along the head bone's direction. An adult's skull base
#: to vertex is about 11 % of the standing height of the skull base (anthropometric tables give
#: head height 13 % of stature, of which the face below the skull base is about a fifth).
HEAD_TOP_FRACTION = 0.11


def detect_scheme(motion: BvhMotion) -> str:
    names = {j.name for j in motion.joints}
    for scheme, table in BVH_SCHEMES.items():
        needed = [v if isinstance(v, str) else v[0] for k, v in table.items() if v is not None]
        if all(n in names for n in needed):
            return scheme
    raise MocapFormatError(
        f"{motion.path}: unknown BVH skeleton (joints {sorted(names)}); supported namings: "
        f"{', '.join(BVH_SCHEMES)} (see hybridtrack.mocap.bvh.BVH_SCHEMES)")


def guess_units_to_mm(leg_length: float) -> float:
    """Millimetres per file unit, from the hip-to-ankle length in file units (a human leg is
    0.7 to 1.0 m): metres, centimetres or millimetres."""
    if leg_length < 5.0:
        return 1000.0
    if leg_length < 300.0:
        return 10.0
    return 1.0


def bvh_joints_world(motion: BvhMotion, mm_per_unit: float | None = None) -> tuple[np.ndarray, dict, float]:
    """The 15 named joints ``(T, 15, 3)`` and the extras, world mm z up, and the scale used."""
    scheme = BVH_SCHEMES[detect_scheme(motion)]
    if motion.n_frames == 0:
        raise MocapFormatError(f"{motion.path}: the MOTION section has no frames")
    with np.errstate(over="ignore", invalid="ignore"):  # huge offsets: refused below
        joints, extras, scale = _joints_world(motion, scheme, mm_per_unit)
    if not (np.all(np.isfinite(joints)) and all(np.all(np.isfinite(v)) for v in extras.values())):
        raise MocapFormatError(f"{motion.path}: joint positions overflow (OFFSET or position values too large)")
    return joints, extras, scale


def _joints_world(motion: BvhMotion, scheme: dict, mm_per_unit: float | None):
    from ..body import JOINT_NAMES

    G = motion.global_transforms()
    pos = G[:, :, :3, 3]
    ends = motion.end_sites(G)

    def get(key):
        src = scheme.get(key)
        if src is None:
            return None
        if isinstance(src, tuple):
            e = ends.get(src[0])
            k = motion.index(src[0])
            if e is None or np.linalg.norm(motion.joints[k].end_site) < 1e-9:
                return None
            return e
        return pos[:, motion.index(src)]

    raw = {name: get(name) for name in list(JOINT_NAMES) + ["r_hand", "l_hand", "r_toe", "l_toe"]}
    leg = float(np.median(np.linalg.norm(raw["r_hip"] - raw["r_knee"], axis=-1)
                          + np.linalg.norm(raw["r_knee"] - raw["r_ankle"], axis=-1)))
    scale = guess_units_to_mm(leg) if mm_per_unit is None else float(mm_per_unit)
    if raw["head"] is None:
        # Estimated head top: along the head bone (the neck joint -> head joint direction, as
        # the head rotates) from the head joint.
        hk = motion.index(scheme["head"][0])
        head_joint = pos[:, hk]
        bone_local = motion.joints[hk].offset if not motion.joints[hk].channels or "Xposition" not in motion.joints[hk].channels \
            else motion.frames[0, motion.channel_start[hk]:motion.channel_start[hk] + 3]
        # The head bone direction in world: the parent's rotation applied to the offset, then
        # turned like the head itself (the head's own rotation relative to its rest).
        direction = G[:, hk, :3, :3] @ bone_local
        direction /= np.maximum(np.linalg.norm(direction, axis=-1, keepdims=True), 1e-12)
        up = np.array([0.0, 1.0, 0.0])
        height = float(np.median(head_joint @ up - np.minimum(raw["r_ankle"] @ up, raw["l_ankle"] @ up))) + 0.04 * leg
        raw["head"] = head_joint + HEAD_TOP_FRACTION * height * direction
    joints = np.stack([raw[n] for n in JOINT_NAMES], axis=1) * scale @ Y_UP_TO_Z_UP.T
    extras = {k: raw[k] * scale @ Y_UP_TO_Z_UP.T for k in ("r_hand", "l_hand", "r_toe", "l_toe") if raw[k] is not None}
    return joints, extras, scale


# --- Writer ------------------------------------------------------------------------------------
_Z_UP_TO_Y_UP = Y_UP_TO_Z_UP.T


def _euler_channels(R: np.ndarray) -> np.ndarray:
    """``(T, 3, 3)`` rotations -> degrees for channels ``Zrotation Yrotation Xrotation``
    (``R = Rz @ Ry @ Rx``, intrinsic ZYX)."""
    return np.rad2deg(Rotation.from_matrix(R).as_euler("ZYX"))


def write_bvh(path, poses, body: BodyDimensions | None = None, fps: float = 60.0, *, units: str = "m") -> None:
    """Write the cylinder model's motion ``poses (T, 25)`` as BVH.

    Y up and metres by default, which Blender's importer (defaults: Y up, scale 1) shows upright
    at life size; ``units="cm"`` or ``"mm"`` for other tools. The hierarchy is the model's:
    pelvis (root, 6 channels) -> thorax (a fixed joint at the torso top) -> neck, shoulders;
    pelvis -> hips; every other joint has 3 rotation channels (knees and elbows only ever turn
    about x). Wrists and ankles are joints with an End Site towards the hand end and the toe.
    """
    body = body or BodyDimensions()
    poses = np.asarray(poses, dtype=np.float64)
    if poses.ndim != 2 or poses.shape[1] != N_DOF or poses.shape[0] == 0:
        raise MocapFormatError(f"{path}: poses must be (T, {N_DOF}) with T >= 1, got {poses.shape}")
    if not np.all(np.isfinite(poses)):
        raise MocapFormatError(f"{path}: poses contain non-finite values")
    if not (math.isfinite(fps) and fps > 0):
        raise MocapFormatError(f"{path}: fps must be positive, got {fps}")
    try:
        s = {"m": 1e-3, "cm": 0.1, "mm": 1.0}[units]
    except KeyError:
        raise MocapFormatError(f"{path}: units must be 'm', 'cm' or 'mm', got {units!r}") from None
    T = poses.shape[0]
    A = _Z_UP_TO_Y_UP
    L = body.lengths
    zero = np.zeros(3)
    top = np.array([0.0, 0.0, L[0]])
    # (name, parent name, offset in the parent's frame (mm, z up), part whose rotation it takes)
    layout = [
        ("pelvis", None, zero, 0),
        ("thorax", "pelvis", top, None),
        ("neck", "thorax", np.asarray(body.neck) - top, 9),
        ("r_shoulder", "thorax", np.asarray(body.r_shoulder) - top, 1),
        ("r_elbow", "r_shoulder", np.array([0, 0, -L[1]]), 2),
        ("r_wrist", "r_elbow", np.array([0, 0, -L[2]]), None),
        ("l_shoulder", "thorax", np.asarray(body.l_shoulder) - top, 3),
        ("l_elbow", "l_shoulder", np.array([0, 0, -L[3]]), 4),
        ("l_wrist", "l_elbow", np.array([0, 0, -L[4]]), None),
        ("r_hip", "pelvis", np.asarray(body.r_hip), 5),
        ("r_knee", "r_hip", np.array([0, 0, -L[5]]), 6),
        ("r_ankle", "r_knee", np.array([0, 0, -L[6]]), None),
        ("l_hip", "pelvis", np.asarray(body.l_hip), 7),
        ("l_knee", "l_hip", np.array([0, 0, -L[7]]), 8),
        ("l_ankle", "l_knee", np.array([0, 0, -L[8]]), None),
    ]
    ends = {
        "neck": np.array([0, 0, L[9]]),
        "r_wrist": np.array([0, 0, -1.75 * body.radii[2]]), "l_wrist": np.array([0, 0, -1.75 * body.radii[4]]),
        "r_ankle": np.array([0, 0.24 * L[6], -60.0]), "l_ankle": np.array([0, 0.24 * L[8], -60.0]),
    }
    children: dict[str, list[str]] = {}
    for name, parent, _, _ in layout:
        children.setdefault(parent, []).append(name)
    info = {name: (off, part) for name, _, off, part in layout}

    def fmt(v):
        return " ".join(f"{x:.6f}" for x in v)

    out = ["HIERARCHY"]

    def emit(name, depth):
        ind = "\t" * depth
        off, _ = info[name]
        out.append(f"{ind}{'ROOT' if depth == 0 else 'JOINT'} {name}")
        out.append(f"{ind}{{")
        out.append(f"{ind}\tOFFSET {fmt(A @ off * s)}")
        chans = "6 Xposition Yposition Zposition Zrotation Yrotation Xrotation" if depth == 0 else "3 Zrotation Yrotation Xrotation"
        out.append(f"{ind}\tCHANNELS {chans}")
        for c in children.get(name, []):
            emit(c, depth + 1)
        if name in ends:
            out.extend([f"{ind}\tEnd Site", f"{ind}\t{{", f"{ind}\t\tOFFSET {fmt(A @ ends[name] * s)}", f"{ind}\t}}"])
        out.append(f"{ind}}}")

    emit("pelvis", 0)
    cols = []
    for name, _, _, part in layout:
        if part is None:
            R = np.broadcast_to(np.eye(3), (T, 3, 3))
        else:
            start, count = PART_DOF_SLICE[part]
            ang = np.zeros((T, 3))
            ang[:, :count] = poses[:, start:start + count]
            R = Rotation.from_euler("xyz", ang).as_matrix()
        # The same rotation expressed in the Y-up file frame: A R A^T.
        Ry = A @ R @ A.T
        if name == "pelvis":
            cols.append(poses[:, 0:3] @ A.T * s)
        cols.append(_euler_channels(Ry))
    data = np.concatenate(cols, axis=1)
    out += ["MOTION", f"Frames: {T}", f"Frame Time: {1.0 / fps:.8f}"]
    out += [" ".join(f"{v:.6f}" for v in row) for row in data]
    Path(path).write_text("\n".join(out) + "\n")


__all__ = ["BvhJoint", "BvhMotion", "read_bvh", "write_bvh", "bvh_joints_world", "BVH_SCHEMES",
           "Y_UP_TO_Z_UP", "detect_scheme"]
