"""Graceful degradation of a live run that cannot keep up (``hybridtrack live --budget auto``).

A live run keeps up when one instant's work on its busiest stage (the front end, or tracking
plus output: they overlap) fits in a frame period. When it does not, instants are dropped. With
the budget on, a :class:`BudgetController` watches that busy time and steps through
:class:`BudgetLevel` s, each cheaper than the last: fewer particles (the hybrid filter's sampled
particles; refinement of the last estimate always runs), the silhouettes without their
full-resolution boundary refinement, fewer hull points per view (less hull and less refinement
work), and fewer cameras segmented (spread around the rig). When the busy time falls well under the period again it
steps back, so accuracy returns once the machine catches up. Off by default: a level above 0
changes the poses (``bench/bench_live.py`` measures by how much).

The controller is pure (it is given the times; a clock only for the dwell), so it is tested on a
fake clock; :class:`Budget` applies a level to a tracker and a :class:`.run.LiveFrontEnd`.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputDataError


@dataclass(frozen=True)
class BudgetLevel:
    """One level of the budget: ``particles`` and ``hull_points`` are fractions of the
    configured particle count and hull points per view (at least ``min_particles`` particles and
    ``min_points`` points per view are kept); ``boundary``: the silhouettes' full-resolution
    boundary refinement on (``False``: the half-resolution mask alone, ~30 % less front end);
    ``cameras``: how many cameras fewer than the rig are segmented (never fewer than 3), the
    first of :func:`camera_order` that an instant has (a dead camera is replaced by the next)."""

    particles: float = 1.0
    hull_points: float = 1.0
    cameras: int = 0
    boundary: bool = True

    def __post_init__(self) -> None:
        if not (0 < self.particles <= 1 and 0 < self.hull_points <= 1 and self.cameras >= 0):
            raise InputDataError(f"BudgetLevel: particles and hull_points in (0, 1], cameras >= 0; got {self}")


def _default_levels() -> tuple[BudgetLevel, ...]:
    # Measured on the bench's 7-camera walk (CPU per instant, mean joint error against 9.4 mm at
    # level 0): 10 of 40 particles, no loss (the gate samples on few frames); no boundary
    # refinement, front end -25 %, +1.5 mm; 5 cameras, front end -30 %, +2 mm; all of them with
    # 75 points per view, front end and tracking 2.5x cheaper, +8 mm. Never fewer than 5 of 7
    # cameras: with 4 the hull grows phantom volume and the error triples.
    return (BudgetLevel(), BudgetLevel(0.25), BudgetLevel(0.25, boundary=False),
            BudgetLevel(0.25, 0.67, 1, boundary=False), BudgetLevel(0.25, 0.5, 2, boundary=False))


@dataclass(frozen=True)
class BudgetConfig:
    """The controller's settings. ``levels``: level 0 (the configured tracker) first, each next
    one cheaper. ``high``: step down a level (cheaper) when the smoothed busy time exceeds
    ``high`` frame periods; ``low``: step back up when it is under ``low`` periods, or when the
    level above was last measured under ``high`` periods (then it fits again), or when it was
    left ``probe`` seconds ago (the load may have changed). ``dwell``: seconds at least between
    two changes (each change's effect is measured before the next). ``alpha``: the busy time's
    exponential smoothing. ``min_particles``, ``min_points``: floors of the fractions."""

    levels: tuple[BudgetLevel, ...] = field(default_factory=_default_levels)
    high: float = 0.9
    low: float = 0.6
    dwell: float = 1.0
    probe: float = 15.0
    alpha: float = 0.2
    min_particles: int = 4
    min_points: int = 40

    def __post_init__(self) -> None:
        if not self.levels or self.levels[0] != BudgetLevel():
            raise InputDataError("BudgetConfig: level 0 must be the configured tracker, BudgetLevel()")
        if not (0 < self.low < self.high) or self.dwell < 0 or self.probe <= 0 or not (0 < self.alpha <= 1):
            raise InputDataError("BudgetConfig: needs 0 < low < high, dwell >= 0, probe > 0, 0 < alpha <= 1")
        if self.min_particles < 1 or self.min_points < 10:
            raise InputDataError("BudgetConfig: min_particles >= 1 and min_points >= 10")


class BudgetController:
    """Chooses the level from each tracked instant's busy time (seconds): :meth:`update` returns
    the level for the next instant. ``period``: the frame period (s). ``clock``: seconds."""

    def __init__(self, period: float, config: BudgetConfig | None = None, clock=time.monotonic) -> None:
        if not period > 0:
            raise InputDataError(f"the budget needs a frame period > 0, got {period}")
        self.period, self.config, self.clock = float(period), config or BudgetConfig(), clock
        self.level = 0
        self.busy = 0.0  # smoothed busy time at the current level
        self._n = 0  # instants measured at the current level
        self._changed = clock()
        self._measured: dict[int, float] = {}  # level -> smoothed busy time when it was last left
        self._left: dict[int, float] = {}  # level -> when it was last left
        self.changes: list[tuple[float, int]] = []  # (time, new level)

    def update(self, busy: float) -> int:
        """Take one instant's busy time; the level for the next one."""
        c = self.config
        self.busy = busy if self._n == 0 else (1 - c.alpha) * self.busy + c.alpha * busy
        self._n += 1
        now = self.clock()
        if now - self._changed < c.dwell or self._n < 3:
            return self.level
        if self.busy > c.high * self.period and self.level < len(c.levels) - 1:
            self._set(self.level + 1, now)
        elif self.level > 0:
            up = self.level - 1
            fits = self._measured.get(up, 0.0) < c.high * self.period
            if self.busy < c.low * self.period or fits or now - self._left.get(up, now) >= c.probe:
                self._set(up, now)
        return self.level

    def _set(self, level: int, now: float) -> None:
        self._measured[self.level] = self.busy
        self._left[self.level] = now
        self.level, self._n, self._changed = level, 0, now
        self.changes.append((now, level))


class Budget:
    """Applies the controller's level to ``tracker`` (its proposal's particle count; the particle
    set is cut to its best-weighted particles) and ``front_end`` (hull points per view, the
    cameras segmented). Level 0 is the tracker and front end as configured."""

    def __init__(self, tracker, front_end, controller: BudgetController) -> None:
        self.tracker, self.front_end, self.controller = tracker, front_end, controller
        self.base_particles = int(tracker.proposal.n_particles)
        self.base_hull = front_end.hull_config
        self.order = camera_order(front_end.rig)
        front_end.order = self.order
        self.base_background = front_end.background
        self._coarse = None  # the background without boundary refinement, made when first needed
        self.applied = 0
        self.frames_at: dict[int, int] = {}

    def level(self, k: int) -> tuple[int, int, int | None]:
        """``(particles, hull points per view, at most this many cameras or None for all)`` of
        level ``k``."""
        c = self.controller.config
        lv = c.levels[k]
        n = self.base_particles
        if lv.particles < 1:
            n = min(n, max(c.min_particles, int(round(n * lv.particles))))
        base_pts = self.base_hull.points_per_view
        pts = base_pts if lv.hull_points == 1 else min(base_pts, max(c.min_points, int(round(base_pts * lv.hull_points))))
        keep = max(3, len(self.order) - lv.cameras)
        return n, pts, None if keep >= len(self.order) else keep

    def apply(self, k: int, tracker: bool = True, front_end: bool = True) -> None:
        """Set level ``k`` for the next instant (on the tracker, the front end, or both)."""
        n, pts, cams = self.level(k)
        if tracker:
            self._apply_tracker(n)
        if front_end:
            self._apply_front_end(k, pts, cams)
        self.applied = k

    def _apply_tracker(self, n: int) -> None:
        t = self.tracker
        t.proposal.n_particles = n
        if t.particles is not None and len(t.particles) > n and t.weights is not None \
                and len(t.weights) == len(t.particles):
            from ..weights import Weights

            # The best-weighted n particles go on (the anchor, particle 0, is recomputed from the
            # last estimate by the proposal either way).
            keep = np.sort(np.argsort(-t.weights.log_w, kind="stable")[:n])
            if t.regions is not None and len(t.regions) == len(t.particles):
                t.regions = t.regions[keep]
            t.particles = t.particles[keep]
            t.weights = Weights(t.weights.log_w[keep])

    def _apply_front_end(self, k: int, pts: int, cams) -> None:
        fe = self.front_end
        fe.hull_config = self.base_hull if pts == self.base_hull.points_per_view else \
            dataclasses.replace(self.base_hull, points_per_view=pts)
        fe.cameras = cams
        if self.controller.config.levels[k].boundary:
            fe.background = self.base_background
        else:
            if self._coarse is None:
                self._coarse = without_boundary_refinement(self.base_background)
            fe.background = self._coarse

    def count(self) -> None:
        """One instant tracked at the applied level."""
        self.frames_at[self.applied] = self.frames_at.get(self.applied, 0) + 1

    def summary(self) -> dict:
        return {"levels": [dataclasses.asdict(lv) for lv in self.controller.config.levels],
                "frames_at_level": {str(k): v for k, v in sorted(self.frames_at.items())},
                "changes": len(self.controller.changes), "final_level": self.controller.level}


def without_boundary_refinement(background):
    """A copy of ``background`` (a fitted :class:`hybridtrack.silhouettes.BackgroundModel`, or the
    live run's per-camera set of them) that skips the full-resolution boundary refinement: the
    same subtractors (read-only at ``learningRate=0``), the masks upsampled from half resolution."""
    import copy

    models = getattr(background, "models", None)
    if isinstance(models, dict):
        out = copy.copy(background)
        out.models = {n: without_boundary_refinement(m) for n, m in models.items()}
        return out
    out = copy.copy(background)
    if hasattr(out, "full_res_"):
        out.full_res_ = {}
    return out


def camera_order(rig) -> tuple[str, ...]:
    """The rig's cameras in the order they are kept when fewer are segmented: each next one the
    farthest (in viewing direction) from those already chosen, so any prefix spreads around the
    person."""
    names = list(rig.names)
    dirs = []
    for cam in rig:
        R = np.asarray(cam.R, dtype=float)
        d = R[2]  # the camera's optical axis in world coordinates (third row of R)
        dirs.append(d / max(np.linalg.norm(d), 1e-12))
    dirs = np.array(dirs)
    chosen = [0]
    while len(chosen) < len(names):
        cos = dirs @ dirs[chosen].T  # (n, k)
        score = cos.max(axis=1)
        score[chosen] = np.inf
        chosen.append(int(np.argmin(score)))
    return tuple(names[i] for i in chosen)


__all__ = ["BudgetLevel", "BudgetConfig", "BudgetController", "Budget", "camera_order", "without_boundary_refinement"]
