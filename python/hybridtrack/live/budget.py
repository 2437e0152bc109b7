"""Graceful degradation of a live run that cannot keep up (``hybridtrack live --budget auto``).

A live run keeps up when one instant's work on its busiest stage (the front end, or tracking
plus output: they overlap) fits in a frame period. When it does not, instants are dropped. With
the budget on, a :class:`BudgetController` watches that busy time and steps through
:class:`BudgetLevel` s, each cheaper than the last: fewer particles (the hybrid filter's sampled
particles; refinement of the last estimate always runs), the silhouettes without their
full-resolution boundary refinement, then at half their resolution (a second background model
learnt from the same empty-scene frames), fewer hull points per view (less hull and less
refinement work), and fewer cameras segmented (spread around the rig). When the busy time falls well under the period again it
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
    boundary refinement on (``False``: the processing-resolution mask alone, ~30 % less front
    end); ``scale``: the silhouettes' processing resolution relative to the configured one (0.5:
    a quarter of the pixels); ``cameras``: how many cameras fewer than the rig are segmented (never fewer than 3), the
    first of :func:`camera_order` that an instant has (a dead camera is replaced by the next)."""

    particles: float = 1.0
    hull_points: float = 1.0
    cameras: int = 0
    boundary: bool = True
    scale: float = 1.0

    def __post_init__(self) -> None:
        if not (0 < self.particles <= 1 and 0 < self.hull_points <= 1 and self.cameras >= 0 and 0 < self.scale <= 1):
            raise InputDataError(f"BudgetLevel: particles, hull_points and scale in (0, 1], cameras >= 0; got {self}")


def _default_levels() -> tuple[BudgetLevel, ...]:
    # Measured once on the bench's 7-camera walk before the bench (CPU per instant; mean joint
    # error against 9.4 mm at level 0): 10 of 40 particles, no loss (the gate samples on few
    # frames); no boundary refinement, front end -25 %, +1.5 mm; silhouettes at a quarter of the
    # pixels with 100 points per view, front end -50 %, +3 mm; with 75 points and 5 of the 7
    # cameras, front end -60 %, +9 mm. Never fewer than 5 of 7 cameras: with 4 the hull grows
    # phantom volume and the error triples.
    return (BudgetLevel(), BudgetLevel(0.25), BudgetLevel(0.25, boundary=False),
            BudgetLevel(0.25, 0.67, 0, boundary=False, scale=0.5),
            BudgetLevel(0.25, 0.5, 2, boundary=False, scale=0.5))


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
    set is cut to its best-weighted particles) and ``front_end`` (its background model, hull
    points per view, the cameras segmented). Level 0 is the tracker and front end as configured.
    ``scaled``: background models at the levels' ``scale`` s (scale -> model, fitted on the same
    empty scene; :func:`scaled_backgrounds`); a scale without one uses the configured model."""

    def __init__(self, tracker, front_end, controller: BudgetController, scaled: dict | None = None) -> None:
        self.tracker, self.front_end, self.controller = tracker, front_end, controller
        self.base_particles = int(tracker.proposal.n_particles)
        self.base_hull = front_end.hull_config
        self.order = camera_order(front_end.rig)
        front_end.order = self.order
        self.base_background = front_end.background
        self.scaled = dict(scaled or {})
        self._backgrounds: dict = {}  # (scale, boundary) -> model, made when first needed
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
        lv = self.controller.config.levels[k]
        key = (lv.scale, lv.boundary)
        if key not in self._backgrounds:
            model = self.scaled.get(lv.scale, self.base_background) if lv.scale != 1 else self.base_background
            self._backgrounds[key] = model if lv.boundary else without_boundary_refinement(model)
        fe.background = self._backgrounds[key]

    def count(self) -> None:
        """One instant tracked at the applied level."""
        self.frames_at[self.applied] = self.frames_at.get(self.applied, 0) + 1

    def summary(self) -> dict:
        return {"levels": [dataclasses.asdict(lv) for lv in self.controller.config.levels],
                "frames_at_level": {str(k): v for k, v in sorted(self.frames_at.items())},
                "changes": len(self.controller.changes), "final_level": self.controller.level}


def scaled_backgrounds(levels, fit, silhouettes) -> dict:
    """``{scale: fit(config)}`` for each ``scale`` below 1 of ``levels``: ``fit`` learns a
    background from a :class:`hybridtrack.silhouettes.SilhouetteConfig`, ``silhouettes`` the
    configured one (its ``scale`` times the level's)."""
    out = {}
    for f in sorted({lv.scale for lv in levels if lv.scale != 1}):
        out[f] = fit(dataclasses.replace(silhouettes, scale=silhouettes.scale * f))
    return out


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


__all__ = ["BudgetLevel", "BudgetConfig", "BudgetController", "Budget", "camera_order", "scaled_backgrounds",
           "without_boundary_refinement"]
