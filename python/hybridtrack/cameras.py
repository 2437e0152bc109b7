"""Calibrated cameras and camera rigs: projection with lens distortion, viewing rays, and the two
calibration formats the project reads (EasyMocap / ZJU-MoCap ``intri.yml`` + ``extri.yml``,
Pose2Sim / anipose ``Calib.toml``, and Qualisys Track Manager's ``.qca.txt``, see :func:`load_qca`).

Conventions (OpenCV's pinhole model, the world of :mod:`hybridtrack.body`):

* World: right-handed, millimetres, z up. Camera frame: x right, y down, z forward (the optical
  axis). ``X_cam = R @ X_world + T`` with ``T`` in **millimetres**; the camera centre is
  ``C = -R^T T``.
* Pixels: ``(u, v)`` with ``u`` along the image width; integer coordinates are pixel centres
  (OpenCV's convention, so ``mask[v, u]`` is the pixel at ``(u, v)``).
* Distortion: OpenCV's five coefficients ``(k1, k2, p1, p2, k3)``.

Calibration files store metres (EasyMocap and Pose2Sim both do; Qualisys stores millimetres); they
are converted to and from millimetres here, when read and written, and nowhere else.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Iterator

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from .errors import CalibrationError

#: Metres in the calibration files, millimetres inside the project.
MM_PER_M = 1000.0


def _matrix(value, name: str, shape: tuple[int, ...], where: str) -> np.ndarray:
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise CalibrationError(f"{where}: {name} is not a numeric array ({exc})") from None
    if arr.size != math.prod(shape):
        raise CalibrationError(f"{where}: {name} has {arr.size} values (shape {arr.shape}), expected shape {shape}")
    arr = arr.reshape(shape)
    if not np.all(np.isfinite(arr)):
        raise CalibrationError(f"{where}: {name} contains non-finite values: {arr.tolist()}")
    arr.setflags(write=False)
    return arr


def _distortion(value, where: str) -> np.ndarray:
    d = np.array(value, dtype=np.float64).ravel()
    if d.size in (4, 5):
        d = np.concatenate([d, np.zeros(5 - d.size)])
    elif d.size > 5:
        if np.any(d[5:] != 0):
            raise CalibrationError(
                f"{where}: dist has {d.size} coefficients with non-zero rational/thin-prism terms {d[5:].tolist()}; "
                "only OpenCV's 5-coefficient model (k1 k2 p1 p2 k3) is supported"
            )
        d = d[:5].copy()
    else:
        raise CalibrationError(f"{where}: dist has {d.size} coefficients, expected 4 or 5 (k1 k2 p1 p2 [k3])")
    return _matrix(d, "dist", (5,), where)


def check_rotation(R, where: str, tol: float = 1e-6) -> np.ndarray:
    """Return ``R`` as a read-only (3, 3) float64 array, or raise :class:`CalibrationError` if it is
    not a proper rotation (orthonormal to ``tol``, determinant +1)."""
    R = _matrix(R, "R", (3, 3), where)
    if np.abs(R).max() > 2.0:  # no entry of a rotation exceeds 1 (and R R^T would overflow)
        err, det = float(np.abs(R).max()), float("nan")
    else:
        err = float(np.abs(R @ R.T - np.eye(3)).max())
        det = float(np.linalg.det(R))
    if err > tol or abs(det - 1.0) > tol:
        raise CalibrationError(
            f"{where}: R is no rotation (|R R^T - I|max = {err:.3g}, det = {det:.6g}); "
            "give a 3x3 orthonormal matrix with determinant +1 or a Rodrigues vector"
        )
    return R


@dataclass(frozen=True, eq=False)
class Camera:
    """One calibrated camera.

    ``K (3, 3)`` intrinsics in pixels; ``dist (5,)`` OpenCV ``k1 k2 p1 p2 k3``; ``R (3, 3)`` world to
    camera rotation; ``T (3,)`` mm, ``X_cam = R @ X_world + T``; ``size = (width, height)`` pixels,
    or ``None`` when the calibration does not say (a :class:`~hybridtrack.sequence.Sequence` fills it
    in from the images). All arrays are read-only float64.
    """

    name: str
    K: np.ndarray
    dist: np.ndarray
    R: np.ndarray
    T: np.ndarray
    size: tuple[int, int] | None = None
    _Rt: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        where = f"camera {self.name!r}"
        if not isinstance(self.name, str) or not self.name:
            raise CalibrationError(f"camera name must be a non-empty string, got {self.name!r}")
        K = _matrix(self.K, "K", (3, 3), where)
        if not (K[0, 0] > 0 and K[1, 1] > 0) or np.any(K[2] != (0.0, 0.0, 1.0)) or K[1, 0] != 0.0:
            raise CalibrationError(f"{where}: K must be [[fx, s, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0, got {K.tolist()}")
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "dist", _distortion(self.dist, where))
        object.__setattr__(self, "R", check_rotation(self.R, where))
        object.__setattr__(self, "T", _matrix(self.T, "T", (3,), where))
        if self.size is not None:
            try:
                w, h = (int(s) for s in self.size)
                ok = (w, h) == tuple(float(s) for s in self.size) and w > 0 and h > 0
            except (TypeError, ValueError):
                ok = False
            if not ok:
                raise CalibrationError(f"{where}: size must be (width, height) in whole pixels > 0, got {self.size!r}")
            object.__setattr__(self, "size", (w, h))
        Rt = np.ascontiguousarray(self.R.T)
        Rt.setflags(write=False)
        object.__setattr__(self, "_Rt", Rt)

    # --- geometry -------------------------------------------------------------------------
    @property
    def center(self) -> np.ndarray:
        """Camera centre in world mm: ``C = -R^T T``, (3,)."""
        return -self._Rt @ self.T

    @property
    def rvec(self) -> np.ndarray:
        """The rotation as a Rodrigues (axis-angle) vector (3,).

        Computed with SciPy rather than ``cv2.Rodrigues``, which returns exactly zero for any
        rotation under 1e-5 rad (found by the property test: 6e-5 px off at f = 300).
        """
        return Rotation.from_matrix(np.asarray(self.R)).as_rotvec()

    @property
    def axis(self) -> np.ndarray:
        """Optical axis (camera +z) in world coordinates, unit (3,)."""
        return self.R[2].copy()

    def to_camera(self, points_world) -> np.ndarray:
        """``X_cam = R X_world + T`` for ``points_world (N, 3)`` mm; returns (N, 3)."""
        p = np.asarray(points_world, dtype=np.float64).reshape(-1, 3)
        return p @ self._Rt + self.T

    def depth(self, points_world) -> np.ndarray:
        """z in the camera frame (mm) of ``points_world (N, 3)``; negative = behind the camera."""
        p = np.asarray(points_world, dtype=np.float64).reshape(-1, 3)
        return p @ self.R[2] + self.T[2]

    def distort(self, xy) -> np.ndarray:
        """Apply the lens distortion to normalised undistorted coordinates ``xy (N, 2)``."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        k1, k2, p1, p2, k3 = self.dist
        x, y = xy[:, 0], xy[:, 1]
        r2 = x * x + y * y
        radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
        xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
        yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
        return np.stack([xd, yd], axis=1)

    def undistort(self, xy_distorted, iterations: int = 20) -> np.ndarray:
        """Invert :meth:`distort` by Newton's method: normalised distorted ``(N, 2)`` -> undistorted.

        Converges to machine precision in a few steps for the distortions of real lenses; it does
        not depend on OpenCV's fixed five-step iteration, so round trips are exact to ~1e-12.
        """
        xd = np.asarray(xy_distorted, dtype=np.float64).reshape(-1, 2)
        if not np.any(self.dist):
            return xd.copy()
        k1, k2, p1, p2, k3 = self.dist
        x, y = xd[:, 0].copy(), xd[:, 1].copy()
        for _ in range(iterations):
            r2 = x * x + y * y
            radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
            dradial = k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2)  # d radial / d r2
            fx = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x) - xd[:, 0]
            fy = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y - xd[:, 1]
            a = radial + 2.0 * x * x * dradial + 2.0 * p1 * y + 6.0 * p2 * x
            b = 2.0 * x * y * dradial + 2.0 * p1 * x + 2.0 * p2 * y
            d = radial + 2.0 * y * y * dradial + 6.0 * p1 * y + 2.0 * p2 * x
            det = a * d - b * b
            det = np.where(np.abs(det) < 1e-12, 1e-12, det)
            dx = (d * fx - b * fy) / det
            dy = (a * fy - b * fx) / det
            x -= dx
            y -= dy
            if float(np.max(np.abs(dx) + np.abs(dy), initial=0.0)) < 1e-14:
                break
        return np.stack([x, y], axis=1)

    def pixels_to_normalized(self, pixels) -> np.ndarray:
        """Pixels ``(N, 2)`` -> undistorted normalised image coordinates ``(N, 2)`` (z = 1 plane)."""
        uv = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
        K = self.K
        yd = (uv[:, 1] - K[1, 2]) / K[1, 1]
        xd = (uv[:, 0] - K[0, 2] - K[0, 1] * yd) / K[0, 0]
        return self.undistort(np.stack([xd, yd], axis=1))

    def normalized_to_pixels(self, xy) -> np.ndarray:
        """Undistorted normalised coordinates ``(N, 2)`` -> distorted pixels ``(N, 2)``."""
        d = self.distort(xy)
        K = self.K
        u = K[0, 0] * d[:, 0] + K[0, 1] * d[:, 1] + K[0, 2]
        v = K[1, 1] * d[:, 1] + K[1, 2]
        return np.stack([u, v], axis=1)

    def project(self, points_world) -> np.ndarray:
        """Pixels ``(N, 2)`` of ``points_world (N, 3)`` mm, with distortion (as ``cv2.projectPoints``).

        Points behind the camera are projected through the centre all the same (as OpenCV does);
        use :meth:`depth` to tell them apart.
        """
        pc = self.to_camera(points_world)
        with np.errstate(divide="ignore", invalid="ignore"):
            xy = pc[:, :2] / pc[:, 2:3]
        return self.normalized_to_pixels(xy)

    def rays(self, pixels) -> np.ndarray:
        """Unit world directions ``(N, 3)`` of the undistorted viewing rays through ``pixels (N, 2)``.

        The ray of pixel ``p`` is ``center + t * ray`` for ``t > 0``.
        """
        xy = self.pixels_to_normalized(pixels)
        d_cam = np.concatenate([xy, np.ones((len(xy), 1))], axis=1)
        d = d_cam @ self.R  # R^T d_cam, row-wise
        return d / np.linalg.norm(d, axis=1, keepdims=True)

    def with_size(self, size: tuple[int, int]) -> "Camera":
        return replace(self, size=size)

    def scaled(self, factor: float) -> "Camera":
        """The same camera for images resized by ``factor`` (e.g. 0.5 for half resolution).

        Pixel centres map as ``u' = factor * (u + 0.5) - 0.5`` (``cv2.resize``'s convention).
        """
        S = np.diag([factor, factor, 1.0])
        K = S @ self.K
        K[0, 2] += 0.5 * factor - 0.5
        K[1, 2] += 0.5 * factor - 0.5
        size = None if self.size is None else (int(round(self.size[0] * factor)), int(round(self.size[1] * factor)))
        return replace(self, K=K, size=size)

    @classmethod
    def look_at(cls, name: str, center, target, K, size=None, dist=None, up=(0.0, 0.0, 1.0)) -> "Camera":
        """A camera at ``center`` (world mm) whose optical axis points at ``target``, image x axis
        horizontal (perpendicular to ``up``), image y axis pointing down."""
        c = np.asarray(center, dtype=np.float64)
        z = np.asarray(target, dtype=np.float64) - c
        z /= np.linalg.norm(z)
        x = np.cross(z, np.asarray(up, dtype=np.float64))
        if np.linalg.norm(x) < 1e-9:
            raise CalibrationError(f"camera {name!r}: the optical axis is parallel to 'up'; choose another up vector")
        x /= np.linalg.norm(x)
        y = np.cross(z, x)
        R = np.stack([x, y, z])
        return cls(name=name, K=np.asarray(K, dtype=np.float64), dist=np.zeros(5) if dist is None else dist,
                   R=R, T=-R @ c, size=size)

    def __repr__(self) -> str:
        c = np.round(self.center).astype(int).tolist()
        return f"Camera({self.name!r}, f=({self.K[0, 0]:.1f}, {self.K[1, 1]:.1f}), size={self.size}, center_mm={c})"


# --- file formats ------------------------------------------------------------------------------

def _read_names(fs: cv2.FileStorage, path: Path) -> list[str]:
    node = fs.getNode("names")
    if node.empty() or not node.isSeq():
        raise CalibrationError(f"{path}: no 'names' list of camera names")
    names = []
    for i in range(node.size()):
        item = node.at(i)
        if item.isString():
            try:
                names.append(item.string())
            except UnicodeDecodeError:
                raise CalibrationError(f"{path}: entry {i} of 'names' is not UTF-8 text") from None
        elif item.isInt() or item.isReal():
            v = item.real()
            names.append(str(int(v)) if float(v).is_integer() else str(v))
        else:
            raise CalibrationError(f"{path}: entry {i} of 'names' is not a string")
    if len(set(names)) != len(names):
        raise CalibrationError(f"{path}: duplicate camera names in 'names': {names}")
    return names


def _open_fs(path: Path) -> cv2.FileStorage:
    if not path.is_file():
        raise CalibrationError(f"{path}: calibration file not found")
    try:
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    except (cv2.error, SystemError) as exc:  # OpenCV's parser fails with either on damaged files
        raise CalibrationError(f"{path}: cannot parse as OpenCV FileStorage YAML ({str(exc).strip()})") from None
    if not fs.isOpened():
        raise CalibrationError(f"{path}: cannot open as OpenCV FileStorage YAML")
    if not fs.root().isMap():
        fs.release()
        raise CalibrationError(f"{path}: not a YAML map of names, K_<name>, dist_<name>, ... (is it a calibration file?)")
    return fs


def _metres_to_mm(t_m: np.ndarray, where: str) -> np.ndarray:
    with np.errstate(over="ignore"):
        t_mm = t_m * MM_PER_M
    if not np.all(np.isfinite(t_mm)):
        raise CalibrationError(f"{where}: translation {t_m.tolist()} m is too large")
    return t_mm


def _node_numbers(node, key: str, path: Path) -> np.ndarray:
    vals = []
    for i in range(node.size()):
        item = node.at(i)
        if not (item.isReal() or item.isInt()):
            raise CalibrationError(f"{path}: {key}: entry {i} is not a number")
        vals.append(item.real())
    return np.array(vals, dtype=np.float64)


def _node_mat(fs: cv2.FileStorage, key: str, path: Path) -> np.ndarray | None:
    """``key`` as an array: an ``!!opencv-matrix`` (rows, cols, data) or a plain list of numbers.

    Read entry by entry rather than with ``FileNode.mat()``, which frees memory twice (and
    aborts the process) on a matrix with negative ``cols`` (found by ``bench/fuzz.py``).
    """
    node = fs.getNode(key)
    if node.empty():
        return None
    if node.isSeq():
        return _node_numbers(node, key, path)
    if node.isReal() or node.isInt():
        return np.array([node.real()])
    if node.isMap():
        rows, cols, data = node.getNode("rows"), node.getNode("cols"), node.getNode("data")
        if rows.empty() or cols.empty() or data.empty() or not data.isSeq():
            raise CalibrationError(f"{path}: {key} is not a matrix (expected rows, cols and data)")
        r, c = rows.real(), cols.real()
        vals = _node_numbers(data, key, path)
        if not (math.isfinite(r) and math.isfinite(c) and r == int(r) and c == int(c) and r >= 1 and c >= 1
                and int(r) * int(c) == vals.size):
            raise CalibrationError(f"{path}: {key} says rows {r:g} x cols {c:g} but holds {vals.size} numbers")
        return vals.reshape(int(r), int(c))
    raise CalibrationError(f"{path}: {key} is not a matrix")


def _node_int(fs: cv2.FileStorage, key: str) -> int | None:
    node = fs.getNode(key)
    if node.empty():
        return None
    v = node.real()
    if not (math.isfinite(v) and v == int(v)):
        return -1  # not a whole number: Camera refuses the size, naming the camera
    return int(v)


def _rotation_from(rvec: np.ndarray | None, rot: np.ndarray | None, where: str) -> np.ndarray:
    if rot is not None:
        R = check_rotation(rot, where)
        if rvec is not None:
            Rr = cv2.Rodrigues(_matrix(rvec, "R (Rodrigues)", (3, 1), where))[0]
            if np.abs(Rr - R).max() > 1e-5:
                raise CalibrationError(f"{where}: Rot and the Rodrigues vector R disagree (max difference {np.abs(Rr - R).max():.3g})")
        return R
    if rvec is None:
        raise CalibrationError(f"{where}: no rotation (neither R nor Rot)")
    r = _matrix(rvec, "R (Rodrigues)", (3, 1), where)
    return check_rotation(cv2.Rodrigues(r)[0], where)


def load_easymocap(folder, names: list[str] | None = None) -> "Rig":
    """Read ``folder/intri.yml`` + ``folder/extri.yml`` (EasyMocap / ZJU-MoCap layout, metres)."""
    folder = Path(folder)
    ipath, epath = folder / "intri.yml", folder / "extri.yml"
    fi = _open_fs(ipath)
    try:
        fe = _open_fs(epath)
    except CalibrationError:
        fi.release()
        raise
    try:
        return _read_easymocap(folder, names, ipath, epath, fi, fe)
    except (cv2.error, SystemError, UnicodeDecodeError) as exc:  # a damaged file OpenCV half-parsed
        msg = str(exc).strip().splitlines()[-1] if str(exc).strip() else type(exc).__name__
        raise CalibrationError(f"{ipath} / {epath.name}: damaged calibration ({msg})") from None
    finally:
        fi.release()
        fe.release()


def _read_easymocap(folder: Path, names, ipath: Path, epath: Path, fi, fe) -> "Rig":
    """The cameras of an opened intri/extri pair (see :func:`load_easymocap`)."""
    all_names = _read_names(fi, ipath)
    enode = fe.getNode("names")
    if not enode.empty():
        missing = [n for n in all_names if n not in _read_names(fe, epath)]
        if missing:
            raise CalibrationError(f"{epath}: cameras {missing} listed in {ipath.name} are missing from {epath.name}")
    if names is not None:
        unknown = [n for n in names if n not in all_names]
        if unknown:
            raise CalibrationError(f"{ipath}: cameras {unknown} are not calibrated (calibrated: {all_names})")
        all_names = list(names)
    cams = []
    for n in all_names:
        where = f"camera {n!r} ({folder})"
        K = _node_mat(fi, f"K_{n}", ipath)
        if K is None:
            raise CalibrationError(f"{ipath}: camera {n!r} is named but K_{n} is missing")
        dist = _node_mat(fi, f"dist_{n}", ipath)
        if dist is None:
            dist = _node_mat(fi, f"D_{n}", ipath)
        if dist is None:
            raise CalibrationError(f"{ipath}: camera {n!r} is named but dist_{n} is missing")
        rvec, rot = _node_mat(fe, f"R_{n}", epath), _node_mat(fe, f"Rot_{n}", epath)
        T = _node_mat(fe, f"T_{n}", epath)
        if T is None or (rvec is None and rot is None):
            raise CalibrationError(f"{epath}: camera {n!r} is named but {'T' if T is None else 'R/Rot'}_{n} is missing")
        R = _rotation_from(rvec, rot, where)
        w, h = _node_int(fi, f"W_{n}"), _node_int(fi, f"H_{n}")
        size = (w, h) if w is not None and h is not None else None
        T_mm = _metres_to_mm(_matrix(T, "T", (3,), where), f"{epath}: camera {n!r}")
        try:
            cams.append(Camera(n, K=_matrix(K, "K", (3, 3), where), dist=_distortion(dist, where), R=R, T=T_mm, size=size))
        except CalibrationError as exc:
            raise CalibrationError(f"{ipath}: {exc}" if str(folder) not in str(exc) else str(exc)) from None
    return Rig(tuple(cams))


def _toml_loads(text: str, path: Path) -> dict:
    try:
        import tomllib  # Python >= 3.11
    except ModuleNotFoundError:  # pragma: no cover - Python 3.10
        try:
            import tomli as tomllib  # type: ignore[no-redef]
        except ModuleNotFoundError:
            raise CalibrationError(f"{path}: reading TOML on Python 3.10 needs the 'tomli' package (pip install tomli)") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise CalibrationError(f"{path}: invalid TOML ({exc})") from None


def load_toml(path, names: list[str] | None = None) -> "Rig":
    """Read a Pose2Sim / anipose ``Calib.toml``: one table per camera with ``name``, ``size``
    ``[w, h]``, ``matrix`` 3x3, ``distortions`` (4 or 5), ``rotation`` (Rodrigues) and
    ``translation`` (metres). Tables without a ``matrix`` (e.g. ``[metadata]``) are ignored."""
    path = Path(path)
    if not path.is_file():
        raise CalibrationError(f"{path}: calibration file not found")
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise CalibrationError(f"{path}: not UTF-8 text ({exc.reason} at byte {exc.start}); TOML files are UTF-8") from None
    data = _toml_loads(text, path)
    cams = []
    for key, table in data.items():
        if not isinstance(table, dict) or "matrix" not in table:
            continue
        name = str(table.get("name", key))
        where = f"camera {name!r} ([{key}] in {path})"
        for req in ("matrix", "distortions", "rotation", "translation"):
            if req not in table:
                raise CalibrationError(f"{where}: missing '{req}'")
        if table.get("fisheye", False):
            raise CalibrationError(f"{where}: fisheye cameras are not supported")
        size = table.get("size")
        if size is not None:
            size = tuple(_matrix(size, "size", (2,), where).tolist())
        R = check_rotation(cv2.Rodrigues(_matrix(table["rotation"], "rotation", (3, 1), where))[0], where)
        try:
            cams.append(Camera(name, K=_matrix(table["matrix"], "matrix", (3, 3), where),
                               dist=_distortion(table["distortions"], where), R=R,
                               T=_metres_to_mm(_matrix(table["translation"], "translation", (3,), where), where),
                               size=size))
        except CalibrationError as exc:
            raise CalibrationError(f"{path}: {exc}" if str(path) not in str(exc) else str(exc)) from None
    if not cams:
        raise CalibrationError(f"{path}: no camera tables (with 'matrix') found")
    rig = Rig(tuple(cams))
    if names is not None:
        rig = rig.subset(names)
    return rig


#: Qualisys stores the intrinsics in sub-pixel units: 64 per pixel (``sensorMaxU`` = 64 x the
#: sensor's last pixel column, e.g. 69568 = 64 x 1087 for a 1088-pixel-wide sensor).
QCA_SUBPIXELS = 64.0

#: Qualisys's camera frame looks along its -z axis with y up (OpenGL's); OpenCV's looks along +z
#: with y down: the two differ by a half turn about x.
_QCA_TO_OPENCV = np.diag([1.0, -1.0, -1.0])


def _qca_float(node, key: str, where: str) -> float:
    raw = node.get(key)
    if raw is None:
        raise CalibrationError(f"{where}: <{node.tag}> has no '{key}' attribute")
    try:
        v = float(raw)
    except ValueError:
        raise CalibrationError(f"{where}: <{node.tag}> {key}={raw!r} is not a number") from None
    if not math.isfinite(v):
        raise CalibrationError(f"{where}: <{node.tag}> {key}={raw!r} is not finite")
    return v


def _qca_fit_window(K: np.ndarray, window: tuple[int, int], frame: tuple[int, int]) -> np.ndarray:
    """``K (3, 3)`` of a ``window = (W, H)`` image for a ``frame = (w, h)`` video that holds the
    window scaled uniformly to fit (``s = min(w / W, h / H)``, ``round(W s) x round(H s)``
    pixels) and centred with black bars (``ffmpeg``'s scale + pad; what Pose2Sim's demo does).
    Pixel centres map as ``u' = sx (u + 0.5) - 0.5 + ox`` (``sx = round(W s) / W``, ``ox`` the
    left bar's width), likewise ``v'``."""
    (W, H), (w, h) = window, frame
    s = min(w / W, h / H)
    sw, sh = int(round(W * s)), int(round(H * s))
    ox, oy = (w - sw) // 2, (h - sh) // 2
    sx, sy = sw / W, sh / H
    out = np.array(K, dtype=float)
    out[0, 0] *= sx
    out[0, 1] *= sx
    out[1, 1] *= sy
    out[0, 2] = sx * (K[0, 2] + 0.5) - 0.5 + ox
    out[1, 2] = sy * (K[1, 2] + 0.5) - 0.5 + oy
    return out


def load_qca(path, names: list[str] | None = None, frame_sizes: dict | None = None) -> "Rig":
    """Read a Qualisys Track Manager calibration export (``*.qca.txt``, XML): one ``<camera>`` per
    camera, named by its ``serial``; inactive cameras (``active="0"``) are skipped.

    Units and conventions, as found in QTM's files and checked on Pose2Sim's demo against its
    own checkerboard images (``bench/check_qca.py``, ``bench/results/calib16.md``):

    * ``<intrinsic>`` in **sub-pixels, 64 per pixel**, on the whole sensor: ``fx =
      focalLengthU / 64``, ``fy = focalLengthV / 64``, ``cx = centerPointU / 64 - left``,
      ``cy = centerPointV / 64 - top`` where ``left``/``top`` are the ``<fov_video>`` window's
      first pixel (the video is that window of the sensor); ``skew / 64`` is ``K[0, 1]``.
      ``focallength`` (mm) is ignored. Integer pixel coordinates are pixel centres (the fov's
      ``right="1087"`` is the last pixel's index of a 1088-pixel row). On the demo the focal
      lengths agree with a checkerboard calibration of the same cameras within 0.1-1 %, and
      with these intrinsics fixed the boards' corners reproject to 0.43-0.47 px RMS (1.06 px on
      one camera with a blurred board).
    * ``<transform>``: ``x, y, z`` the camera's **centre in world millimetres**;
      ``r11 .. r33`` (row i, column j) a rotation ``M`` from the world into Qualisys's camera
      frame, which looks along **-z with y up**: ``X_cam = diag(1, -1, -1) M (X_world - C)`` in
      OpenCV's frame, so ``R = diag(1, -1, -1) M`` and ``T = -R C`` (Pose2Sim's converter
      composes the same: transpose, invert, half turn about x). (The other three readings,
      ``M^T`` or without the half turn, put the triangulated cap 10-40 m away or behind cameras.)
    * Distortion: Brown-Conrady on normalised coordinates, ``radialDistortion1..3`` = OpenCV's
      ``k1, k2, k3`` and ``tangentalDistortion1, 2`` (QTM's spelling) = ``p1, p2``, **as
      written**. (Pose2Sim 0.10.49 divides them by 64 too; a free checkerboard calibration of
      the demo's cameras finds ``k1`` -0.03 to -0.06 and ``k2`` 0.10-0.19, the file's -0.047 and
      0.135-0.140 unscaled, not ~0.001.) It moves the demo's image corners by ~7 px.
    * ``size``: without ``frame_sizes``, ``None`` (the sequence's frames give it) and ``K`` that
      of the fov window. ``frame_sizes`` (camera name -> ``(width, height)`` of its video)
      sets ``size``; a video whose size is not the window's is taken to hold the window
      **scaled to fit and centred with black bars**, and ``K`` is mapped to it
      (:func:`_qca_fit_window`). On the demo, cam01 and cam02's videos are 1080 x 1920 while the
      window (and the same cameras' 1088 x 1920 extrinsics images) are 1088 x 1920: registered
      on the static scene, the video is the image scaled by 1080 / 1088 on both axes with 7
      black rows at the top and at the bottom (not a crop); reading them with the window's ``K``
      misplaces points by up to 7-8 px at the frame's edges.

    The demo's file itself is not consistent everywhere: the cap's epipolar tangency puts cam03
    15-24 px off the other three views (they agree to 3-11 px), mended by shifting its principal
    point by about (+22, +19) px; that is the file's, not the reading's, and is not applied here.
    """
    import xml.etree.ElementTree as ET

    path = Path(path)
    if not path.is_file():
        raise CalibrationError(f"{path}: calibration file not found")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise CalibrationError(f"{path}: not a Qualisys calibration (invalid XML: {exc})") from None
    nodes = root.findall("cameras/camera")
    if root.tag != "calibration" or not nodes:
        raise CalibrationError(f"{path}: not a Qualisys calibration (expected <calibration><cameras><camera ...>)")
    cams = []
    for k, node in enumerate(nodes):
        name = node.get("serial") or f"camera{k + 1}"
        where = f"camera {name!r} (<camera> {k + 1} in {path})"
        if node.get("active", "1").strip() == "0":
            continue
        parts = {tag: node.find(tag) for tag in ("transform", "intrinsic")}
        for tag, child in parts.items():
            if child is None:
                raise CalibrationError(f"{where}: no <{tag}> element")
        tr, intr = parts["transform"], parts["intrinsic"]
        fov = node.find("fov_video")
        left = _qca_float(fov, "left", where) if fov is not None else 0.0
        top = _qca_float(fov, "top", where) if fov is not None else 0.0
        f = {key: _qca_float(intr, key, where) for key in (
            "focalLengthU", "focalLengthV", "centerPointU", "centerPointV",
            "radialDistortion1", "radialDistortion2", "tangentalDistortion1", "tangentalDistortion2")}
        k3 = _qca_float(intr, "radialDistortion3", where) if intr.get("radialDistortion3") is not None else 0.0
        skew = _qca_float(intr, "skew", where) if intr.get("skew") is not None else 0.0
        K = np.array([[f["focalLengthU"] / QCA_SUBPIXELS, skew / QCA_SUBPIXELS, f["centerPointU"] / QCA_SUBPIXELS - left],
                      [0.0, f["focalLengthV"] / QCA_SUBPIXELS, f["centerPointV"] / QCA_SUBPIXELS - top],
                      [0.0, 0.0, 1.0]])
        size = None
        if frame_sizes is not None and name in frame_sizes:
            try:
                w, h = (int(v) for v in frame_sizes[name])
            except (TypeError, ValueError):
                raise CalibrationError(f"{where}: frame size must be (width, height), got {frame_sizes[name]!r}") from None
            if w <= 0 or h <= 0:
                raise CalibrationError(f"{where}: frame size must be positive, got {frame_sizes[name]!r}")
            size = (w, h)
            if fov is not None:
                window = (int(round(_qca_float(fov, "right", where) - left)) + 1,
                          int(round(_qca_float(fov, "bottom", where) - top)) + 1)
                if min(window) <= 0:
                    raise CalibrationError(f"{where}: <fov_video> window {window[0]}x{window[1]} is empty")
                if window != size:
                    K = _qca_fit_window(K, window, size)
        M = np.array([[_qca_float(tr, f"r{i}{j}", where) for j in (1, 2, 3)] for i in (1, 2, 3)])
        C = np.array([_qca_float(tr, axis, where) for axis in "xyz"])
        R = check_rotation(_QCA_TO_OPENCV @ M, where, tol=1e-5)
        dist = [f["radialDistortion1"], f["radialDistortion2"], f["tangentalDistortion1"], f["tangentalDistortion2"], k3]
        cams.append(Camera(name, K=K, dist=dist, R=R, T=-R @ C, size=size))
    if not cams:
        raise CalibrationError(f"{path}: every camera is inactive (active=\"0\")")
    rig = Rig(tuple(cams))
    if names is not None:
        rig = rig.subset(names)
    return rig


def calibration_source(folder) -> tuple[str, Path]:
    """Which calibration :meth:`Rig.load` reads for ``folder``: ``("easymocap", folder)`` for
    ``intri.yml`` + ``extri.yml``, else ``("toml", file)`` for a ``Calib*.toml``, else ``("qca",
    file)`` for a ``*.qca.txt``; ``folder`` may also be a ``.toml`` or ``.qca.txt`` file itself."""
    p = Path(folder)
    if p.is_file() and p.suffix.lower() == ".toml":
        return "toml", p
    if p.is_file() and p.name.lower().endswith(".qca.txt"):
        return "qca", p
    if not p.is_dir():
        raise CalibrationError(f"{p}: calibration folder not found")
    if (p / "intri.yml").exists() or (p / "extri.yml").exists():
        return "easymocap", p
    tomls = sorted(q for q in p.glob("*.toml") if q.stem.lower().startswith("calib"))
    if tomls:
        return "toml", tomls[0]
    qcas = sorted(q for q in p.iterdir() if q.is_file() and q.name.lower().endswith(".qca.txt"))
    if qcas:
        return "qca", qcas[0]
    raise CalibrationError(f"{p}: no calibration found (expected intri.yml + extri.yml, Calib.toml or *.qca.txt)")


def _fmt(x: float) -> str:
    return repr(float(x))


# --- the rig -----------------------------------------------------------------------------------

@dataclass(frozen=True)
class Rig:
    """An ordered set of cameras with unique names."""

    cameras: tuple[Camera, ...]

    def __post_init__(self) -> None:
        cams = tuple(self.cameras)
        if not cams:
            raise CalibrationError("a rig needs at least one camera")
        names = [c.name for c in cams]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise CalibrationError(f"duplicate camera names in the rig: {dup}")
        object.__setattr__(self, "cameras", cams)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.cameras)

    def __getitem__(self, key: str | int) -> Camera:
        if isinstance(key, (int, np.integer)):
            return self.cameras[key]
        for c in self.cameras:
            if c.name == key:
                return c
        raise KeyError(f"no camera named {key!r} in the rig (cameras: {list(self.names)})")

    def index(self, name: str) -> int:
        return self.names.index(name)

    def __len__(self) -> int:
        return len(self.cameras)

    def __iter__(self) -> Iterator[Camera]:
        return iter(self.cameras)

    def __contains__(self, name: object) -> bool:
        return name in self.names

    def subset(self, names) -> "Rig":
        """The rig restricted to ``names``, in that order."""
        unknown = [n for n in names if n not in self.names]
        if unknown:
            raise CalibrationError(f"cameras {unknown} are not calibrated (calibrated: {list(self.names)})")
        return Rig(tuple(self[n] for n in names))

    def scaled(self, factor: float) -> "Rig":
        return Rig(tuple(c.scaled(factor) for c in self.cameras))

    @classmethod
    def default(cls, n_cameras: int = 7, size: tuple[int, int] = (640, 480),
                radius: tuple[float, float] = (2500.0, 4000.0), fill: float = 0.6) -> "Rig":
        """A HumanEva-like rig: ``n_cameras`` around a ~3 m capture volume centred at the origin.

        Cameras stand ``radius`` (2.5-4 m) from the vertical axis at heights 1.5-2.5 m, all
        aiming at ``(0, 0, 900)`` mm (a standing person's middle); each focal length makes a
        1.8 m person at the centre fill ``fill`` (60%) of the image height. No lens distortion.
        Deterministic. A motion that ranges wider (jogging in a 3 m circle) wants a wider studio,
        e.g. ``radius=(4500, 6000), fill=0.45``.
        """
        if not (0 < radius[0] <= radius[1]) or not (0 < fill <= 1):
            raise CalibrationError(f"radius must be (near, far) with 0 < near <= far and fill in (0, 1], got {radius}, {fill}")
        if n_cameras < 1:
            raise CalibrationError(f"n_cameras must be >= 1, got {n_cameras}")
        w, h = int(size[0]), int(size[1])
        target = np.array([0.0, 0.0, 900.0])
        cams = []
        for i in range(n_cameras):
            # Azimuths evenly spread with a fixed irregularity (real rigs are not regular polygons).
            az = 2.0 * math.pi * i / n_cameras + 0.15 * math.sin(3.1 * i + 0.5) + math.pi / 2 * 0.1
            r = radius[0] + (radius[1] - radius[0]) * (0.5 + 0.5 * math.sin(1.7 * i + 1.0))
            height = 1500.0 + 1000.0 * (0.5 + 0.5 * math.cos(2.3 * i + 0.3))
            c = np.array([r * math.cos(az), r * math.sin(az), height])
            dist_to_target = float(np.linalg.norm(c - target))
            f = fill * h * dist_to_target / 1800.0
            K = np.array([[f, 0.0, (w - 1) / 2.0], [0.0, f, (h - 1) / 2.0], [0.0, 0.0, 1.0]])
            cams.append(Camera.look_at(f"C{i + 1}", c, target, K, size=(w, h)))
        return cls(tuple(cams))

    @classmethod
    def load(cls, folder, names: list[str] | None = None, frame_sizes: dict | None = None) -> "Rig":
        """Read a calibration: ``folder/intri.yml`` + ``extri.yml`` (EasyMocap), else a
        ``Calib.toml`` / ``calibration.toml`` in ``folder`` (Pose2Sim / anipose), else a Qualisys
        ``*.qca.txt``. ``folder`` may also be the path of a ``.toml`` or ``.qca.txt`` file.
        ``names`` picks (and orders) a subset of cameras. ``frame_sizes`` (camera name ->
        ``(width, height)`` of its frames) reaches :func:`load_qca` only, whose intrinsics are
        those of a sensor window that the video may have scaled; the other formats state their
        image size and ignore it."""
        kind, p = calibration_source(folder)
        if kind == "easymocap":
            return load_easymocap(p, names)
        if kind == "toml":
            return load_toml(p, names)
        return load_qca(p, names, frame_sizes)

    def save(self, folder) -> None:
        """Write ``folder/intri.yml`` and ``folder/extri.yml`` (EasyMocap layout, T in metres;
        ``H_<name>``/``W_<name>`` when the size is known)."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        fi = cv2.FileStorage(str(folder / "intri.yml"), cv2.FILE_STORAGE_WRITE)
        fe = cv2.FileStorage(str(folder / "extri.yml"), cv2.FILE_STORAGE_WRITE)
        try:
            for fs in (fi, fe):
                fs.startWriteStruct("names", cv2.FileNode_SEQ)
                for n in self.names:
                    fs.write("", n)
                fs.endWriteStruct()
            for c in self.cameras:
                fi.write(f"K_{c.name}", np.asarray(c.K, dtype=np.float64))
                fi.write(f"dist_{c.name}", np.asarray(c.dist, dtype=np.float64).reshape(1, 5))
                if c.size is not None:
                    fi.write(f"W_{c.name}", int(c.size[0]))
                    fi.write(f"H_{c.name}", int(c.size[1]))
                fe.write(f"R_{c.name}", c.rvec.reshape(3, 1))
                fe.write(f"Rot_{c.name}", np.asarray(c.R, dtype=np.float64))
                fe.write(f"T_{c.name}", (np.asarray(c.T) / MM_PER_M).reshape(3, 1))
        finally:
            fi.release()
            fe.release()

    def save_toml(self, path) -> None:
        """Write a Pose2Sim-style ``Calib.toml`` (translation in metres, rotation as Rodrigues)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        lines = []
        for c in self.cameras:
            if '"' in c.name or "\\" in c.name:
                raise CalibrationError(f"camera name {c.name!r} cannot be written to TOML (quote or backslash)")
            lines.append(f'["{c.name}"]')
            lines.append(f'name = "{c.name}"')
            if c.size is not None:
                lines.append(f"size = [ {_fmt(c.size[0])}, {_fmt(c.size[1])},]")
            rows = ", ".join("[ " + ", ".join(_fmt(v) for v in row) + ",]" for row in c.K)
            lines.append(f"matrix = [ {rows},]")
            lines.append("distortions = [ " + ", ".join(_fmt(v) for v in c.dist) + ",]")
            lines.append("rotation = [ " + ", ".join(_fmt(v) for v in c.rvec) + ",]")
            lines.append("translation = [ " + ", ".join(_fmt(v / MM_PER_M) for v in c.T) + ",]")
            lines.append("fisheye = false")
            lines.append("")
        lines += ["[metadata]", "adjusted = false", "error = 0.0", ""]
        path.write_text("\n".join(lines), encoding="utf-8")


__all__ = ["Camera", "Rig", "MM_PER_M", "QCA_SUBPIXELS", "calibration_source", "check_rotation", "load_easymocap", "load_qca", "load_toml"]
