"""Packets into instants, with bounded memory and the newest instant first.

An *instant* is one moment seen by several cameras. Packets join an instant by timestamp (the
nearest instant within ``tolerance`` of the mean of its stamps, one packet per camera) or by frame index. An
instant is *ready* when every camera that is delivering has given its image, or when it has
waited ``wait`` seconds since its first packet and has at least ``min_cameras``; a camera that
has sent nothing for ``stall`` seconds (stalled, or dead) is not waited for. :meth:`take`
returns the newest ready instant and drops every older one: when tracking falls behind, whole
instants are skipped, never queued. At most ``max_open`` instants are held while they fill.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputDataError
from .sources import Packet


@dataclass
class Instant:
    """One moment: ``images`` camera -> BGR image, with each camera's ``timestamps`` and
    ``arrivals``; ``key`` orders instants (the mean of its timestamps, or the index);
    ``frame`` is the frame number given to the tracker (set when it is taken)."""

    key: float
    images: dict = field(default_factory=dict)
    timestamps: dict = field(default_factory=dict)
    arrivals: dict = field(default_factory=dict)
    indices: dict = field(default_factory=dict)
    frame: int = -1

    @property
    def first_arrival(self) -> float:
        return min(self.arrivals.values())

    @property
    def last_arrival(self) -> float:
        """When its last image came: the start of its latency."""
        return max(self.arrivals.values())

    @property
    def cameras(self) -> tuple[str, ...]:
        return tuple(self.images)


@dataclass
class GroupCounts:
    """What became of the instants: ``formed``, ``taken`` (handed to tracking), ``dropped``
    (skipped because a newer one was taken, or pushed out of the ``max_open`` bound),
    ``incomplete`` (fewer than ``min_cameras`` after the wait), ``late`` packets (for an instant
    already taken or dropped), ``max_open`` (the most instants ever held at once)."""

    formed: int = 0
    taken: int = 0
    dropped: int = 0
    incomplete: int = 0
    late: int = 0
    max_open: int = 0


class InstantGrouper:
    """Thread-safe: sources call :meth:`put` and :meth:`close_camera`, the tracking side calls
    :meth:`take`. ``cameras``: the expected camera names. ``by``: ``"timestamp"`` or ``"index"``.
    ``fps``: the nominal frame rate, for frame numbers in timestamp mode (instants whose packets
    carry comparable indices keep those)."""

    def __init__(self, cameras, by: str = "timestamp", tolerance: float = 1 / 60, wait: float = 0.067,
                 stall: float = 0.25, min_cameras: int = 2, max_open: int = 8, fps: float = 30.0,
                 clock=time.monotonic) -> None:
        if by not in ("timestamp", "index"):
            raise InputDataError(f"group by 'timestamp' or 'index', got {by!r}")
        if not (tolerance > 0 and wait >= 0 and stall > 0 and min_cameras >= 1 and max_open >= 1 and fps > 0):
            raise InputDataError("grouping needs tolerance > 0, wait >= 0, stall > 0, min_cameras >= 1, max_open >= 1, fps > 0")
        self.cameras = tuple(cameras)
        self.by, self.tolerance, self.wait, self.stall = by, float(tolerance), float(wait), float(stall)
        self.min_cameras, self.max_open, self.fps = int(min_cameras), int(max_open), float(fps)
        self.clock = clock
        self.counts = GroupCounts()
        self._cond = threading.Condition()
        self._open: list[Instant] = []  # ordered by key
        self._last_key = -math.inf  # the newest instant taken or dropped
        self._last_frame = -1
        self._origin: float | None = None
        self._started = clock()
        self._seen: dict[str, float] = {}
        self._closed: set[str] = set()

    def begin(self) -> None:
        """Packets start now: a camera not heard from yet is waited for during ``stall`` seconds."""
        with self._cond:
            self._started = self.clock()

    # -- the sources' side ---------------------------------------------------------------------
    def put(self, p: Packet) -> None:
        with self._cond:
            if p.camera not in self.cameras or p.camera in self._closed:
                return
            self._seen[p.camera] = p.arrival
            if self.by == "index":
                if p.index is None:
                    raise InputDataError(f"camera {p.camera!r} gives no frame index: group by timestamp")
                key = float(p.index)
                if key <= self._last_key:
                    self.counts.late += 1
                    return
                inst = next((i for i in self._open if i.key == key), None)
                if inst is not None and p.camera in inst.images:
                    self.counts.late += 1
                    return
            else:
                key = p.timestamp
                if key <= self._last_key + self.tolerance:
                    self.counts.late += 1
                    return
                near = [i for i in self._open if abs(i.key - key) <= self.tolerance and p.camera not in i.images]
                inst = min(near, key=lambda i: abs(i.key - key)) if near else None
            if inst is None:
                inst = Instant(key)
                self._open.append(inst)
                self._open.sort(key=lambda i: i.key)
                self.counts.formed += 1
                if self._origin is None:
                    self._origin = key
                while len(self._open) > self.max_open:
                    self._discard(self._open.pop(0))
                self.counts.max_open = max(self.counts.max_open, len(self._open))
            inst.images[p.camera] = p.image
            inst.timestamps[p.camera] = p.timestamp
            if self.by == "timestamp":
                # The instant's time is the mean of its cameras' stamps: a jittered first packet
                # does not pull the window off the others.
                stamps = inst.timestamps.values()
                inst.key = sum(stamps) / len(stamps)
                if len(self._open) > 1:
                    self._open.sort(key=lambda i: i.key)
            inst.arrivals[p.camera] = p.arrival
            inst.indices[p.camera] = p.index
            # Wake the tracking side only when this instant is complete (one wake per instant,
            # not one per packet); an incomplete one is picked up when its wait ends (take's timer).
            if len(inst.images) >= self.min_cameras and self._expected(self.clock()) <= inst.images.keys():
                self._cond.notify_all()

    def close_camera(self, name: str) -> None:
        """A source ended: its camera is no longer waited for."""
        with self._cond:
            self._closed.add(name)
            self._cond.notify_all()

    # -- the tracking side ---------------------------------------------------------------------
    @property
    def finished(self) -> bool:
        """Every camera closed and nothing left to take."""
        with self._cond:
            return self._finished()

    def _finished(self) -> bool:
        alive = [c for c in self.cameras if c not in self._closed]
        return len(alive) < self.min_cameras and not any(len(i.images) >= self.min_cameras for i in self._open)

    def open_instants(self) -> int:
        with self._cond:
            return len(self._open)

    def _expected(self, now: float) -> set[str]:
        """The cameras an instant waits for: open, and heard from within ``stall`` seconds
        (one never heard from is waited for during the first ``stall`` seconds)."""
        return {c for c in self.cameras
                if c not in self._closed and now - self._seen.get(c, self._started) <= self.stall}

    def _discard(self, inst: Instant) -> None:
        # A packet for it that comes later is late, not the start of a new instant.
        self._last_key = max(self._last_key, inst.key)
        if len(inst.images) >= self.min_cameras:
            self.counts.dropped += 1
        else:
            self.counts.incomplete += 1

    def _newest_ready(self, now: float) -> int | None:
        expected = self._expected(now)
        for k in range(len(self._open) - 1, -1, -1):
            inst = self._open[k]
            n = len(inst.images)
            if n < self.min_cameras:
                continue
            if expected <= set(inst.images) or now - inst.first_arrival >= self.wait:
                return k
        return None

    def take(self, timeout: float | None = None) -> Instant | None:
        """The newest ready instant (older ones are dropped), or ``None`` after ``timeout``
        seconds or once :attr:`finished`."""
        deadline = None if timeout is None else self.clock() + timeout
        with self._cond:
            while True:
                now = self.clock()
                k = self._newest_ready(now)
                if k is not None:
                    inst = self._open[k]
                    for old in self._open[:k]:
                        self._discard(old)
                    self._open = self._open[k + 1:]
                    self._last_key = inst.key
                    inst.frame = self._frame_of(inst)
                    self._last_frame = inst.frame
                    self.counts.taken += 1
                    return inst
                # Instants that waited their time without enough cameras never will be tracked.
                for inst in [i for i in self._open if len(i.images) < self.min_cameras
                             and now - i.first_arrival >= max(self.wait, self.stall)]:
                    self._open.remove(inst)
                    self._discard(inst)
                if self._finished():
                    for inst in self._open:
                        self._discard(inst)
                    self._open = []
                    return None
                pending = [i.first_arrival + self.wait - now for i in self._open if i.first_arrival + self.wait > now]
                step = min(pending + [0.05])
                if deadline is not None:
                    if now >= deadline:
                        return None
                    step = min(step, deadline - now)
                self._cond.wait(max(step, 1e-4))

    def _frame_of(self, inst: Instant) -> int:
        indices = list(inst.indices.values())
        if all(i is not None for i in indices):
            frame = min(indices)
        else:
            frame = int(round((inst.key - self._origin) * self.fps))
        return max(int(frame), self._last_frame + 1)


def percentile(values, q: float) -> float:
    """The ``q``-th percentile of ``values`` (NaN when empty)."""
    return float(np.percentile(values, q)) if len(values) else float("nan")


__all__ = ["Instant", "GroupCounts", "InstantGrouper", "percentile"]
