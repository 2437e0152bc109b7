"""Input checks done in Python before any array crosses into Rust."""

from __future__ import annotations

import numpy as np

from .errors import InputDataError


#: Larger magnitudes are no millimetres or radians of a person: refused, since squaring them
#: in the kernels overflows (found by ``bench/fuzz.py``: NaN nearest points at 1e308 mm).
MAX_ABS = 1e9


def as_float_array(value, name: str, shape: tuple, *, allow_empty: bool = False) -> np.ndarray:
    """Return ``value`` as a C-contiguous float64 array of ``shape`` (``-1`` = any length).

    Lists and integer arrays are converted; float32 and other float types are refused, since a
    silent cast would hide a precision loss the caller should know about.
    """
    arr = np.asarray(value)
    if arr.dtype.kind in "iub":
        arr = arr.astype(np.float64)
    if arr.dtype != np.float64:
        raise InputDataError(f"{name}: expected float64 values, got dtype {arr.dtype}; convert with .astype(np.float64)")
    if arr.ndim != len(shape) or any(s != -1 and s != a for s, a in zip(shape, arr.shape)):
        want = "(" + ", ".join("n" if s == -1 else str(s) for s in shape) + ")"
        raise InputDataError(f"{name}: expected shape {want}, got {arr.shape}")
    if arr.size == 0 and not allow_empty:
        raise InputDataError(f"{name}: the array is empty (shape {arr.shape})")
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise InputDataError(f"{name}: value at index {tuple(int(i) for i in bad)} is {arr[tuple(bad)]}; all values must be finite")
    if arr.size and np.abs(arr).max() > MAX_ABS:
        bad = np.unravel_index(int(np.argmax(np.abs(arr))), arr.shape)
        raise InputDataError(f"{name}: value at index {tuple(int(i) for i in bad)} is {arr[bad]:.3g}; "
                             f"magnitudes above {MAX_ABS:.0e} (mm or rad) are refused")
    return np.ascontiguousarray(arr)


def as_threads(threads) -> int:
    if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or threads < 0:
        raise InputDataError(f"threads: expected a whole number >= 0 (0 = one per core), got {threads!r}")
    return int(threads)


def as_scene(points, normals=None):
    """Scene ``points (S, 3)`` and, if given, unit-normal candidates ``normals (S, 3)`` of the
    same shape, none of zero length."""
    pts = as_float_array(points, "points", (-1, 3))
    if normals is None:
        return pts, None
    nrm = as_float_array(normals, "normals", (-1, 3))
    if nrm.shape != pts.shape:
        raise InputDataError(f"normals: shape {nrm.shape} does not match points {pts.shape}")
    lengths = np.linalg.norm(nrm, axis=1)
    if np.any(lengths < 1e-12):
        raise InputDataError(f"normals: normal {int(np.argmin(lengths))} has zero length")
    return pts, nrm
