"""Fuzz every reader of hybridtrack with mutated real files (and the Rust kernels through their
Python wrappers): each input must give the project's own error (``hybridtrack.errors``) or a
correct result; never another exception type, a warning, a panic or a hang.

    python bench/fuzz.py [--quick] [--per-target N] [--only NAME,...] [--out bench/results/fuzz.txt]

Inputs are drawn by Hypothesis (derandomised: the same inputs every run) as short programs of
mutations applied to a seed file: truncation, byte flips and insertions, deleted and duplicated
lines, numbers replaced by NaN, inf, 1e308, 1e999, huge integers or words, the text re-encoded
(UTF-16, UTF-32, a BOM, invalid UTF-8), empty files; for ``.npz`` files arrays replaced by NaN,
inf, huge values, other shapes, other dtypes (strings, objects: pickles), keys dropped; for JSON,
leaves replaced by NaN, Infinity, 1e400, strings, lists, nulls; for the kernels, arrays made
non-finite, huge, empty, of the wrong shape, dtype or layout.

Seeds: BVH, ASF and AMC are real takes from ``../shared/data/mocap`` (cut to a few frames so an
input reads in milliseconds); the calibration files, the model, ``body.json``,
``ground_truth.npz``, ``track.npz`` and ``frames.jsonl`` are written by hybridtrack itself.

Each input runs under a time limit (SIGALRM, ``--limit`` s); a native hang that the alarm cannot
interrupt is caught by ``faulthandler``'s watchdog, which dumps the stack and exits.
The suite's ``tests/test_fuzz.py`` runs a few hundred inputs through the same harness.
"""

from __future__ import annotations

import argparse
import faulthandler
import json
import re
import signal
import sys
import tempfile
import time
import traceback
import warnings
from collections import Counter, defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT / "python") not in sys.path:  # pragma: no cover - run as a script from a checkout
    sys.path.insert(0, str(ROOT / "python"))

from hybridtrack.errors import HybridTrackError  # noqa: E402

_TRACE = __import__("os").environ.get("FUZZ_TRACE")
MOCAP = (ROOT / "../shared/data/mocap").resolve()

# --- mutations -----------------------------------------------------------------------------------
NUMBERS = ["12.5", "-3", "1e3", "nan", "NaN", "inf", "-inf", "Infinity", "1e308", "-1e308", "1e999", "0", "-0", "1e-320",
           "99999999999999999999999999", "-99999999999999999999", "0x10", "1,5", "", "abc", "1.5.2", "--1", "\x00"]
_NUM_RE = re.compile(rb"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")
ENCODINGS = ["utf-16", "utf-16-le", "utf-32", "utf-8-sig", "cp1252-accents", "invalid-utf8"]

frac = st.floats(0.0, 1.0, allow_nan=False)
text_op = st.one_of(
    st.tuples(st.just("truncate"), frac),
    st.tuples(st.just("flip"), frac, st.integers(0, 255)),
    st.tuples(st.just("insert"), frac, st.binary(min_size=1, max_size=8)),
    st.tuples(st.just("delete_line"), frac),
    st.tuples(st.just("dup_line"), frac),
    st.tuples(st.just("number"), frac, st.sampled_from(NUMBERS)),
    st.tuples(st.just("number"), frac, st.sampled_from(NUMBERS)),
    st.tuples(st.just("token"), frac, st.text(max_size=6)),
    st.tuples(st.just("encode"), st.sampled_from(ENCODINGS)),
    st.tuples(st.just("empty")),
)
text_ops = st.lists(text_op, min_size=1, max_size=3)


def _at(n: int, f: float) -> int:
    return min(int(f * n), max(n - 1, 0))


def apply_text_ops(data: bytes, ops) -> bytes:
    """``data`` with the mutations ``ops`` applied in order (deterministic)."""
    for op in ops:
        kind = op[0]
        if kind == "truncate":
            data = data[:int(op[1] * len(data))]
        elif kind == "flip" and data:
            i = _at(len(data), op[1])
            data = data[:i] + bytes([op[2]]) + data[i + 1:]
        elif kind == "insert":
            i = int(op[1] * len(data))
            data = data[:i] + op[2] + data[i:]
        elif kind in ("delete_line", "dup_line"):
            lines = data.split(b"\n")
            i = _at(len(lines), op[1])
            lines[i:i + 1] = [] if kind == "delete_line" else [lines[i], lines[i]]
            data = b"\n".join(lines)
        elif kind == "number":
            hits = list(_NUM_RE.finditer(data))
            if hits:
                m = hits[_at(len(hits), op[1])]
                data = data[:m.start()] + op[2].encode() + data[m.end():]
        elif kind == "token":
            toks = list(re.finditer(rb"\S+", data))
            if toks:
                m = toks[_at(len(toks), op[1])]
                data = data[:m.start()] + op[2].encode("utf-8") + data[m.end():]
        elif kind == "encode":
            text = data.decode("latin-1")
            enc = op[1]
            if enc == "cp1252-accents":
                data = ("# caf\u00e9 \u00e9t\u00e9\n" + text).encode("cp1252", errors="replace")
            elif enc == "invalid-utf8":
                data = b"\xff\xfe\xc3(" + data
            else:
                data = text.encode(enc)
        elif kind == "empty":
            data = b""
    return data


ARRAY_KINDS = ["nan", "inf", "-inf", "huge", "1e200", "negative", "zero", "empty", "flat", "transpose", "drop_last",
               "add_axis", "scalar", "float32", "int", "bool", "str", "object", "complex", "bytes"]


def mutate_array(a, kind: str):
    """``a`` changed by ``kind``: non-finite, huge, empty, reshaped, retyped (objects pickle)."""
    a = np.array(a)
    if kind in ("nan", "inf", "-inf", "huge", "1e200", "negative", "zero"):
        b = np.array(a, dtype=np.float64) if a.dtype.kind in "iufb" else np.zeros(a.shape)
        v = {"nan": np.nan, "inf": np.inf, "-inf": -np.inf, "huge": 1e308, "1e200": 1e200, "negative": -1.0,
             "zero": 0.0}[kind]
        if b.size:
            b.flat[b.size // 2] = v if kind != "negative" else -abs(b.flat[b.size // 2]) - 1.0
        return b
    if kind == "empty":
        return np.zeros((0,) + a.shape[1:], dtype=a.dtype)
    if kind == "flat":
        return a.reshape(-1)
    if kind == "transpose":
        return a.T
    if kind == "drop_last":
        return a[..., :-1] if a.ndim else a
    if kind == "add_axis":
        return a[None]
    if kind == "scalar":
        return np.array(a.flat[0] if a.size else 0)
    if kind == "float32":
        with np.errstate(over="ignore"):
            return a.astype(np.float32) if a.dtype.kind in "iuf" else a
    if kind == "int":
        return a.astype(np.int64) if a.dtype.kind in "iuf" and np.all(np.isfinite(a)) else a
    if kind == "bool":
        return a.astype(bool) if a.dtype.kind in "iufb" else a
    if kind == "str":
        return a.astype(str)
    if kind == "object":
        return np.array([{"a": 1}, None], dtype=object)
    if kind == "complex":
        return a.astype(np.complex128) if a.dtype.kind in "iuf" else a
    if kind == "bytes":
        return np.frombuffer(b"\x00\x01garbage", dtype=np.uint8)
    raise ValueError(kind)


npz_op = st.one_of(
    st.tuples(st.just("array"), frac, st.sampled_from(ARRAY_KINDS)),
    st.tuples(st.just("array"), frac, st.sampled_from(ARRAY_KINDS)),
    st.tuples(st.just("drop"), frac),
    st.tuples(st.just("extra"), st.sampled_from(ARRAY_KINDS)),
)
npz_ops = st.one_of(
    st.lists(npz_op, min_size=1, max_size=3).map(lambda a: (a, [])),
    st.tuples(st.lists(npz_op, max_size=1), text_ops),   # bytes of the zip mutated too
)


def apply_npz_ops(arrays: dict, ops) -> dict:
    arrays = dict(arrays)
    for op in ops:
        keys = sorted(arrays)
        if op[0] == "array" and keys:
            k = keys[_at(len(keys), op[1])]
            arrays[k] = mutate_array(arrays[k], op[2])
        elif op[0] == "drop" and keys:
            del arrays[keys[_at(len(keys), op[1])]]
        elif op[0] == "extra":
            arrays["extra"] = mutate_array(np.ones(3), op[1])
    return arrays


def write_npz(path: Path, arrays: dict, text_ops_=()) -> None:
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)
    if text_ops_:
        path.write_bytes(apply_text_ops(path.read_bytes(), text_ops_))


JSON_VALUES = [float("nan"), float("inf"), float("-inf"), 1e308, -1.0, 0.0, "x", [], {}, None, True, [1.0, 2.0],
               "1e400", 10 ** 400]
json_op = st.one_of(
    st.tuples(st.just("leaf"), frac, st.sampled_from(range(len(JSON_VALUES)))),
    st.tuples(st.just("leaf"), frac, st.sampled_from(range(len(JSON_VALUES)))),
    st.tuples(st.just("drop"), frac),
)
json_ops = st.one_of(
    st.lists(json_op, min_size=1, max_size=3).map(lambda a: (a, [])),
    st.tuples(st.lists(json_op, max_size=1), text_ops),
)


def _leaves(obj, prefix=()):
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _leaves(v, prefix + (k,))
    elif isinstance(obj, list) and obj and not all(isinstance(v, (int, float)) for v in obj):
        for i, v in enumerate(obj):
            yield from _leaves(v, prefix + (i,))
    yield prefix


def apply_json_ops(obj, ops):
    obj = json.loads(json.dumps(obj))
    for op in ops:
        paths = [p for p in _leaves(obj) if p]
        if not paths:
            continue
        p = paths[_at(len(paths), op[1])]
        parent = obj
        for k in p[:-1]:
            parent = parent[k]
        if op[0] == "leaf":
            v = JSON_VALUES[op[2]]
            parent[p[-1]] = json.loads(v) if v == "1e400" else v
        elif isinstance(parent, dict):
            del parent[p[-1]]
        else:
            parent.pop(p[-1])
    return obj


def write_json(path: Path, obj, ops) -> None:
    jops, tops = ops
    path.write_bytes(apply_text_ops(json.dumps(apply_json_ops(obj, jops)).encode(), tops))


# --- targets ---------------------------------------------------------------------------------------

@dataclass
class Target:
    """A reader under test: ``write(dir, ops)`` lays the mutated input out and returns the path
    the error must name (or None); ``read(path)`` reads it and uses the result; it must raise a
    HybridTrackError or return; ``check(result)`` raises AssertionError if the result is wrong."""

    name: str
    strategy: object
    write: Callable
    read: Callable
    check: Callable = lambda r: None
    needs_mocap: bool = False


def _finite(a, what="result"):
    a = np.asarray(a)
    assert np.all(np.isfinite(a)), f"{what} has non-finite values"


def _cut_bvh(text: str, n_frames: int) -> str:
    head, motion = text.split("MOTION", 1)
    lines = motion.strip().splitlines()
    lines[0] = f"Frames: {n_frames}"
    return head + "MOTION\n" + "\n".join(lines[:2 + n_frames]) + "\n"


def _cut_amc(text: str, n_frames: int) -> str:
    out, frame = [], 0
    for line in text.splitlines():
        if line.strip().isdigit():
            frame = int(line.strip())
            if frame > n_frames:
                break
        out.append(line)
    return "\n".join(out) + "\n"


class Seeds:
    """The seed files, made once per process."""

    def __init__(self, work: Path):
        from hybridtrack import BodyDimensions, JOINT_NAMES, forward_kinematics
        from hybridtrack.cameras import Rig
        from hybridtrack.mocap.procedural import generate
        from hybridtrack.prior import VQPCAPrior

        self.work = work
        work.mkdir(parents=True, exist_ok=True)
        clip = generate("walk", 40, fps=60.0, seed=1)
        self.body = BodyDimensions()
        self.rig = Rig.default(3, (80, 60))
        rig_dir = work / "seed_rig"
        self.rig.save(rig_dir)
        self.intri = (rig_dir / "intri.yml").read_bytes()
        self.extri = (rig_dir / "extri.yml").read_bytes()
        self.rig.save_toml(work / "seed_calib.toml")
        self.toml = (work / "seed_calib.toml").read_bytes()
        prior = VQPCAPrior(n_regions=3, n_dims=2, max_iter=5, random_state=0).fit(clip.poses)
        prior.body = clip.body
        prior.save(work / "seed_model.npz")
        with np.load(work / "seed_model.npz", allow_pickle=False) as f:
            self.model = {k: f[k] for k in f.files}
        self.poses = clip.poses
        self.body_json = clip.body.to_dict()
        joints = forward_kinematics(clip.poses[:10], clip.body).joints
        self.gt = {"joints": joints, "joint_names": np.array(JOINT_NAMES), "fps": np.array(60.0),
                   "frames": np.arange(10), "poses": clip.poses[:10]}
        self.track = {"joints": joints, "joint_names": np.array(JOINT_NAMES), "pose": clip.poses[:10],
                      "frames": np.arange(3, 13), "distance": np.ones(10), "seconds": np.full(10, 0.05)}
        self.summary = {"body": clip.body.to_dict(), "fps": 60.0, "frames_done": 10}
        self.jsonl = "".join(json.dumps({"frame": i, "joints": joints[i].tolist(), "pose": clip.poses[i].tolist(),
                                         "distance": 1.0, "seconds": 0.05}) + "\n" for i in range(10)).encode()
        from hybridtrack.export import TrackData, write_trc

        write_trc(work / "seed.trc", TrackData(joints, np.arange(10), 60.0))
        from hybridtrack.mocap import write_bvh

        write_bvh(work / "seed_written.bvh", clip.poses[:5], clip.body, 60.0)   # End Sites, 3-channel joints
        self.bvh_written = (work / "seed_written.bvh").read_bytes()
        self.trc = (work / "seed.trc").read_bytes()
        self.have_mocap = (MOCAP / "walking").is_dir()
        if self.have_mocap:
            self.bvh = _cut_bvh((MOCAP / "walking/dataset-1_walk_normal_001.bvh").read_text(encoding="latin-1"), 6).encode("latin-1")
            self.asf = (MOCAP / "walking/07.asf").read_bytes()
            self.amc = _cut_amc((MOCAP / "walking/07_05.amc").read_text(encoding="latin-1"), 4).encode("latin-1")
            self.asf_crlf = (MOCAP / "jogging/HDM_bd.asf").read_bytes()
            from hybridtrack.mocap import read_asf

            (work / "seed_07.asf").write_bytes(self.asf)
            self.skeleton = read_asf(work / "seed_07.asf")


def targets(seeds: Seeds) -> list[Target]:
    from hybridtrack import BodyDimensions, forward_kinematics
    from hybridtrack.cameras import load_easymocap, load_toml
    from hybridtrack.export import export_track, read_track, read_trc
    from hybridtrack.geometry import distance_term, nearest_points
    from hybridtrack.mocap import amc_joints_world, bvh_joints_world, read_amc, read_asf, read_bvh
    from hybridtrack.prior import VQPCAPrior
    from hybridtrack.refine import RefineConfig, refine
    from hybridtrack.sequence import GroundTruth

    s = seeds
    out: list[Target] = []

    def text_target(name, seed_attr, suffix, read, check=lambda r: None, needs_mocap=False):
        def write(d: Path, ops):
            p = d / f"input{suffix}"
            p.write_bytes(apply_text_ops(getattr(s, seed_attr), ops))
            return p
        out.append(Target(name, text_ops, write, read, check, needs_mocap))

    def read_bvh_joints(p):
        m = read_bvh(p)
        j, extras, scale = bvh_joints_world(m)
        return j, extras

    def check_joints(r):
        j, extras = r
        assert j.ndim == 3 and j.shape[1:] == (15, 3), j.shape
        _finite(j, "joints")
        for v in extras.values():
            _finite(v, "extras")

    text_target("bvh", "bvh", ".bvh", read_bvh_joints, check_joints, True)
    text_target("bvh-written", "bvh_written", ".bvh", read_bvh_joints, check_joints)

    def read_asf_amc(p):
        sk = read_asf(p)
        (p.parent / "fixed.amc").write_bytes(s.amc)
        return amc_joints_world(read_amc(p.parent / "fixed.amc", sk))

    text_target("asf", "asf", ".asf", read_asf_amc, check_joints, True)
    text_target("asf-hdm05", "asf_crlf", ".asf", lambda p: read_asf(p), lambda sk: _finite([b.length for b in sk.bones.values()]), True)
    text_target("amc", "amc", ".amc", lambda p: amc_joints_world(read_amc(p, s.skeleton)), check_joints, True)

    def check_rig(rig):
        import numpy as _np
        for c in rig:
            _finite(c.project(_np.array([[0.0, 0.0, 900.0]])), "projection")

    def write_yml(d: Path, ops):
        which, tops = ops
        (d / "intri.yml").write_bytes(apply_text_ops(s.intri, tops) if which == "intri" else s.intri)
        (d / "extri.yml").write_bytes(apply_text_ops(s.extri, tops) if which == "extri" else s.extri)
        return d / f"{which}.yml"

    out.append(Target("easymocap-yml", st.tuples(st.sampled_from(["intri", "extri"]), text_ops), write_yml,
                      lambda p: load_easymocap(p.parent), check_rig))
    text_target("pose2sim-toml", "toml", ".toml", load_toml, check_rig)

    def write_model(d: Path, ops):
        p = d / "model.npz"
        write_npz(p, apply_npz_ops(s.model, ops[0]), ops[1])
        return p

    def use_model(p):
        prior = VQPCAPrior.load(p)
        regions = prior.assign(s.poses[:5])
        z = prior.encode(s.poses[:5], regions)
        return prior, regions, z

    def check_model(r):
        prior, regions, z = r
        M = prior.centers_.shape[0]
        assert np.all((regions >= 0) & (regions < M)), regions
        _finite(z, "encoding")
        np.random.default_rng(0).choice(M, p=prior.transmat_[regions[0]])   # the tracker samples from it

    out.append(Target("model-npz", npz_ops, write_model, use_model, check_model))

    def write_model_text(d: Path, ops):   # friction 5: any file given as the model
        p = d / "model.npz"
        p.write_bytes(apply_text_ops(json.dumps(s.body_json).encode(), ops))
        return p

    out.append(Target("model-as-text", text_ops, write_model_text, use_model, check_model))

    def write_body(d: Path, ops):
        p = d / "body.json"
        write_json(p, s.body_json, ops)
        return p

    def use_body(p):
        body = BodyDimensions.load(p)
        return forward_kinematics(s.poses[:3], body).joints

    out.append(Target("body-json", json_ops, write_body, use_body, lambda j: _finite(j, "joints")))

    def write_gt(d: Path, ops):
        p = d / "ground_truth.npz"
        write_npz(p, apply_npz_ops(s.gt, ops[0]), ops[1])
        return p

    def check_gt(gt):
        _finite(gt.joints, "joints")
        assert gt.fps > 0 and gt.frames.shape == (len(gt.joints),)
        if gt.poses is not None:
            _finite(gt.poses, "poses")

    out.append(Target("ground-truth-npz", npz_ops, write_gt, GroundTruth.load, check_gt))

    def write_track(d: Path, ops):
        (d / "summary.json").write_text(json.dumps(s.summary))
        p = d / "track.npz"
        write_npz(p, apply_npz_ops(s.track, ops[0]), ops[1])
        return p

    def use_track(p):
        t = read_track(p.parent)
        for to in ("trc", "c3d", "csv", "bvh"):
            export_track(t, to, p.parent / f"x.{to}")
        return t

    out.append(Target("track-npz", npz_ops, write_track, use_track))

    from hybridtrack.evaluate import evaluate_track, load_track

    def use_track_evaluate(p):   # what 'hybridtrack evaluate OUT' reads
        return evaluate_track(load_track(p.parent), {"joints": s.gt["joints"], "frames": np.arange(3, 13),
                                                     "poses": s.gt["poses"]})

    out.append(Target("evaluate-track-npz", npz_ops, write_track, use_track_evaluate,
                      lambda m: _finite([m.mpjpe_mm, m.rmse_mm], "metrics")))

    def write_summary(d: Path, ops):
        write_npz(d / "track.npz", s.track)
        p = d / "summary.json"
        write_json(p, s.summary, ops)
        return p

    out.append(Target("summary-json", json_ops, write_summary, use_track))

    def write_jsonl(d: Path, ops):
        p = d / "frames.jsonl"
        p.write_bytes(apply_text_ops(s.jsonl, ops))
        return p

    out.append(Target("frames-jsonl", text_ops, write_jsonl, lambda p: read_track(p.parent, fps=30.0)))
    text_target("trc", "trc", ".trc", read_trc)

    # The Rust entry points through their Python wrappers: one argument mutated.
    pose = s.poses[5].copy()
    pts = forward_kinematics(pose, s.body).joints.copy() + 5.0
    rng = np.random.default_rng(0)
    scene = np.concatenate([pts, rng.normal([0, 0, 900], 200, (40, 3))])
    normals = rng.normal(size=scene.shape)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    cfg = RefineConfig(max_iter=4)
    kernels = {
        "fk": (lambda a: forward_kinematics(a["poses"], BodyDimensions.from_array(a["body"])).joints,
               {"poses": s.poses[:4], "body": s.body.to_array()}),
        "nearest": (lambda a: nearest_points(a["pose"], a["points"], BodyDimensions.from_array(a["body"])),
                    {"pose": pose, "points": scene, "body": s.body.to_array()}),
        "distance": (lambda a: distance_term(a["poses"], a["points"], a["normals"], BodyDimensions.from_array(a["body"])),
                     {"poses": s.poses[:3], "points": scene, "normals": normals, "body": s.body.to_array()}),
        "refine": (lambda a: refine(a["poses"], a["points"], a["normals"], BodyDimensions.from_array(a["body"]), config=cfg),
                   {"poses": s.poses[:2], "points": scene, "normals": normals, "body": s.body.to_array()}),
    }
    kernel_op = st.tuples(frac, st.sampled_from(ARRAY_KINDS + ["list", "none", "strided"]))

    def kernel_target(name, fn, args):
        keys = sorted(args)

        def write(d: Path, ops):
            a = dict(args)
            for f, kind in ops:
                k = keys[_at(len(keys), f)]
                if kind == "list":
                    a[k] = np.asarray(a[k]).tolist()
                elif kind == "none":
                    a[k] = None
                elif kind == "strided":
                    v = np.asarray(a[k])
                    a[k] = np.repeat(v, 2, axis=0)[::2] if v.ndim else v
                else:
                    a[k] = mutate_array(a[k], kind)
            d.joinpath("args").write_text(repr(ops))
            return a

        def check(r):
            for v in (r if isinstance(r, tuple) else (r,)):
                v = np.asarray(v)
                assert not np.any(np.isnan(v)), "NaN in the result"

        out.append(Target(f"rust-{name}", st.lists(kernel_op, min_size=1, max_size=2), write, fn, check))

    for name, (fn, args) in kernels.items():
        kernel_target(name, fn, args)

    # The private core itself, bypassing the Python checks: Rust must re-check and never panic
    # (a PanicException is a BaseException, so it counts as a crash). pyo3's own argument
    # conversion may raise TypeError here (a float32 where float64 is declared): allowed for
    # the private module only.
    from hybridtrack import _core
    from hybridtrack.body import JointLimits

    lim = JointLimits()
    lower, upper = np.clip(lim.lower_array, -1e6, 1e6), np.clip(lim.upper_array, -1e6, 1e6)
    square = np.array([[-0.2, -0.2], [0.2, -0.2], [0.2, 0.2], [-0.2, 0.2]])
    cam = s.rig[0]
    core = {
        "fk": (lambda a: _core.forward_kinematics_batch(a["poses"], a["body"]),
               {"poses": s.poses[:3], "body": s.body.to_array()}),
        "nearest": (lambda a: _core.nearest_points(a["pose"], a["body"], a["points"]),
                    {"pose": pose, "body": s.body.to_array(), "points": scene}),
        "distance": (lambda a: _core.distance_terms(a["poses"], a["body"], a["points"], a["normals"],
                                                    _core.LikelihoodConfig(epsilon=float(a["eps"]), truncation=float(a["trunc"]),
                                                                           sigma=float(a["sigma"])), int(a["threads"])),
                     {"poses": s.poses[:2], "body": s.body.to_array(), "points": scene, "normals": normals,
                      "eps": 0.5, "trunc": 50.0, "sigma": 10.0, "threads": 1}),
        "refine": (lambda a: _core.refine_poses(a["poses"], a["body"], a["points"], a["normals"], a["lower"], a["upper"],
                                                _core.LikelihoodConfig(epsilon=float(a["eps"]), truncation=float(a["trunc"])),
                                                _core.RefineConfig(max_iter=int(a["iters"]), step=float(a["step"]),
                                                                   stiffness=5e-3), 1),
                   {"poses": s.poses[:2], "body": s.body.to_array(), "points": scene, "normals": normals,
                    "lower": lower, "upper": upper, "eps": 0.5, "trunc": 50.0, "iters": 3, "step": 1.0}),
        "hull": (lambda a: _core.hull_intervals(a["origin"], a["dirs"], a["R"], a["T"], a["vertices"],
                                                np.asarray(a["next"]).astype(np.int64) if np.asarray(a["next"]).dtype.kind in "iu" else a["next"],
                                                np.asarray(a["offsets"]).astype(np.int64) if np.asarray(a["offsets"]).dtype.kind in "iu" else a["offsets"],
                                                a["complement"], int(a["need"]), 1),
                 {"origin": cam.center, "dirs": rng.normal(size=(8, 3)), "R": np.asarray(cam.R)[None],
                  "T": np.asarray(cam.T)[None], "vertices": square, "next": np.array([1, 2, 3, 0]),
                  "offsets": np.array([0, 4]), "complement": np.array([False]), "need": 1}),
    }

    def core_target(name, fn, args):
        keys = sorted(args)

        def write(d: Path, ops):
            a = dict(args)
            for f, kind in ops:
                k = keys[_at(len(keys), f)]
                v = np.asarray(a[k])
                if kind == "int-out-of-range":
                    a[k] = np.full(v.shape, 10 ** 6, dtype=np.int64) if v.dtype.kind in "iu" else v
                elif kind == "negative-int":
                    a[k] = -np.ones(v.shape, dtype=np.int64) if v.dtype.kind in "iu" else v
                else:
                    a[k] = mutate_array(v, kind) if v.ndim else (mutate_array(v, kind) if kind in ("nan", "inf", "huge", "negative", "zero") else v)
                    if not v.ndim and kind in ("nan", "inf", "huge", "negative", "zero") and k not in ("eps", "trunc", "sigma", "step"):
                        a[k] = v  # whole-number scalars stay whole numbers
            return a

        def read(a):
            try:
                return fn(a)
            except (TypeError, ValueError, OverflowError) as exc:
                raise HybridTrackError(f"core refused: {exc}") from None

        out.append(Target(f"core-{name}", st.lists(st.tuples(frac, st.sampled_from(
            ARRAY_KINDS + ["int-out-of-range", "negative-int"])), min_size=1, max_size=2), write, read))

    for name, (fn, args) in core.items():
        core_target(name, fn, args)
    return out


# --- running ---------------------------------------------------------------------------------------

class Timeout(BaseException):
    """Raised by the alarm: not an Exception, so a reader's ``except Exception`` cannot eat it."""


def _alarm(signum, frame):
    raise Timeout()


@dataclass
class Outcome:
    counts: Counter = field(default_factory=Counter)              # (target, kind) -> n
    findings: dict = field(default_factory=lambda: defaultdict(list))  # (target, signature) -> [ops...]
    seconds: Counter = field(default_factory=Counter)

    @property
    def total(self) -> int:
        return sum(self.counts.values())

    def bad(self) -> int:
        return sum(n for (t, k), n in self.counts.items() if k not in ("ok", "error"))


def _drop_tracebacks(exc: BaseException | None) -> None:
    seen = set()
    while exc is not None and id(exc) not in seen:
        seen.add(id(exc))
        exc.__traceback__ = None
        exc = exc.__cause__ or exc.__context__


def run_one(target: Target, work: Path, ops, limit: float) -> tuple[str, str]:
    """Run one input: ('ok' | 'error' | 'unnamed' | 'crash' | 'wrong' | 'timeout', detail)."""
    d = Path(tempfile.mkdtemp(dir=work))
    where = None
    leaks: list[str] = []
    hook = sys.unraisablehook
    sys.unraisablehook = lambda u: leaks.append(f"{type(u.exc_value).__name__}: {u.exc_value}")
    if _TRACE:  # FUZZ_TRACE=FILE: each input's mutations, written before it runs (for native crashes)
        with open(_TRACE, "a") as fh:
            fh.write(f"{target.name} {ops!r}\n")
    signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, limit)
    # A native hang (inside Rust or OpenCV) does not return to Python for the alarm: the
    # watchdog thread dumps every stack and ends the process.
    faulthandler.dump_traceback_later(4 * limit + 10, exit=True)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            where = target.write(d, ops)
            result = target.read(where)
            target.check(result)
            del result     # an unclosed file warns when its last reference goes
        if leaks:
            return "leak", leaks[0][:160]
        return "ok", ""
    except Timeout:
        return "timeout", f"over {limit} s"
    except HybridTrackError as exc:
        _drop_tracebacks(exc)   # frees the frames, and an unclosed file in them warns now
        if leaks:
            return "leak", leaks[0][:160]
        if isinstance(where, Path) and where.name not in str(exc) and where.parent.name not in str(exc):
            return "unnamed", f"{type(exc).__name__}: {str(exc)[:160]}"
        return "error", ""
    except AssertionError as exc:
        return "wrong", f"{exc}"
    except BaseException as exc:  # noqa: BLE001 - the point: any other exception is a finding
        if isinstance(exc, (KeyboardInterrupt, SystemExit)):
            raise
        tb = traceback.extract_tb(exc.__traceback__)
        frame = next((f for f in reversed(tb) if "hybridtrack" in f.filename), tb[-1] if tb else None)
        where_ = f"{Path(frame.filename).name}:{frame.lineno}" if frame else "?"
        return "crash", f"{type(exc).__name__} at {where_}: {str(exc)[:160]}"
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        sys.unraisablehook = hook
        faulthandler.cancel_dump_traceback_later()
        for p in sorted(d.rglob("*"), reverse=True):
            p.unlink() if p.is_file() else p.rmdir()
        d.rmdir()


def fuzz(target: Target, n: int, work: Path, outcome: Outcome, limit: float = 5.0) -> None:
    """Run ``n`` Hypothesis-drawn inputs of ``target``, recording every outcome."""
    t0 = time.perf_counter()

    @settings(max_examples=n, derandomize=True, database=None, deadline=None, phases=[Phase.generate],
              suppress_health_check=list(HealthCheck))
    @given(ops=target.strategy)
    def one(ops):
        kind, detail = run_one(target, work, ops, limit)
        outcome.counts[(target.name, kind)] += 1
        if kind not in ("ok", "error"):
            key = (target.name, kind, re.sub(r"/tmp\S*", "<tmp>", detail))
            if len(outcome.findings[key]) < 3:
                outcome.findings[key].append(repr(ops)[:300])

    one()
    outcome.seconds[target.name] += time.perf_counter() - t0


def check_seed(target: Target, work: Path, limit: float = 5.0) -> None:
    """The unmutated seed must read correctly: else every mutation's error would say nothing."""
    if target.name == "model-as-text":   # a text file as the model: its seed is refused, as it must be
        return
    ops = ([], []) if target.strategy in (npz_ops, json_ops) else (("intri", []) if target.name == "easymocap-yml" else [])
    kind, detail = run_one(target, work, ops, limit)
    if kind != "ok":
        raise RuntimeError(f"the unmutated seed of {target.name} does not read: {kind} {detail}")


def run_all(n_per_target: int, work: Path, only=None, limit: float = 5.0, echo=print) -> Outcome:
    seeds = Seeds(work)
    outcome = Outcome()
    for t in targets(seeds):
        if only and t.name not in only:
            continue
        if t.needs_mocap and not seeds.have_mocap:
            echo(f"{t.name}: skipped (no real mocap at {MOCAP})")
            continue
        check_seed(t, work, limit)
        fuzz(t, n_per_target, work, outcome, limit)
        c = {k: v for (name, k), v in outcome.counts.items() if name == t.name}
        echo(f"{t.name:18s} {sum(c.values()):6d} inputs  " + "  ".join(f"{k} {v}" for k, v in sorted(c.items()))
             + f"  ({outcome.seconds[t.name]:.1f} s)")
    return outcome


def report(outcome: Outcome) -> str:
    lines = [f"inputs: {outcome.total}; project errors or correct results: {outcome.total - outcome.bad()}; "
             f"findings: {outcome.bad()}"]
    names = sorted({n for n, _ in outcome.counts})
    lines.append(f"{'target':18s} {'inputs':>7s} {'ok':>6s} {'error':>6s} {'other':>6s}   seconds")
    for n in names:
        c = {k: v for (t, k), v in outcome.counts.items() if t == n}
        other = sum(v for k, v in c.items() if k not in ("ok", "error"))
        lines.append(f"{n:18s} {sum(c.values()):7d} {c.get('ok', 0):6d} {c.get('error', 0):6d} {other:6d}   "
                     f"{outcome.seconds[n]:7.1f}")
    if outcome.findings:
        lines.append("")
        lines.append("findings (target, kind, detail; up to 3 inputs each):")
        for (t, kind, detail), examples in sorted(outcome.findings.items()):
            lines.append(f"- {t} {kind}: {detail}")
            for e in examples:
                lines.append(f"    {e}")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="60 inputs per target (a smoke run)")
    ap.add_argument("--per-target", type=int, default=None, help="inputs per target (default 600)")
    ap.add_argument("--only", default=None, help="comma-separated target names")
    ap.add_argument("--limit", type=float, default=5.0, help="seconds per input before it counts as a hang")
    ap.add_argument("--out", default=str(ROOT / "bench/results/fuzz.txt"))
    args = ap.parse_args(argv)
    n = args.per_target or (60 if args.quick else 600)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        outcome = run_all(n, Path(tmp), only=set(args.only.split(",")) if args.only else None, limit=args.limit)
        text = report(outcome)
        text += f"\n\n{outcome.total} inputs in {time.perf_counter() - t0:.0f} s ({n} per target, Hypothesis derandomised)\n"
    print(text)
    if not args.quick and not args.only:
        Path(args.out).write_text(text)
    return 1 if outcome.bad() else 0


if __name__ == "__main__":
    sys.exit(main())
