"""A population skeleton for the body estimate's prior (issue 11): the mean and spread of the
normalised skeletons of several mocap actors, instead of one training actor's.

The body estimate (:mod:`hybridtrack.calibrate`) moves a reference body by a few factors under
priors centred on that reference. With the model's skeleton as the reference (one training
actor), the estimate inherits that actor's proportions and joint placement (the hull does not
see joint centres): bench/results/shape_contact.md shows its errors identical across builds,
per test actor. The population reference is the mean of several actors' skeletons, each divided
by its stature (:func:`stature`) and made left-right symmetric, scaled to the stature wanted
(bench/bench_shape.py: joint error 28.2 / 31.1 / 50.2 -> 21.6 / 25.3 / 22.3 mm from the true
pose, walking / jogging / boxing). The spread of each factor's quantity among them can widen
the factor's prior where it exceeds the adult literature's (:func:`population_prior_sd`,
``CalibrateConfig.prior_sd="population"``: off, it did not lower the joint error).

Each actor's skeleton is :func:`hybridtrack.mocap.retarget.estimate_body` of the 15 joints of
its takes (what a model trained on it carries, and the bench's true skeleton), through the
loaders of :mod:`hybridtrack.mocap`. The table the package uses is
:mod:`hybridtrack._population_table`, written by ``python bench/make_population.py`` from
``../shared/data/mocap`` (the bench's test actors held out); :func:`population_statistics`
computes the same from any mocap folder.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .body import BodyDimensions, standing_height
from .errors import InputDataError

#: The actors of ``../shared/data/mocap`` with distinct skeletons: name -> takes (relative paths).
#: Bandai Namco sets 1 and 2 share one skeleton (their files' bone offsets are the same, only the
#: root's rest offset differs), so they are one actor. At most :data:`MAX_FRAMES` frames of a take are read (CMU 135's has 3261).
ACTORS: dict[str, tuple[str, ...]] = {
    "CMU 07": ("walking/07_05.amc",),
    "CMU 09": ("jogging/09_06.amc",),
    "CMU 35": ("walking/35_01.amc",),
    "CMU 135": ("boxing/135_06.amc",),
    "HDM05 bd": tuple(f"jogging/HDM_bd_jogLeftCircle4StepsRstart_{k:03d}_120.amc" for k in (1, 2)),
    "HDM05 dg": tuple(f"jogging/HDM_dg_jogLeftCircle4StepsRstart_{k:03d}_120.amc" for k in (8, 9, 10)),
    "HDM05 tr": tuple(f"jogging/HDM_tr_jogLeftCircle4StepsRstart_{k:03d}_120.amc" for k in (14, 15, 16, 17)),
    "Bandai Namco": ("walking/dataset-1_walk_normal_001.bvh", "boxing/dataset-1_punch_normal_001.bvh",
                     "walking/dataset-2_walk_normal_001.bvh", "walking/dataset-2_walk_normal_002.bvh"),
}
#: The test actors of bench/bench_shape.py (walking, jogging, boxing): never in the shipped table.
HELD_OUT: tuple[str, ...] = ("CMU 07", "HDM05 bd", "CMU 135")
#: Actors left out of the shipped table besides the held-out ones, and why. Bandai Namco's
#: skeleton places its joints elsewhere than the Acclaim skeletons do (measured by
#: ``bench/make_population.py``, normalised by stature): its pelvis joint (``Hips``) sits at the
#: hip joints' height (hips 0.015 of the stature below it, against 0.050-0.065 in all seven
#: Acclaim actors) and above them (0 forward, against 0.020-0.045), its shoulder joints
#: (``UpperArm``) 0.135 of the stature apart (0.21-0.29). These are conventions of the rig, not
#: of the person: averaged in, they would move the population's joints away from where Acclaim
#: ground truth puts them.
EXCLUDED: dict[str, str] = {"Bandai Namco": "pelvis at the hip joints' height, shoulder joints 0.135 of the stature apart"}
#: Frames read per take (the skeleton is a median over them).
MAX_FRAMES = 1200
_RIGHT_LEFT = ((1, 3), (2, 4), (5, 7), (6, 8))


def stature(body: BodyDimensions) -> float:
    """Sole to crown of ``body`` standing (mm): the pelvis height, torso, head and heel."""
    return standing_height(body) + body.lengths[0] + body.lengths[9] + body.foot_height


def symmetric(body: BodyDimensions) -> BodyDimensions:
    """``body`` with each left and right dimension replaced by their mean (the left's across
    offset mirrored)."""
    L, R = list(body.lengths), list(body.radii)
    for r, left in _RIGHT_LEFT:
        L[r] = L[left] = 0.5 * (body.lengths[r] + body.lengths[left])
        R[r] = R[left] = 0.5 * (body.radii[r] + body.radii[left])

    def pair(a, b):
        m = 0.5 * (np.asarray(a) + np.asarray(b) * np.array([-1.0, 1.0, 1.0]))
        return tuple(m), tuple(m * np.array([-1.0, 1.0, 1.0]))

    rs, ls = pair(body.r_shoulder, body.l_shoulder)
    rh, lh = pair(body.r_hip, body.l_hip)
    return BodyDimensions(lengths=tuple(L), radii=tuple(R), torso_radius_y=body.torso_radius_y, r_shoulder=rs,
                          l_shoulder=ls, r_hip=rh, l_hip=lh, neck=body.neck, hand_length=body.hand_length,
                          foot_height=body.foot_height, model=body.model)


def normalised(body: BodyDimensions) -> np.ndarray:
    """``body``'s flat array (:meth:`BodyDimensions.to_array`, the model entry dropped) divided
    by its :func:`stature`: ``(38,)``."""
    return body.to_array()[:-1] / stature(body)


def factor_coordinates(body: BodyDimensions) -> dict:
    """The quantities the body estimate's factors move (:data:`hybridtrack.calibrate.FACTORS`),
    in the factors' search coordinates: the log of a ratio to the stature (or to the segment a
    factor is a share of), and the offsets in mm at the body's stature. The spread of these among
    people is a factor's prior spread (``scale`` and ``girth`` are not skeleton quantities:
    absent)."""
    L, S = body.lengths, stature(body)
    leg, shank = 0.5 * (L[5] + L[6] + L[7] + L[8]), 0.5 * (L[6] + L[8])
    arm, forearm = 0.5 * (L[1] + L[2] + L[3] + L[4]), 0.5 * (L[2] + L[4])
    sh = 0.5 * (np.asarray(body.r_shoulder) + np.asarray(body.l_shoulder))
    hp = 0.5 * (np.asarray(body.r_hip) + np.asarray(body.l_hip))
    return {"torso": math.log(L[0] / S), "head": math.log(L[9] / S), "legs": math.log(leg / S),
            "shanks": math.log(shank / leg), "arms": math.log(arm / S), "forearms": math.log(forearm / arm),
            "shoulders": math.log((body.r_shoulder[0] - body.l_shoulder[0]) / S),
            "shoulder_height": math.log(sh[2] / L[0]), "shoulder_forward": float(sh[1]),
            "hips": math.log((body.r_hip[0] - body.l_hip[0]) / S), "hip_height": float(-hp[2]),
            "hip_forward": float(hp[1])}


def actor_skeleton(root, takes, max_frames: int = MAX_FRAMES) -> BodyDimensions:
    """The skeleton of one actor: :func:`hybridtrack.mocap.retarget.estimate_body` of the joints
    of its ``takes`` (paths relative to ``root``), at most ``max_frames`` of each."""
    from .mocap import amc_joints_world, bvh_joints_world, find_skeleton, read_amc, read_asf, read_bvh
    from .mocap.retarget import estimate_body

    joints = []
    for take in takes:
        path = Path(root) / take
        if not path.exists():
            raise InputDataError(f"{path}: mocap take not found")
        if path.suffix.lower() == ".amc":
            j, _ = amc_joints_world(read_amc(path, read_asf(find_skeleton(path))))
        else:
            j, _, _ = bvh_joints_world(read_bvh(path))
        joints.append(j[:max_frames])
    return estimate_body(np.concatenate(joints))


@dataclass(frozen=True)
class PopulationStatistics:
    """``mean``: the normalised symmetric skeleton's flat array ``(38,)`` (:func:`normalised`),
    averaged over the ``actors``; ``sd``: the spread (sample sd) of each factor's coordinate
    (:func:`factor_coordinates`; the offsets in mm at ``stature_mm``, the actors' mean stature);
    ``per_actor``: each actor's normalised array."""

    actors: tuple[str, ...]
    mean: tuple[float, ...]
    sd: dict
    stature_mm: float
    per_actor: dict


def population_statistics(root, *, actors: dict | None = None, exclude=HELD_OUT + tuple(EXCLUDED),
                          max_frames: int = MAX_FRAMES) -> PopulationStatistics:
    """The population's statistics from the mocap folder ``root`` (``../shared/data/mocap``):
    the ``actors`` (default :data:`ACTORS`) less ``exclude`` (default: the bench's test actors
    and :data:`EXCLUDED`). Deterministic: the same files give the same numbers."""
    actors = dict(ACTORS if actors is None else actors)
    unknown = [a for a in exclude if a not in actors and a not in ACTORS]
    if unknown:
        raise InputDataError(f"population_statistics: unknown actors to exclude {unknown}; known: {sorted(actors)}")
    names = tuple(a for a in actors if a not in exclude)
    if len(names) < 2:
        raise InputDataError(f"population_statistics: need at least two actors, got {list(names)}")
    bodies = {a: symmetric(actor_skeleton(root, actors[a], max_frames)) for a in names}
    per = {a: normalised(b) for a, b in bodies.items()}
    S = float(np.mean([stature(b) for b in bodies.values()]))
    coords = [factor_coordinates(b) for b in bodies.values()]
    sd = {}
    for k in coords[0]:
        v = np.array([c[k] for c in coords])
        if k in ("shoulder_forward", "hip_height", "hip_forward"):  # mm, at the mean stature
            v = v / np.array([stature(b) for b in bodies.values()]) * S
        sd[k] = float(np.std(v, ddof=1))
    mean = np.mean(list(per.values()), axis=0)
    return PopulationStatistics(names, tuple(float(x) for x in mean), sd, S,
                                {a: tuple(float(x) for x in v) for a, v in per.items()})


def body_from_normalised(mean, stature_mm: float, model: str = "cylinders") -> BodyDimensions:
    """The body of a normalised flat array ``mean (38,)`` (:func:`normalised`) at ``stature_mm``."""
    a = np.asarray(mean, dtype=np.float64).reshape(-1)
    if a.shape != (38,) or not np.all(np.isfinite(a)):
        raise InputDataError(f"population body: expected 38 finite normalised numbers, got shape {a.shape}")
    if not (math.isfinite(stature_mm) and stature_mm > 0):
        raise InputDataError(f"population body: stature must be a positive length in mm, got {stature_mm!r}")
    # Renormalised, so that the stature is the one asked however the table was rounded.
    unit = stature(BodyDimensions.from_array(np.r_[a, 0.0]))
    return BodyDimensions.from_array(np.r_[a * (stature_mm / unit), 0.0]).with_model(model)


def population_body(stature_mm: float | None = None, model: str = "cylinders") -> BodyDimensions:
    """The shipped population skeleton (:mod:`hybridtrack._population_table`) at ``stature_mm``
    (None: the population's mean stature)."""
    from ._population_table import MEAN, STATURE_MM

    return body_from_normalised(MEAN, STATURE_MM if stature_mm is None else stature_mm, model)


def population_prior_sd(base: dict) -> dict:
    """The factors' prior spreads: ``base`` (the adult literature's,
    :data:`hybridtrack.calibrate.PRIOR_SD`) widened to the shipped population's spread where that
    is larger (with a handful of actors, a spread below the literature's is not trusted)."""
    from ._population_table import SD

    return {k: max(v, SD.get(k, 0.0)) for k, v in base.items()}


__all__ = ["ACTORS", "HELD_OUT", "EXCLUDED", "stature", "symmetric", "normalised", "factor_coordinates",
           "actor_skeleton", "PopulationStatistics", "population_statistics", "body_from_normalised",
           "population_body", "population_prior_sd"]
