"""Check the Qualisys calibration reading (:func:`hybridtrack.cameras.load_qca`) on Pose2Sim's demo,
independently of the tracker.

    python bench/check_qca.py [--quick] [--cache DIR] [--out bench/results/calib16]

From the cached ``pose2sim==0.10.49`` wheel (``~/.cache/hybridtrack/pose2sim`` or the real-footage
bench's cache; else ``pip download --no-deps``; its files are extracted into ``bench/work/check_qca``,
git-ignored, never into the repository):

1. **Intrinsics against the checkerboards** (``calibration/intrinsics/int_camXX_img/*.jpg``, 7 per
   camera; the board of the demo's ``Config.toml``: 4 x 7 inner corners, 60 mm squares). Corners by
   ``cv2.findChessboardCornersSB`` (else ``findChessboardCorners`` + ``cornerSubPix``). (a) With the
   qca's ``K`` and distortion fixed, each board's pose by ``solvePnP`` + LM refinement: RMS
   reprojection error (px); also with the distortion left out and with it divided by 64 (Pose2Sim's
   reading). (b) ``cv2.calibrateCameraExtended`` on the same corners (k3 fixed at 0): its ``fx, fy,
   cx, cy``, their standard deviations, distortion and RMS.
2. **The frames' geometry**: image sizes of the intrinsics and extrinsics images against the videos';
   each video's first frame registered to the same camera's ``calibration/extrinsics/camXX_ext.png``
   (SIFT matches on the static scene, RANSAC affine): scale and offset per axis, and the dark rows at
   the frame's top and bottom (letterbox bars).
3. **Which camera disagrees** (a diagnostic): per camera, the principal-point shift that minimises
   the cyan cap's epipolar tangency error (:func:`epipolar_tangency`: frontier points, which on
   exact silhouettes a viewpoint cannot bias, unlike a centroid) of the pairs it is in, fitted on the take's first half.
4. **Multi-view effect** of reading the 1080-wide videos with the window's ``K`` (before) or with
   ``K`` mapped to the letterboxed frame (``load_qca(..., frame_sizes=...)``, after), and of the
   diagnostic's shift of the camera it helps most: the cap's epipolar tangency on the take's
   second half (held out from the fit), its centroid triangulated and reprojected
   (``bench/real_footage.py``'s ``cap_triangulation``), and on masks that do not depend on the
   calibration (the background estimated from the take, ``hybridtrack.background.fit_from_take``,
   then subtraction; every 5th frame) the masks' multi-view agreement
   (``MultiViewConsistency.reprojection_iou``, the real-footage bench's setting: 25 mm voxels, 8 px
   slack at 480 px; and a fine one: 15 mm, 2 px at 960 px) and the visual hull's point count. All
   at half resolution. ``--quick``: frames 0-49 (fit 0-24, held out 25-49), masks every 10th.

Writes ``<out>.md`` and ``<out>.json``; a hand-written section of ``<out>.md`` from ``## What this
shows`` on is kept when the file is written again.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "python"))
sys.path.insert(0, str(ROOT / "bench"))

WHEEL = "pose2sim==0.10.49"
DEMO = "Pose2Sim/Demo_SinglePerson/"
CAMERAS = ("cam01", "cam02", "cam03", "cam04")
BOARD = (4, 7)  # inner corners, Config.toml's intrinsics_corners_nb
SQUARE_MM = 60.0  # Config.toml's intrinsics_square_size


def fetch(cache: Path) -> Path:
    """The demo's folder extracted from the wheel into ``cache`` (calibration/ and videos/)."""
    demo = cache / "Demo_SinglePerson"
    if (demo / "calibration" / "Calib.qca.txt").is_file() and all((demo / "videos" / f"{c}.mp4").is_file() for c in CAMERAS):
        return demo
    cache.mkdir(parents=True, exist_ok=True)
    places = [Path.home() / ".cache" / "hybridtrack" / "pose2sim", ROOT / "bench" / "work" / "real_footage", cache]
    wheels = [w for p in places for w in sorted(p.glob("pose2sim-0.10.49-*.whl"))]
    if not wheels:
        subprocess.run([sys.executable, "-m", "pip", "download", WHEEL, "--no-deps", "-d", str(cache), "-q"], check=True)
        wheels = sorted(cache.glob("pose2sim-0.10.49-*.whl"))
    with zipfile.ZipFile(wheels[0]) as z:
        for member in z.namelist():
            if member.startswith(DEMO + "calibration/") or member.startswith(DEMO + "videos/") or member == DEMO + "Config.toml":
                z.extract(member, cache / "_wheel")
    if demo.exists():  # a partial extraction
        shutil.rmtree(demo)
    (cache / "_wheel" / DEMO).rename(demo)
    return demo


def board_corners(path: Path):
    """The board's 28 inner corners ``(28, 1, 2)`` float32 in image ``path``, or ``None``."""
    g = cv2.cvtColor(cv2.imread(str(path)), cv2.COLOR_BGR2GRAY)
    ok, c = cv2.findChessboardCornersSB(g, BOARD, cv2.CALIB_CB_EXHAUSTIVE + cv2.CALIB_CB_ACCURACY)
    if not ok:
        ok, c = cv2.findChessboardCorners(g, BOARD, cv2.CALIB_CB_ADAPTIVE_THRESH + cv2.CALIB_CB_NORMALIZE_IMAGE)
        if ok:
            c = cv2.cornerSubPix(g, c, (11, 11), (-1, -1), (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 100, 1e-4))
    return c.astype(np.float32).reshape(-1, 1, 2) if ok else None


def _object_points() -> np.ndarray:
    obj = np.zeros((BOARD[0] * BOARD[1], 3), np.float32)
    obj[:, :2] = np.mgrid[0:BOARD[0], 0:BOARD[1]].T.reshape(-1, 2) * SQUARE_MM
    return obj


def rms_with_fixed_intrinsics(K: np.ndarray, dist: np.ndarray, corners: list) -> tuple[float, list]:
    """RMS reprojection error (px) of ``corners`` with ``K, dist`` fixed, each board's pose fitted
    (``solvePnP`` then Levenberg-Marquardt); and the per-image RMS."""
    obj = _object_points()
    sq = []
    for c in corners:
        _, rv, tv = cv2.solvePnP(obj, c, K, dist)
        rv, tv = cv2.solvePnPRefineLM(obj, c, K, dist, rv, tv)
        pr, _ = cv2.projectPoints(obj, rv, tv, K, dist)
        sq.append(((pr - c) ** 2).sum(-1).ravel())
    return float(np.sqrt(np.concatenate(sq).mean())), [float(np.sqrt(s.mean())) for s in sq]


def check_intrinsics(demo: Path, rig) -> dict:
    out = {}
    obj = _object_points()
    for cam in rig:
        paths = sorted((demo / "calibration" / "intrinsics" / f"int_{cam.name}_img").glob("*.jpg"))
        sizes = sorted({cv2.imread(str(p)).shape[1::-1] for p in paths})
        found = [(p.name, board_corners(p)) for p in paths]
        corners = [c for _, c in found if c is not None]
        K, dist = np.asarray(cam.K, float), np.asarray(cam.dist, float)
        rms, per = rms_with_fixed_intrinsics(K, dist, corners)
        rms0, _ = rms_with_fixed_intrinsics(K, np.zeros(5), corners)
        rms64, _ = rms_with_fixed_intrinsics(K, dist / 64.0, corners)
        size = tuple(int(v) for v in sizes[0])
        r, K2, d2, _, _, sd, _, _ = cv2.calibrateCameraExtended([obj] * len(corners), corners, size, None, None,
                                                                flags=cv2.CALIB_FIX_K3)
        out[cam.name] = {
            "images": len(paths), "boards_found": len(corners),
            "missed": [n for n, c in found if c is None], "image_sizes": [list(s) for s in sizes],
            "qca": {"fx": K[0, 0], "fy": K[1, 1], "cx": K[0, 2], "cy": K[1, 2], "dist": dist.tolist(),
                    "rms_px": rms, "rms_per_image_px": per, "rms_without_distortion_px": rms0,
                    "rms_distortion_over_64_px": rms64},
            "boards": {"fx": K2[0, 0], "fy": K2[1, 1], "cx": K2[0, 2], "cy": K2[1, 2],
                       "sd": sd.ravel()[:4].tolist(), "dist": d2.ravel().tolist(), "rms_px": float(r)},
        }
    return out


def _first_frame(video: Path) -> np.ndarray:
    cap = cv2.VideoCapture(str(video))
    ok, img = cap.read()
    cap.release()
    if not ok:
        raise SystemExit(f"{video}: cannot read a frame")
    return img


def check_geometry(demo: Path) -> dict:
    """Per camera: the video's size, and its first frame registered to ``camXX_ext.png``."""
    sift = cv2.SIFT_create(4000)
    out = {}
    for name in CAMERAS:
        frame = _first_frame(demo / "videos" / f"{name}.mp4")
        ext = cv2.imread(str(demo / "calibration" / "extrinsics" / f"{name}_ext.png"))
        g1, g2 = (cv2.cvtColor(i, cv2.COLOR_BGR2GRAY) for i in (frame, ext))
        k1, d1 = sift.detectAndCompute(g1, None)
        k2, d2 = sift.detectAndCompute(g2, None)
        good = [a for a, b in cv2.BFMatcher().knnMatch(d1, d2, k=2) if a.distance < 0.7 * b.distance]
        p = np.float64([k1[a.queryIdx].pt for a in good])
        q = np.float64([k2[a.trainIdx].pt for a in good])
        _, inl = cv2.estimateAffine2D(p, q, ransacReprojThreshold=1.0)
        inl = inl.ravel().astype(bool)
        ax = np.polyfit(p[inl, 0], q[inl, 0], 1)  # ext_x = a x + b
        ay = np.polyfit(p[inl, 1], q[inl, 1], 1)
        rows = g1.astype(float).mean(axis=1)
        dark = rows < 10
        out[name] = {"video_size": [g1.shape[1], g1.shape[0]], "ext_size": [g2.shape[1], g2.shape[0]],
                     "matches": int(len(good)), "inliers": int(inl.sum()),
                     "ext_x_from_video": [float(ax[0]), float(ax[1])], "ext_y_from_video": [float(ay[0]), float(ay[1])],
                     "residual_px": float(np.median(np.hypot(q[inl, 0] - np.polyval(ax, p[inl, 0]),
                                                             q[inl, 1] - np.polyval(ay, p[inl, 1])))),
                     "dark_rows_top": int(np.argmin(dark)) if dark[0] else 0,
                     "dark_rows_bottom": int(np.argmin(dark[::-1])) if dark[-1] else 0}
    return out


class _Take:
    """The demo's frames in memory at ``scale`` (duck-types what ``cap_triangulation`` reads)."""

    def __init__(self, demo: Path, rig, n: int, scale: float = 1.0):
        self.rig, self.scale, self.frames = rig, scale, {}
        for name in rig.names:
            cap = cv2.VideoCapture(str(demo / "videos" / f"{name}.mp4"))
            fs = []
            for _ in range(n):
                ok, img = cap.read()
                if not ok:
                    break
                fs.append(img if scale == 1.0 else cv2.resize(img, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA))
            cap.release()
            self.frames[name] = fs
        self.n_frames = min(len(v) for v in self.frames.values())

    def with_rig(self, rig) -> "_Take":
        other = object.__new__(_Take)
        other.rig, other.scale, other.frames, other.n_frames = rig, self.scale, self.frames, self.n_frames
        return other

    def read_camera(self, i: int, name: str):
        return self.frames[name][int(i)], None


def calibration_free_masks(take: _Take, frames) -> dict:
    """``{frame: {camera: mask}}`` at the take's scale: the background estimated from the take
    (no calibration involved), then the library's subtraction."""
    from hybridtrack.background import fit_from_take
    from hybridtrack.silhouettes import SilhouetteConfig

    s = take.scale
    sil = SilhouetteConfig(close_px=max(1, int(round(9 * s))), max_hole_area_px=int(round(3000 * s ** 2)))
    model, _ = fit_from_take(take.rig.names, lambda i, n: take.frames[n][i], take.n_frames, sil)
    return {int(f): model.segment({n: take.frames[n][f] for n in take.rig.names}) for f in frames}


def cap_contours(take: _Take) -> dict:
    """``{(frame, camera): (n, 2)}``: the outline of the cyan cap (the largest blob in HSV
    82-100 / 90-255 / 45-255, wider than ``real_footage.cap_triangulation``'s so that the cap's
    shaded side is in: with the narrower range cam03's outline misses it, and its tangency
    errors against the others are 13-28 px instead of 14-22) of at least 600 full-resolution
    pixels, in full-resolution pixel coordinates, every frame the take holds."""
    out = {}
    s = take.scale
    for f in range(take.n_frames):
        for n in take.rig.names:
            m = cv2.inRange(cv2.cvtColor(take.frames[n][f], cv2.COLOR_BGR2HSV), (82, 90, 45), (100, 255, 255))
            k, lab, st, _ = cv2.connectedComponentsWithStats(m)
            if k < 2:
                continue
            b = 1 + int(np.argmax(st[1:, cv2.CC_STAT_AREA]))
            if st[b, cv2.CC_STAT_AREA] < 600 * s * s:
                continue
            cs, _ = cv2.findContours((lab == b).astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
            out[(f, n)] = (max(cs, key=len).reshape(-1, 2).astype(float) + 0.5) / s - 0.5
    return out


from hybridtrack.calibration_check import epipolar_tangency  # noqa: E402  (the library's)
from hybridtrack.calibration_check import shift_principal_point as _with_principal_point  # noqa: E402


def refit_principal_points(rig, contours: dict, fit_frames) -> dict:
    """Per camera, the shift ``(du, dv)`` px of its principal point (the others as they are) that
    minimises the median epipolar tangency error of the pairs it is in, on ``fit_frames``: the
    library's :func:`hybridtrack.calibration_check.check_calibration`, in this bench's layout."""
    from hybridtrack.calibration_check import check_calibration

    return {c.name: {"shift_px": list(c.shift_px), "fit_median_px": c.median_fit_shifted_px, "start_median_px": c.median_px}
            for c in check_calibration(rig, contours, fit_frames, fit_frames)}


def multiview_effect(take: _Take, rigs: dict, frames, contours: dict, held_out) -> dict:
    from hybridtrack.consistency import ConsistencyConfig, MultiViewConsistency
    from hybridtrack.hull import HullConfig, visual_hull
    from real_footage import cap_triangulation

    masks = calibration_free_masks(take, frames)
    settings = {"bench (25 mm, 8 px at 480 px)": dict(voxel_mm=25.0, scale=0.25, slack_px=8),
                "fine (15 mm, 2 px at 960 px)": dict(voxel_mm=15.0, scale=0.5, slack_px=2)}
    out = {}
    for label, rig in rigs.items():
        small = rig.scaled(take.scale)
        cap = cap_triangulation(take.with_rig(small), range(take.n_frames))
        # in full-resolution pixels (the centroids are found at the take's scale)
        row = {"cap": {k: (v if k == "frames" else [e / take.scale for e in v]) for k, v in cap.items()}}
        tang = epipolar_tangency(rig, contours, held_out)
        row["tangency_pairs"] = {k: float(np.median(v)) for k, v in tang.items() if v}
        row["tangency"] = {n: float(np.median(sum((v for k, v in tang.items() if k.endswith(">" + n)), [])))
                           for n in rig.names}
        # the masks are at the take's scale; the consistency test resizes them to its own
        for sname, kw in settings.items():
            mvc = MultiViewConsistency(rig, ConsistencyConfig(half_width_mm=1500.0, z_range_mm=(-100.0, 2300.0), **kw))
            vals = {n: [] for n in rig.names}
            for f in frames:
                for n, v in mvc.reprojection_iou(masks[f]).items():
                    vals[n].append(v)
            row[sname] = {n: float(np.nanmean(v)) for n, v in vals.items()}
        row["hull_points"] = [len(visual_hull(masks[f], small, HullConfig(points_per_view=300))) for f in frames]
        out[label] = row
    return out


def report(res: dict, out: Path) -> None:
    L = ["# The Qualisys calibration of Pose2Sim's demo, checked (`bench/check_qca.py`)", "",
         f"`python bench/check_qca.py{' --quick' if res['quick'] else ''}` ({res['seconds']:.0f} s).", "",
         "## 1. Intrinsics against the demo's checkerboards (4 x 7 inner corners, 60 mm)", "",
         "| camera | boards | image size | qca fx fy cx cy | boards' fx fy cx cy (sd) | RMS px: qca K+dist fixed / no dist / dist/64 | RMS px: boards' own fit | qca k1 k2 | boards' k1 k2 |",
         "|---|---|---|---|---|---|---|---|---|"]
    for n, r in res["intrinsics"].items():
        q, b = r["qca"], r["boards"]
        L.append(f"| {n} | {r['boards_found']}/{r['images']} | {' '.join('x'.join(map(str, s)) for s in r['image_sizes'])} "
                 f"| {q['fx']:.1f} {q['fy']:.1f} {q['cx']:.1f} {q['cy']:.1f} "
                 f"| {b['fx']:.1f} {b['fy']:.1f} {b['cx']:.1f} {b['cy']:.1f} ({' '.join(f'{s:.1f}' for s in b['sd'])}) "
                 f"| {q['rms_px']:.2f} / {q['rms_without_distortion_px']:.2f} / {q['rms_distortion_over_64_px']:.2f} "
                 f"| {b['rms_px']:.2f} | {q['dist'][0]:.3f} {q['dist'][1]:.3f} | {b['dist'][0]:.3f} {b['dist'][1]:.3f} |")
    L += ["", "## 2. The videos against the same cameras' 1088 x 1920 images", "",
          "| camera | video | extrinsics image | SIFT inliers | ext x = a x + b | ext y = a y + b | residual px | dark rows top / bottom |",
          "|---|---|---|---|---|---|---|---|"]
    for n, g in res["geometry"].items():
        L.append(f"| {n} | {g['video_size'][0]}x{g['video_size'][1]} | {g['ext_size'][0]}x{g['ext_size'][1]} | {g['inliers']}/{g['matches']} "
                 f"| {g['ext_x_from_video'][0]:.4f} x {g['ext_x_from_video'][1]:+.2f} | {g['ext_y_from_video'][0]:.4f} y {g['ext_y_from_video'][1]:+.2f} "
                 f"| {g['residual_px']:.2f} | {g['dark_rows_top']} / {g['dark_rows_bottom']} |")
    L += ["", "## 3. Principal points refitted to the cap's epipolar tangency (diagnostic)", "",
          f"Fitted on frames {res['fit_frames'][0]}-{res['fit_frames'][1]}, one camera at a time (the others as read, "
          "letterboxed): the shift that minimises the median tangency error of the pairs the camera is in.", "",
          "| camera | shift du dv px | median px before / after the shift (fit frames) |", "|---|---|---|"]
    for n, r in res["principal_point_refit"].items():
        L.append(f"| {n} | {r['shift_px'][0]:+.1f} {r['shift_px'][1]:+.1f} | {r['start_median_px']:.1f} / {r['fit_median_px']:.1f} |")
    L += ["", "## 4. Multi-view effect (masks independent of the calibration: background estimated from the take, half resolution)", "",
          f"Mask frames: {res['mask_frames']}. The cap's epipolar tangency on the held-out frames "
          f"{res['held_out_frames'][0]}-{res['held_out_frames'][1]}; its centroid's reprojection on every frame where all four views see it.", "",
          "| rig | cap's epipolar tangency, median px, cam01-04 | cap centroid reprojection median / p90 px cam01-04 (frames) | masks' agreement, bench setting | masks' agreement, fine | hull points (mean) |",
          "|---|---|---|---|---|---|"]
    for label, r in res["multiview"].items():
        cap = r["cap"]
        capt = ", ".join(f"{cap[n][0]:.1f} / {cap[n][1]:.1f}" for n in CAMERAS if n in cap) + f" ({cap.get('frames', 0)})"
        a = " ".join(f"{v:.3f}" for v in r["bench (25 mm, 8 px at 480 px)"].values())
        b = " ".join(f"{v:.3f}" for v in r["fine (15 mm, 2 px at 960 px)"].values())
        t = " ".join(f"{v:.1f}" for v in r["tangency"].values())
        L.append(f"| {label} | {t} | {capt} | {a} | {b} | {np.mean(r['hull_points']):.0f} |")
    L += ["", "The cap's epipolar tangency per ordered pair of views (median px, held-out frames; `i>j`: i's tangents carried into j):", "",
          "| rig | " + " | ".join(res["multiview"][next(iter(res["multiview"]))]["tangency_pairs"]) + " |",
          "|---|" + "---|" * len(res["multiview"][next(iter(res["multiview"]))]["tangency_pairs"])]
    for label, r in res["multiview"].items():
        L.append(f"| {label} | " + " | ".join(f"{v:.1f}" for v in r["tangency_pairs"].values()) + " |")
    # the hand-written part (what the figures mean) is kept when the file is written again
    md = out.with_suffix(".md")
    keep = ""
    if md.is_file() and "\n## What this shows" in md.read_text():
        keep = "\n## What this shows" + md.read_text().split("\n## What this shows", 1)[1]
    md.write_text("\n".join(L) + "\n" + keep)


def main(argv=None) -> int:
    from hybridtrack.cameras import load_qca

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="frames 0-49 only (about 1.5 min)")
    ap.add_argument("--cache", type=Path, default=ROOT / "bench" / "work" / "check_qca")
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "results" / "calib16")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    demo = fetch(args.cache)
    qca = demo / "calibration" / "Calib.qca.txt"
    window = load_qca(qca)
    sizes = {n: tuple(_first_frame(demo / "videos" / f"{n}.mp4").shape[1::-1]) for n in CAMERAS}
    letterboxed = load_qca(qca, frame_sizes=sizes)
    res = {"quick": args.quick, "intrinsics": check_intrinsics(demo, window), "geometry": check_geometry(demo)}
    print("[check_qca] boards' RMS px with the qca's intrinsics: "
          + ", ".join(f"{n} {r['qca']['rms_px']:.2f}" for n, r in res["intrinsics"].items()), flush=True)
    n = 50 if args.quick else 100
    take = _Take(demo, letterboxed, n, scale=0.5)
    frames = list(range(0, take.n_frames, 10 if args.quick else 5))
    res["mask_frames"] = frames
    # before: the window's K on every video (sizes from the frames, as the sequence fills them in)
    before = type(window)(tuple(c.with_size(sizes[c.name]) for c in window))
    contours = cap_contours(take)
    # the principal-point diagnostic is fitted on the first half of the take, judged on the second
    half = take.n_frames // 2
    fit_frames, held_out = list(range(half)), list(range(half, take.n_frames))
    res["principal_point_refit"] = refit_principal_points(letterboxed, contours, fit_frames)
    res["fit_frames"], res["held_out_frames"] = [0, half - 1], [half, take.n_frames - 1]
    # the camera whose shift helps most on the fit frames
    worst = max(res["principal_point_refit"].items(), key=lambda kv: kv[1]["start_median_px"] - kv[1]["fit_median_px"])
    refit = _with_principal_point(letterboxed, worst[0], worst[1]["shift_px"])
    res["refit_camera"] = worst[0]
    rigs = {"before: the window's K": before, "after: K mapped to the letterboxed frames": letterboxed,
            f"before + {worst[0]}'s principal point shifted as refitted": _with_principal_point(before, worst[0], worst[1]["shift_px"]),
            f"after + {worst[0]}'s principal point refitted (diagnostic)": refit}
    res["multiview"] = multiview_effect(take, rigs, frames, contours, held_out)
    res["seconds"] = time.perf_counter() - t0
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.with_suffix(".json").write_text(json.dumps(res, indent=1, default=float))
    report(res, args.out)
    print(args.out.with_suffix(".md").read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
