"""The filter's state after a finished frame, saved so that an interrupted run can resume.

Why a checkpoint and not a replay: the state a frame leaves behind (the particles, their
regions and weights, the last two estimates, the lost-track counter, the last initialisation's D
and whatever the proposal remembers, such as the gate's recent D) is small (40 x 25
numbers for hybrid, 1000 x 25 for pf), while re-running the filter over the finished frames would
cost as much as the run itself (the front end, images -> silhouettes -> hull, is the critical
path). Every random number of a frame comes from ``(seed, frame)`` (README, "Runs are
reproducible"), so nothing else is needed: restored at the end of frame ``k``, the filter draws
for frame ``k + 1`` exactly what an uninterrupted run draws, and the results are identical.

``OUT/state.npz`` is rewritten after every frame, atomically (written beside and renamed, so a
kill leaves the old or the new one, never half of one), *after* the frame's line in
``frames.jsonl``: a kill between the two leaves one line more than the checkpoint, which resume
drops and computes again. The checkpoint also records the run's configuration, so a resume with
other settings is refused instead of mixing two runs.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from .errors import InputDataError
from .proposals import proposal_state, restore_proposal
from .weights import Weights

STATE_FILE = "state.npz"
#: The Tracker attributes that make up its state between frames (see ``Tracker.reset``).
STATE_ATTRIBUTES = ("particles", "regions", "weights", "history", "_bad_frames", "_frame", "_d_init")
#: Prefix of the proposal's own memory in the checkpoint (:func:`hybridtrack.proposals.proposal_state`).
PROPOSAL_PREFIX = "proposal_"


def tracker_state(tracker) -> dict:
    """The arrays of ``tracker``'s state after its last step (see :data:`STATE_ATTRIBUTES`)."""
    if tracker.particles is None:
        return {"initialised": np.array(False), "bad_frames": np.array(tracker._bad_frames),
                "next_frame": np.array(tracker._frame)}
    history = np.asarray(tracker.history, dtype=np.float64).reshape(-1, tracker.particles.shape[1])
    memory = {PROPOSAL_PREFIX + k: np.asarray(v) for k, v in proposal_state(tracker.proposal).items()}
    return {"initialised": np.array(True), "particles": np.asarray(tracker.particles, dtype=np.float64),
            "regions": np.asarray(tracker.regions, dtype=np.int64), "log_w": np.asarray(tracker.weights.log_w),
            "history": history, "bad_frames": np.array(tracker._bad_frames), "next_frame": np.array(tracker._frame),
            "d_init": np.array(tracker._d_init, dtype=np.float64), **memory}


def restore_tracker(tracker, state: dict) -> None:
    """Put ``state`` (from :func:`tracker_state`) back into ``tracker``."""
    tracker.reset()
    tracker._bad_frames = int(state["bad_frames"])
    tracker._frame = int(state["next_frame"])
    if not bool(state["initialised"]):
        return
    tracker.particles = np.array(state["particles"], dtype=np.float64)
    tracker.regions = np.array(state["regions"], dtype=np.int64)
    tracker.weights = Weights(np.array(state["log_w"], dtype=np.float64))
    tracker.history = [np.array(h) for h in state["history"]]
    tracker._d_init = float(state["d_init"])
    restore_proposal(tracker.proposal, {k[len(PROPOSAL_PREFIX):]: v for k, v in state.items()
                                        if k.startswith(PROPOSAL_PREFIX)})


def save_checkpoint(out_dir, tracker, frame: int, frames_done: int, run_key: dict) -> None:
    """Write ``out_dir/state.npz``: the state after ``frame``, the ``frames_done`` lines of
    ``frames.jsonl`` it follows, and the run's settings ``run_key``."""
    out = Path(out_dir)
    tmp = out / (STATE_FILE + ".tmp")
    with open(tmp, "wb") as fh:
        np.savez(fh, frame=np.array(frame), frames_done=np.array(frames_done),
                 run_key=np.array(json.dumps(run_key, sort_keys=True)), **tracker_state(tracker))
    os.replace(tmp, out / STATE_FILE)


def load_checkpoint(out_dir, run_key: dict) -> dict:
    """The checkpoint in ``out_dir``, checked against this run's settings ``run_key``."""
    path = Path(out_dir) / STATE_FILE
    if not path.is_file():
        raise InputDataError(f"{path}: no checkpoint to resume from (a run of an older version, or one that "
                             "finished no frame); use --overwrite to start again")
    try:
        with open(path, "rb") as fh, np.load(fh, allow_pickle=False) as f:
            state = {k: f[k] for k in f.files}
        saved = json.loads(str(state["run_key"]))
    except Exception as exc:  # a damaged checkpoint: say so, never guess
        raise InputDataError(f"{path}: damaged checkpoint ({type(exc).__name__}: {exc}); use --overwrite") from None
    if saved != json.loads(json.dumps(run_key, sort_keys=True)):
        diff = sorted(k for k in set(saved) | set(run_key) if saved.get(k) != json.loads(json.dumps(run_key)).get(k))
        raise InputDataError(f"{Path(out_dir)}: the run there used other settings ({', '.join(diff)}); resume with "
                             "the same ones, or pass --overwrite to start again")
    return state


__all__ = ["STATE_FILE", "STATE_ATTRIBUTES", "tracker_state", "restore_tracker", "save_checkpoint", "load_checkpoint"]
