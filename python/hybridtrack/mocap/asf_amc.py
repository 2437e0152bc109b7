"""Acclaim ASF (skeleton) and AMC (motion) reading, as CMU and HDM05 write them.

Conventions (Acclaim's, as the CMU tools and Blender's importers use them):

* ASF ``direction`` (unit, in the global frame at rest) and ``length`` give each bone's rest
  vector; ``axis ax ay az XYZ`` the bone's local frame ``C`` (degrees), composed in the listed
  order: for ``XYZ``, ``C = Rz @ Ry @ Rx``.
* AMC values are the bone's ``dof`` angles in the bone's local frame; the bone's world rotation
  is ``M = M_parent @ C @ R(dof) @ C^-1`` (``R`` again in the axis order) and its end is
  ``start + length * M @ direction``; a bone starts where its parent ends.
* Lengths in ASF units: ``:units length 0.45`` means one unit is 1/0.45 inch, 0.056444 m.
  Y is up. AMC stores no frame rate (both databases record at 120 Hz).

Files may use CRLF line ends and Latin-1 characters in comments: both are accepted.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from ..errors import MocapFormatError
from .bvh import _read_lines  # one reader of mocap text files (latin-1, clear errors)

#: One ASF length unit at ``length 1.0``, in millimetres (the inch); ``:units length s``
#: scales it to 25.4 / s mm (0.45 -> 56.444 mm).
INCH_MM = 25.4
_DOF_NAMES = ("rx", "ry", "rz", "tx", "ty", "tz", "l")


@dataclass
class AsfBone:
    name: str
    direction: np.ndarray
    length: float
    axis: np.ndarray
    axis_order: str
    dofs: tuple[str, ...]
    parent: str | None = None
    line: int = 0

    @property
    def C(self) -> np.ndarray:
        return Rotation.from_euler(self.axis_order.lower(), np.deg2rad(self.axis)).as_matrix()


@dataclass
class AsfSkeleton:
    """An ASF file: ``bones`` by name (``root`` included, with zero length), ``children``."""

    path: str
    name: str
    length_scale: float
    angle_unit: str
    root_order: tuple[str, ...]
    root_axis: str
    root_position: np.ndarray
    root_orientation: np.ndarray
    bones: dict[str, AsfBone]
    children: dict[str, list[str]] = field(default_factory=dict)

    @property
    def mm_per_unit(self) -> float:
        return INCH_MM / self.length_scale

    def order(self) -> list[str]:
        """Bone names, parents before children."""
        out, stack = [], ["root"]
        while stack:
            b = stack.pop(0)
            out.append(b)
            stack = self.children.get(b, []) + stack
        return out


@dataclass
class AmcMotion:
    """An AMC file: ``values[bone] (T, n_dof)`` in the bone's dof order, degrees (or radians if
    the file says so), root translation in ASF units."""

    path: str
    skeleton: AsfSkeleton
    values: dict[str, np.ndarray]
    radians: bool = False

    @property
    def n_frames(self) -> int:
        return int(self.values["root"].shape[0])

    def global_frames(self) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray], dict[str, np.ndarray]]:
        """World rotations ``M (T,3,3)``, bone start and end points ``(T,3)`` per bone, in ASF
        units and axes (Y up)."""
        sk = self.skeleton
        T = self.n_frames
        conv = (lambda a: a) if self.radians else np.deg2rad
        M, start, end = {}, {}, {}
        root = self.values["root"]
        tr = np.tile(sk.root_position, (T, 1)).astype(np.float64)
        rot = np.zeros((T, 3))
        for c, ch in enumerate(sk.root_order):
            if ch[0] == "t":
                tr[:, "xyz".index(ch[1])] += root[:, c]
            else:
                rot[:, "xyz".index(ch[1])] = root[:, c]
        C = Rotation.from_euler(sk.root_axis.lower(), np.deg2rad(sk.root_orientation)).as_matrix()
        order_idx = ["xyz".index(a) for a in sk.root_axis.lower()]
        R = Rotation.from_euler(sk.root_axis.lower(), conv(rot[:, order_idx])).as_matrix()
        M["root"] = C @ R @ C.T
        start["root"] = end["root"] = tr
        for name in sk.order()[1:]:
            b = sk.bones[name]
            parent = b.parent
            Cb = b.C
            if b.dofs:
                ang = np.zeros((T, 3))
                vals = self.values[name]
                for c, d in enumerate(b.dofs):
                    ang[:, "xyz".index(d[1])] = vals[:, c]
                order_idx = ["xyz".index(a) for a in b.axis_order.lower()]
                Rb = Rotation.from_euler(b.axis_order.lower(), conv(ang[:, order_idx])).as_matrix()
                M[name] = M[parent] @ Cb @ Rb @ Cb.T
            else:
                M[name] = np.broadcast_to(M[parent], (T, 3, 3))
            start[name] = end[parent]
            end[name] = start[name] + b.length * (M[name] @ b.direction)
        return M, start, end





def _floats(path, n, parts, what):
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        raise MocapFormatError(f"{path}, line {n}: {what}: expected numbers, found {' '.join(parts)!r}") from None
    if not all(math.isfinite(v) for v in vals):
        raise MocapFormatError(f"{path}, line {n}: {what}: non-finite value")
    return vals


def read_asf(path) -> AsfSkeleton:
    """Read an ASF skeleton. Raises :class:`MocapFormatError` naming the file, line and reason."""
    path = Path(path)
    lines = _read_lines(path)
    section = None
    length_scale, angle_unit, name = 1.0, "deg", ""
    root_order: tuple[str, ...] = ("tx", "ty", "tz", "rx", "ry", "rz")
    root_axis, root_pos, root_ori = "XYZ", np.zeros(3), np.zeros(3)
    bones: dict[str, AsfBone] = {}
    children: dict[str, list[str]] = {}
    cur: dict | None = None
    in_limits = False
    seen_hier = False
    for n, raw in enumerate(lines, 1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        if line.startswith(":"):
            if cur is not None:
                raise MocapFormatError(f"{path}, line {n}: section {line.split()[0]} starts inside a bone's begin/end block")
            section = line.split()[0][1:]
            if section == "name" and len(line.split()) > 1:
                name = line.split()[1]
            continue
        parts = line.split()
        key = parts[0]
        if section == "units":
            if key == "length":
                length_scale = _floats(path, n, parts[1:2], "units length")[0]
                if length_scale <= 0:
                    raise MocapFormatError(f"{path}, line {n}: units length must be positive")
            elif key == "angle":
                angle_unit = parts[1] if len(parts) > 1 else ""
                if angle_unit not in ("deg", "rad"):
                    raise MocapFormatError(f"{path}, line {n}: angle unit {angle_unit!r} (expected deg or rad)")
        elif section == "root":
            if key == "order":
                root_order = tuple(p.lower() for p in parts[1:])
                if sorted(root_order) != sorted(("tx", "ty", "tz", "rx", "ry", "rz")):
                    raise MocapFormatError(f"{path}, line {n}: root order {parts[1:]} must list TX TY TZ RX RY RZ once each")
            elif key == "axis":
                root_axis = parts[1].upper() if len(parts) > 1 else ""
                if sorted(root_axis) != ["X", "Y", "Z"]:
                    raise MocapFormatError(f"{path}, line {n}: root axis {root_axis!r} is not an order of XYZ")
            elif key == "position":
                root_pos = np.array(_floats(path, n, parts[1:4], "root position"))
            elif key == "orientation":
                root_ori = np.array(_floats(path, n, parts[1:4], "root orientation"))
        elif section == "bonedata":
            if key == "begin":
                cur = {"line": n, "dof": ()}
                in_limits = False
            elif key == "end":
                if cur is None:
                    raise MocapFormatError(f"{path}, line {n}: 'end' without 'begin'")
                for req in ("name", "direction", "length", "axis"):
                    if req not in cur:
                        raise MocapFormatError(f"{path}, line {cur['line']}: bone block has no {req!r}")
                d = np.asarray(cur["direction"])
                with np.errstate(over="ignore"):
                    norm = float(np.linalg.norm(d))
                if norm < 1e-12 or not math.isfinite(norm):
                    raise MocapFormatError(f"{path}, line {cur['line']}: bone {cur['name']} has a zero (or overflowing) direction")
                bones[cur["name"]] = AsfBone(cur["name"], d / norm, cur["length"], np.asarray(cur["axis"]),
                                             cur["axis_order"], cur["dof"], line=cur["line"])
                cur = None
            elif cur is None:
                raise MocapFormatError(f"{path}, line {n}: {key!r} outside a begin/end block")
            elif key == "name":
                if len(parts) != 2:
                    raise MocapFormatError(f"{path}, line {n}: name needs one word, found {len(parts) - 1}")
                cur["name"] = parts[1]
            elif key == "id":
                pass
            elif key == "direction":
                cur["direction"] = _floats(path, n, parts[1:4], "direction")
                if len(cur["direction"]) != 3:
                    raise MocapFormatError(f"{path}, line {n}: direction needs 3 numbers")
            elif key == "length":
                if len(parts) != 2:
                    raise MocapFormatError(f"{path}, line {n}: length needs one number")
                cur["length"] = _floats(path, n, parts[1:2], "length")[0]
            elif key == "axis":
                if len(parts) != 5 or sorted(parts[4].upper()) != ["X", "Y", "Z"]:
                    raise MocapFormatError(f"{path}, line {n}: axis must be three angles and an order like XYZ")
                cur["axis"] = _floats(path, n, parts[1:4], "axis")
                cur["axis_order"] = parts[4].upper()
            elif key == "dof":
                dofs = tuple(p.lower() for p in parts[1:])
                for d in dofs:
                    if d not in ("rx", "ry", "rz"):
                        raise MocapFormatError(f"{path}, line {n}: dof {d!r} is not supported (only rx, ry, rz on bones)")
                cur["dof"] = dofs
            elif key == "limits" or in_limits:
                in_limits = True  # limits are informative; the body model has its own
            elif key == "bodymass" or key == "cofmass":
                pass
            else:
                raise MocapFormatError(f"{path}, line {n}: unknown bone entry {key!r}")
        elif section == "hierarchy":
            if key in ("begin", "end"):
                seen_hier = seen_hier or key == "begin"
                continue
            parent, kids = parts[0], parts[1:]
            for k in kids:
                if k not in bones:
                    raise MocapFormatError(f"{path}, line {n}: hierarchy names bone {k!r}, which :bonedata does not define")
                if bones[k].parent is not None:
                    raise MocapFormatError(f"{path}, line {n}: bone {k!r} has two parents")
                bones[k].parent = parent
            if parent != "root" and parent not in bones:
                raise MocapFormatError(f"{path}, line {n}: hierarchy names parent {parent!r}, which :bonedata does not define")
            children.setdefault(parent, []).extend(kids)
    if cur is not None:
        raise MocapFormatError(f"{path}, line {len(lines)}: file ends inside the bone block begun at line {cur['line']} (truncated)")
    if not bones:
        raise MocapFormatError(f"{path}, line {len(lines)}: no :bonedata bones (truncated or not an ASF file)")
    if not seen_hier or not children.get("root"):
        raise MocapFormatError(f"{path}, line {len(lines)}: no :hierarchy section rooted at 'root' (truncated?)")
    orphans = [b for b in bones.values() if b.parent is None]
    if orphans:
        raise MocapFormatError(f"{path}, line {orphans[0].line}: bone {orphans[0].name!r} is not in the :hierarchy")
    sk = AsfSkeleton(str(path), name, length_scale, angle_unit, root_order, root_axis, root_pos, root_ori, bones, children)
    return sk


def read_amc(path, skeleton: AsfSkeleton | str | Path) -> AmcMotion:
    """Read an AMC motion for ``skeleton`` (an :class:`AsfSkeleton` or the path of its ASF).
    Every frame must give every bone that has dofs, with the right number of values."""
    if not isinstance(skeleton, AsfSkeleton):
        skeleton = read_asf(skeleton)
    path = Path(path)
    lines = _read_lines(path)
    need = {"root": len(skeleton.root_order)}
    need.update({b.name: len(b.dofs) for b in skeleton.bones.values() if b.dofs})
    rows: dict[str, list] = {k: [] for k in need}
    radians = skeleton.angle_unit == "rad"
    frame = None
    frame_line = 0
    got: set[str] = set()

    def close(n):
        if frame is not None and got != set(need):
            missing = sorted(set(need) - got)
            raise MocapFormatError(
                f"{path}, line {n}: frame {frame} (from line {frame_line}) lacks bones {', '.join(missing)}"
                + (" (the file looks truncated)" if n >= len(lines) else ""))

    for n, raw in enumerate(lines, 1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        if line.startswith(":"):
            if line.upper().startswith(":RADIANS"):
                radians = True
            elif line.upper().startswith(":DEGREES"):
                radians = False
            continue
        parts = line.split()
        if len(parts) == 1 and parts[0].isdigit():
            close(n)
            num = int(parts[0])
            if frame is not None and num != frame + 1:
                raise MocapFormatError(f"{path}, line {n}: frame {num} follows frame {frame} (frames must be consecutive)")
            frame, frame_line, got = num, n, set()
            continue
        if frame is None:
            raise MocapFormatError(f"{path}, line {n}: {parts[0]!r} before the first frame number")
        bone = parts[0]
        if bone not in need:
            known = bone in skeleton.bones
            raise MocapFormatError(
                f"{path}, line {n}: bone {bone!r} " + ("has no dofs in " if known else "is not in ")
                + f"the skeleton {skeleton.path}")
        if bone in got:
            raise MocapFormatError(f"{path}, line {n}: bone {bone!r} appears twice in frame {frame}")
        vals = _floats(path, n, parts[1:], f"bone {bone}")
        if len(vals) != need[bone]:
            raise MocapFormatError(f"{path}, line {n}: bone {bone!r} needs {need[bone]} values, found {len(vals)}")
        rows[bone].append(vals)
        got.add(bone)
    close(len(lines))
    if frame is None:
        raise MocapFormatError(f"{path}, line {len(lines)}: no frames (truncated or not an AMC file)")
    values = {k: np.asarray(v, dtype=np.float64).reshape(len(v), need[k]) for k, v in rows.items()}
    return AmcMotion(str(path), skeleton, values, radians=radians)


#: Our 15 joints and the extras from the 31-bone CMU / HDM05 skeleton: (bone, "start" | "end").
ACCLAIM_JOINTS: dict[str, tuple[str, str]] = {
    "pelvis": ("root", "start"), "thorax": ("lowerneck", "start"), "head": ("head", "end"),
    "r_shoulder": ("rhumerus", "start"), "r_elbow": ("rhumerus", "end"), "r_wrist": ("rradius", "end"),
    "l_shoulder": ("lhumerus", "start"), "l_elbow": ("lhumerus", "end"), "l_wrist": ("lradius", "end"),
    "r_hip": ("rfemur", "start"), "r_knee": ("rfemur", "end"), "r_ankle": ("rtibia", "end"),
    "l_hip": ("lfemur", "start"), "l_knee": ("lfemur", "end"), "l_ankle": ("ltibia", "end"),
    "r_hand": ("rhand", "end"), "l_hand": ("lhand", "end"), "r_toe": ("rtoes", "end"), "l_toe": ("ltoes", "end"),
}


def amc_joints_world(motion: AmcMotion) -> tuple[np.ndarray, dict]:
    """The 15 named joints ``(T, 15, 3)`` and the extras, in world mm, z up."""
    from ..body import JOINT_NAMES
    from .bvh import Y_UP_TO_Z_UP

    sk = motion.skeleton
    missing = sorted({b for b, _ in ACCLAIM_JOINTS.values() if b != "root" and b not in sk.bones} - {"rhand", "lhand", "rtoes", "ltoes"})
    if missing:
        raise MocapFormatError(f"{sk.path}: the skeleton lacks bones {missing} that the 15 joints are taken from")
    with np.errstate(over="ignore", invalid="ignore"):  # huge lengths or offsets: refused below
        _, start, end = motion.global_frames()
        s = sk.mm_per_unit

        def point(key):
            bone, where = ACCLAIM_JOINTS[key]
            return (start if where == "start" else end)[bone] * s @ Y_UP_TO_Z_UP.T

        joints = np.stack([point(n) for n in JOINT_NAMES], axis=1)
        extras = {k: point(k) for k in ("r_hand", "l_hand", "r_toe", "l_toe") if ACCLAIM_JOINTS[k][0] in sk.bones}
    if not (np.all(np.isfinite(joints)) and all(np.all(np.isfinite(v)) for v in extras.values())):
        raise MocapFormatError(f"{motion.path}: joint positions overflow (lengths or translations of {sk.path} "
                               "or this motion are too large)")
    return joints, extras


__all__ = ["AsfBone", "AsfSkeleton", "AmcMotion", "read_asf", "read_amc", "amc_joints_world", "ACCLAIM_JOINTS", "INCH_MM"]
