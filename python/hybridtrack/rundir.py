"""The output folder of a run: refused, replaced or resumed, never silently mixed.

``track`` into an OUT that already holds a run (``frames.jsonl``, ``track.npz`` or
``summary.json``) is refused unless the caller says what to do with it: ``overwrite`` removes
every output a run writes (the files of :data:`RUN_FILES` and the ``overlays/`` folder) and
nothing else; ``resume`` keeps them, and the run continues after its last finished frame.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from .errors import InputDataError

#: Files a run writes into OUT (exports included); ``overwrite`` removes exactly these.
RUN_FILES = ("frames.jsonl", "track.npz", "track.bvh", "track.trc", "track.c3d", "track.csv", "summary.json",
             "joint_angles.png", "state.npz", "state.npz.tmp")
#: Folders a run writes into OUT; ``overwrite`` removes them.
RUN_FOLDERS = ("overlays",)
#: What marks a folder as holding a run.
RUN_MARKERS = ("frames.jsonl", "track.npz", "summary.json")


def holds_run(out) -> bool:
    out = Path(out)
    return out.is_dir() and any((out / m).exists() for m in RUN_MARKERS)


def prepare_out_dir(out, *, resume: bool = False, overwrite: bool = False) -> str:
    """Make ``out`` ready for a run; returns ``"new"``, ``"resume"`` or ``"overwrite"``.

    Raises :class:`InputDataError` if ``out`` holds a run and neither flag is given (the message
    names both), if both are given, or if ``out`` is a file.
    """
    out = Path(out)
    if resume and overwrite:
        raise InputDataError("--resume continues the run in OUT and --overwrite replaces it: give one of them")
    if out.exists() and not out.is_dir():
        raise InputDataError(f"{out}: exists and is not a folder")
    if not holds_run(out):
        out.mkdir(parents=True, exist_ok=True)
        return "new"
    if resume:
        return "resume"
    if not overwrite:
        found = ", ".join(m for m in RUN_MARKERS if (out / m).exists())
        raise InputDataError(f"{out}: holds a run already ({found}); pass --resume to continue it, "
                             "or --overwrite to replace it (or choose another --out)")
    for name in RUN_FILES:
        p = out / name
        if p.is_file() or p.is_symlink():
            p.unlink()
    for name in RUN_FOLDERS:
        p = out / name
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p)
    return "overwrite"


__all__ = ["RUN_FILES", "RUN_FOLDERS", "holds_run", "prepare_out_dir"]
